"""
Start and stop ROS processes: the one helper of the programs and of ``test/ros_helpers.py``.

* :func:`ros_domain` holds a free ROS domain id for a run (a lock file per id, shared by every
  run and test on the machine, plus a check that Fast DDS's discovery port of the id is free);
* :func:`ros_env` is the environment of a child on that domain (local discovery only, its own
  log folder), :func:`environment` sets variables for this process within a block;
* :func:`node_command` and :func:`ros_args` write a node's command line (console script,
  namespace, node name, parameter file, ``-p name:=value`` written by :func:`param_text`);
* :class:`Process` is one child with its output in files; :func:`stop_all` stops children as
  Ctrl-C does (SIGINT, again, then SIGKILL).

No rclpy here: the helper runs processes, it does not join their graph.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from pathlib import Path
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time

_LOCK_DIR = Path(tempfile.gettempdir()) / 'gnn_rl_nav_ros_domains'  # shared with the tests
_DOMAIN_IDS = range(1, 233)


# -- domains and environments ----------------------------------------------------------------
def _port_free(domain_id: int) -> bool:
    """Whether Fast DDS participant 0's unicast discovery port of the domain is unbound."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('127.0.0.1', 7400 + 250 * domain_id + 10))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False
            raise
    return True


@contextlib.contextmanager
def ros_domain(start: int | None = None):
    """
    Yield a ROS domain id for one run: ``ROS_DOMAIN_ID`` when set, else a free one.

    A free id starts from ``start`` (default: the process id), skips ids whose lock file another
    run holds or whose discovery port is bound, and is held (lock file) until the block ends.
    """
    given = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if given:
        domain_id = int(given)
        if not 0 <= domain_id <= 232:
            raise ValueError(f'ROS_DOMAIN_ID must be 0..232, got {given}')
        yield domain_id
        return
    _LOCK_DIR.mkdir(exist_ok=True)
    first = (os.getpid() if start is None else start) % len(_DOMAIN_IDS)
    for i in range(len(_DOMAIN_IDS)):
        domain_id = _DOMAIN_IDS[(first + i) % len(_DOMAIN_IDS)]
        handle = open(_LOCK_DIR / f'{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        if not _port_free(domain_id):
            handle.close()
            continue
        try:
            yield domain_id
        finally:
            handle.close()
        return
    raise RuntimeError('no free ROS domain id')


def ros_env(domain_id: int, log_dir: Path) -> dict:
    """Environment of a process of the run: its domain, local discovery, its own log folder."""
    env = dict(os.environ)
    for var in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        env.pop(var, None)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED='1',
               RCUTILS_LOGGING_BUFFERED_STREAM='0')
    return env


@contextlib.contextmanager
def environment(**values: str):
    """Set environment variables for this process within the block, then restore them."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# -- command lines ---------------------------------------------------------------------------
def node_command(name: str, module: str) -> list[str]:
    """Return the console script ``name`` next to this Python, else ``python -m module``."""
    script = Path(sys.executable).parent / name
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, '-m', module]


def param_text(value) -> str:
    """Write a value as ``-p name:=TEXT`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(param_text(float(v)) for v in value) + ']'
    return str(value)


def ros_args(namespace: str | None = None, node_name: str | None = None,
             params_file: Path | str | None = None, params: dict | None = None) -> list[str]:
    """``--ros-args`` of a node: ``-r __node:=``, ``-r __ns:=``, ``--params-file``, ``-p``s."""
    args = ['--ros-args']
    if node_name:
        args += ['-r', f'__node:={node_name}']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if params_file is not None:
        args += ['--params-file', str(params_file)]
    for key, value in (params or {}).items():
        args += ['-p', f'{key}:={param_text(value)}']
    return args


# -- processes -------------------------------------------------------------------------------
class Process:
    """
    One child process, its output in ``log_dir/<name>.log``.

    :param split_output: stdout and stderr in ``<name>.stdout`` and ``<name>.stderr`` instead.
    """

    def __init__(self, name: str, args: list[str], env: dict, log_dir: Path,
                 split_output: bool = False):
        self.name = name
        self.args = args
        log_dir = Path(log_dir)
        if split_output:
            self.stdout_path = log_dir / f'{name}.stdout'
            self.stderr_path = log_dir / f'{name}.stderr'
        else:
            self.stdout_path = self.stderr_path = log_dir / f'{name}.log'
        self.log_path = self.stdout_path
        with open(self.stdout_path, 'w') as out:
            if split_output:
                with open(self.stderr_path, 'w') as err:
                    self.proc = subprocess.Popen(args, stdout=out, stderr=err,
                                                 stdin=subprocess.DEVNULL, env=env)
            else:
                self.proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT,
                                             stdin=subprocess.DEVNULL, env=env)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, timeout: float = 10.0, resend: bool = True) -> int:
        """Stop it as Ctrl-C does (see :func:`stop_all`); returns its exit status."""
        return stop_all([self], timeout, resend)[self.name]

    def _read(self, path: Path) -> str:
        try:
            return path.read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, chars: int = 2000) -> str:
        return self.output()[-chars:]

    def stderr(self) -> str:
        return self._read(self.stderr_path)

    def output(self) -> str:
        """Everything it wrote (stdout, then stderr when they are apart)."""
        if self.stderr_path == self.stdout_path:
            return self._read(self.stdout_path)
        return self._read(self.stdout_path) + '\n' + self._read(self.stderr_path)

    @property
    def command(self) -> str:
        return shlex.join(self.args)

    def cpu_s(self) -> float | None:
        """CPU time [s] (user + system) the process has used so far (Linux /proc)."""
        try:
            fields = Path(f'/proc/{self.proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def machine_cpu() -> tuple[float, float] | None:
    """(busy, total) CPU time [s] of the whole machine so far, all cores (Linux /proc/stat)."""
    try:
        fields = [int(v) for v in Path('/proc/stat').read_text().split('\n')[0].split()[1:]]
    except (OSError, ValueError):
        return None
    tick = os.sysconf('SC_CLK_TCK')
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
    total = sum(fields[:8])
    return ((total - idle) / tick, total / tick)


def stop_all(procs: list[Process], timeout: float = 8.0, resend: bool = True) -> dict[str, int]:
    """
    Stop processes together as Ctrl-C does; returns each one's exit status.

    SIGINT to all, again to those still running after a third of ``timeout`` when ``resend``
    (an interrupt that lands inside a native solver may be swallowed by it), then SIGKILL at
    ``timeout``. The tests pass ``resend=False``: one SIGINT must be enough for a node.
    """
    for p in procs:
        if p.alive():
            p.proc.send_signal(signal.SIGINT)
    start = time.monotonic()
    resent = not resend
    while any(p.alive() for p in procs):
        elapsed = time.monotonic() - start
        if elapsed > timeout:
            for p in procs:
                if p.alive():
                    p.proc.kill()
            break
        if not resent and elapsed > timeout / 3:
            resent = True
            for p in procs:
                if p.alive():
                    p.proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
    return {p.name: p.proc.wait(timeout=10.0) for p in procs}
