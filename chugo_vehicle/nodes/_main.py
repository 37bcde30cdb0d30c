"""The Jazzy main every node executable shares.

Executor of the four control nodes: ``CHUGO_EXECUTOR=events`` (default) spins them with
``rclpy.experimental.EventsExecutor`` (rclpy >= 7.1.4), ``CHUGO_EXECUTOR=single`` with rclpy's
``SingleThreadedExecutor``. Every other node (simulator, bag nodes) keeps the single-threaded
one. See ``docs/performance.md``.
"""
from __future__ import annotations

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

#: The nodes (by node name) whose executor ``CHUGO_EXECUTOR`` chooses (default: events).
CONTROL_NODES = ('sensor_bridge', 'body_estimator', 'reference_generator',
                 'traction_controller')


def run_node(node_factory, args=None, executor_factory=None) -> int:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM.

    rclpy's own signal handlers are replaced by ones that only ask the spin loop to stop, so
    a stop always lands between two callbacks: a message the executor has taken is always
    handed to its callback (an exception raised between the take and the callback would
    lose it). A second signal during the shutdown falls back to Python's default
    behaviour.

    :param node_factory: callable returning the node (called after ``rclpy.init``).
    :param executor_factory: optional callable returning an executor; default from
        ``CHUGO_EXECUTOR`` (:func:`default_executor`).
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
    node = None
    code = 0
    try:
        node = node_factory()
        if executor_factory is None:
            executor = default_executor(node.get_name() in CONTROL_NODES)
        else:
            executor = executor_factory()
        executor.add_node(node)
        # spin_once in a loop, not spin(): the stop flag is checked between callbacks, and
        # an idle node stays idle (EventsExecutor.spin() of the pinned rclpy polls at 100 %
        # CPU with nothing to do; spin_once waits).
        while not stop.requested and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ChugoError, ParameterException, NameValidationException, RCLError) as exc:
        print(f'error: {_one_line(exc)}', file=sys.stderr)
        code = 1
    finally:
        try:
            if node is not None:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            stop.restore()
    return code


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
    """Return the executor of a node: ``CHUGO_EXECUTOR`` for a control node, else single."""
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
