"""
The programs: ``demo``, ``record`` and the ROS benchmarks, apart from the library.

Library code (core, sim, train, eval, the nodes under ``ros/``) never imports from here; the
command line (:mod:`gnn_rl_nav.cli`) and the tests do.

* :mod:`~gnn_rl_nav.apps.launch`: the one process helper (ROS domains, environments, ``-p``
  parameters, child processes and how they are stopped), also used by ``test/ros_helpers.py``;
* :mod:`~gnn_rl_nav.apps.fleet`: :func:`~gnn_rl_nav.apps.fleet.run_fleet`, the fake world plus
  one navigator process per robot, shared by ``demo``, ``record`` and ``bench fleet``;
* :mod:`~gnn_rl_nav.apps.trajectories`: a fleet run's trajectories drawn from its bag or history;
* the programs: :mod:`~gnn_rl_nav.apps.demo` (``gnn-rl-nav demo``),
  :mod:`~gnn_rl_nav.apps.record` (``record``), :mod:`~gnn_rl_nav.apps.export` (``export``),
  :mod:`~gnn_rl_nav.apps.bench_latency`, :mod:`~gnn_rl_nav.apps.bench_fleet`,
  :mod:`~gnn_rl_nav.apps.footprint`, :mod:`~gnn_rl_nav.apps.soak` (``bench ros-latency | fleet
  | footprint | soak``).

The ROS-free benchmarks are programs too: :mod:`~gnn_rl_nav.apps.bench` (``bench latency |
sim``), :mod:`~gnn_rl_nav.apps.bench_sim` and :mod:`~gnn_rl_nav.apps.bench_refine`; they import
no rclpy, so they run where ROS is not installed.
"""
