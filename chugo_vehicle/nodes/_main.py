"""The Jazzy main every node executable shares.

Executor of the four control nodes and the simulator: ``CHUGO_EXECUTOR=events`` (default)
spins them with ``rclpy.experimental.EventsExecutor`` (rclpy >= 7.1.4),
``CHUGO_EXECUTOR=single`` with rclpy's ``SingleThreadedExecutor``. The bag nodes keep the
single-threaded one. :func:`run_nodes` spins several nodes in one process on one executor
(``control_stack``). See ``docs/performance.md``.

Garbage collector: once the nodes are built, everything alive is frozen out of the cyclic
collector (``gc.freeze``) and the young generation's threshold is raised
(:data:`GC_THRESHOLD`): per sample the nodes allocate messages and small arrays that
reference counting frees, so a collection every 700 allocations scanned the whole
start-up heap for nothing (2-15 % of each process's CPU in ``bench/profile_loop.py``).

Profiling: ``CHUGO_PROFILE_DIR=DIR`` in a node's environment runs its spin loop under
cProfile and writes ``DIR/<node name>_<pid>.pstats`` at the stop (``bench/profile_loop.py``
samples with py-spy instead, which does not slow the loop as much).
"""
from __future__ import annotations

import gc
import os
import re
import signal
import sys
import tempfile
import threading

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.ros_env import apply_ros_environment

#: Set by a supervisor (``chugo run``) to its pid: the node then stops when that process
#: dies, however it dies (SIGTERM from the kernel via PR_SET_PDEATHSIG, a clean stop).
PARENT_PID_ENV = 'CHUGO_PARENT_PID'

#: The control nodes (node and executable names) between the simulator and the wheels.
CONTROL_NODES = ('sensor_bridge', 'body_estimator', 'reference_generator',
                 'traction_controller')
#: The nodes whose executor ``CHUGO_EXECUTOR`` chooses (default: events); others get the
#: single-threaded one.
EVENTS_EXECUTOR_NODES = CONTROL_NODES + ('vehicle_sim',)
#: Cyclic-GC thresholds once the nodes are built (Python's default: 700, 10, 10).
GC_THRESHOLD = (20000, 20, 20)
PROFILE_ENV = 'CHUGO_PROFILE_DIR'


