"""bench footprint's bookkeeping: dependency closures from RECORD files, CPU per tick by state."""

from gnn_rl_nav.apps.footprint import closure, deps_size, per_state_cpu


def test_deps__the_robot_set_pulls_no_torch_and_the_torch_pipeline_does():
    robot = closure(['gnn_rl_nav'])
    assert {'numpy', 'onnxruntime', 'daqp'} <= set(robot)
    assert not {'torch', 'onnx', 'matplotlib', 'sympy'} & set(robot)
    with_torch = closure(['gnn_rl_nav', 'torch'])
    assert {'torch', 'sympy'} <= set(with_torch)
    assert deps_size(['gnn_rl_nav'])['mb'] < deps_size(['gnn_rl_nav', 'torch'])['mb']
    assert 'torch' in closure(['gnn_rl_nav'], {'gnn_rl_nav': {'full'}})


def test_per_state_cpu__charges_each_tick_to_its_state():
    samples = [(0.0, 1.00, {'ticks': 1, 'state': 'idle'}),
               (0.1, 1.01, {'ticks': 2, 'state': 'idle'}),
               (0.2, 1.03, {'ticks': 3, 'state': 'navigating'}),
               (0.3, 1.05, {'ticks': 4, 'state': 'navigating'}),
               (0.4, 1.05, {'ticks': 4, 'state': 'navigating'})]  # a repeated status: no tick
    got = per_state_cpu(samples, 0.0)
    assert got['idle'] == {'cpu_ms_per_tick': 10.0, 'ticks': 1}
    assert got['navigating'] == {'cpu_ms_per_tick': 20.0, 'ticks': 2}
    # the first sample after t0 is the baseline: its own tick is not counted
    assert per_state_cpu(samples, 0.15) == {'navigating': {'cpu_ms_per_tick': 20.0, 'ticks': 1}}