def run_node(node_factory, args=None, executor_factory=None) -> int:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM.

    One node: :func:`run_nodes` with one factory.
    """
    return run_nodes([node_factory], args=args, executor_factory=executor_factory)


def run_nodes(node_factories, args=None, executor_factory=None, connect=None) -> int:
    """Init rclpy, build the nodes, spin them on one executor, shut down cleanly.

    rclpy's own signal handlers are replaced by ones that only ask the spin loop to stop, so
    a stop always lands between two callbacks: a message the executor has taken is always
    handed to its callback (an exception raised between the take and the callback would
    lose it). A second signal during the shutdown falls back to Python's default
    behaviour.

    :param node_factories: callables returning the nodes (called after ``rclpy.init``, in
        order; every node gets the same command line, ``-p node:name:=value`` targets one).
    :param executor_factory: optional callable returning an executor; default from
        ``CHUGO_EXECUTOR`` (:func:`default_executor`) if every node is one of
        :data:`EVENTS_EXECUTOR_NODES`, else the single-threaded one.
    :returns: the process exit code (0 on a clean stop, 1 on a configuration error: a bad
        command line, parameter file or parameter value gives one line on stderr, never a
        traceback).
    """
    if not die_with_parent():
        print('error: the supervising process is gone', file=sys.stderr)
        return 1
    apply_ros_environment()
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import NameValidationException, ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    stop = StopRequest()
    try:
        with _stderr_kept_on_success():  # rcl logs its own lines before raising
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        print(f'error: {_one_line(exc)}', file=sys.stderr)
        return 1
    stop.install()
    nodes = []
    code = 0
    profiler = None
    try:
        for factory in node_factories:
            nodes.append(factory())
        if connect is not None:
            connect(nodes)
        if executor_factory is None:
            executor = default_executor(all(n.get_name() in EVENTS_EXECUTOR_NODES for n in nodes))
        else:
            executor = executor_factory()
        for node in nodes:
            executor.add_node(node)
        quiet_garbage_collector()
        profiler = _start_profiler()
        context = nodes[0].context
        # spin_once in a loop, not spin(): the stop flag is checked between callbacks, and
        # an idle node stays idle (EventsExecutor.spin() of the pinned rclpy polls at 100 %
        # CPU with nothing to do; spin_once waits).
        while not stop.requested and rclpy.ok(context=context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ChugoError, ParameterException, NameValidationException, RCLError) as exc:
        print(f'error: {_one_line(exc)}', file=sys.stderr)
        code = 1
    finally:
        try:
            _stop_profiler(profiler, nodes)
            for node in reversed(nodes):
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            stop.restore()
    return code


def quiet_garbage_collector() -> None:
    """Freeze the start-up heap out of the cyclic GC and collect the young generation rarely.

    Nothing the nodes compute changes: only when cyclic garbage (there is little; messages
    and arrays are freed by reference counting) is found.
    """
    gc.collect()
    gc.freeze()
    gc.set_threshold(*GC_THRESHOLD)


def _start_profiler():
    """Start cProfile if ``CHUGO_PROFILE_DIR`` is set (else return None)."""
    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile
    profiler = cProfile.Profile()
    profiler.enable()
    return profiler


def _stop_profiler(profiler, nodes) -> None:
    """Write the profile as ``<dir>/<first node>_<pid>.pstats``."""
    if profiler is None:
        return
    profiler.disable()
    name = nodes[0].get_name() if nodes else 'node'
    directory = os.environ[PROFILE_ENV]
    os.makedirs(directory, exist_ok=True)
    profiler.dump_stats(os.path.join(directory, f'{name}_{os.getpid()}.pstats'))


def die_with_parent() -> bool:
    """Ask the kernel for SIGTERM when the process named by ``PARENT_PID_ENV`` dies.

    :returns: False if that process is already gone (this one is then an orphan).
    """
    text = os.environ.get(PARENT_PID_ENV, '')
    if not text.isdigit():
        return True
    if sys.platform.startswith('linux'):
        import ctypes
        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    # After prctl: a parent that died before it is seen here, not missed.
    return os.getppid() == int(text)


class _stderr_kept_on_success:
    """Hold what C code writes to fd 2 in a block; pass it on only if the block succeeds."""

    def __enter__(self):
        self._saved = None
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):
            return self                    # no usable fd 2: nothing to hold
        self._saved = saved
        self._tmp = tempfile.TemporaryFile()
        os.dup2(self._tmp.fileno(), 2)
        return self

    def __exit__(self, exc_type, *rest) -> None:
        if self._saved is None:
            return
        os.dup2(self._saved, 2)
        os.close(self._saved)
        with self._tmp:
            self._tmp.seek(0)
            held = self._tmp.read()
        if exc_type is None and held:
            os.write(2, held)


def _one_line(exc: BaseException) -> str:
    """Return an error as one line, without rcl's source locations (', at file.c:123')."""
    text = ' '.join(str(exc).split())
    return re.sub(r',? at /\S+\.c(pp)?:\d+', '', text).strip() or type(exc).__name__


class StopRequest:
    """SIGINT/SIGTERM handlers that set a flag instead of raising inside a callback."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested = False
        self._previous = {}

    def install(self) -> None:
        """Install the handlers (main thread only; elsewhere a no-op)."""
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.requested:  # a second signal: stop waiting for a clean shutdown
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        """Put back the handlers that were there before :meth:`install`."""
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()


def default_executor(control_node: bool = True):
    """Return the executor: ``CHUGO_EXECUTOR`` for the control nodes and the simulator."""
    kind = 'single'
    if control_node:
        kind = os.environ.get('CHUGO_EXECUTOR', 'events').strip().lower() or 'events'
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind != 'single':
        raise ChugoError(f'CHUGO_EXECUTOR must be single or events, got {kind!r}')
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()
