"""Run ``chugo run ...`` with the four control nodes in one ``control_stack`` process.

What the supervisor (``cli/run.py``) would do to use ``control_stack``: collect each control
node's ``--params-file`` and ``-p k:=v`` overrides and start one process with them as
``-p NODE:k:=v`` (:func:`chugo_vehicle.nodes.control_stack.stack_args`). This script does it
by wrapping ``Graph.start`` (nothing else of ``chugo run`` changes), for the tests and the
benches: ``python bench/stack_run.py [--driver-events] [--four] run step --profile climbing
...``.
"""
import sys

from chugo_vehicle.cli import run as run_module
from chugo_vehicle.cli.main import main as chugo_main
from chugo_vehicle.nodes.control_stack import NODES, stack_args

_start = run_module.Graph.start


def _split(argv: list) -> tuple:
    """Return (params files, ['k:=v', ...]) of one node's ``--ros-args`` command line."""
    files, items = [], []
    it = iter(argv)
    for arg in it:
        if arg == '--params-file':
            files.append(next(it))
        elif arg in ('-p', '--param'):
            items.append(next(it))
    return files, items


def start(graph, name: str, argv: list) -> None:
    """Start the other nodes as usual; the four control nodes as one control_stack."""
    if name not in NODES:
        _start(graph, name, argv)
        return
    pending = graph.__dict__.setdefault('_stack_pending', {})
    pending[name] = _split(argv)
    if len(pending) < len(NODES):
        return
    files = list(dict.fromkeys(f for node in NODES for f in pending[node][0]))
    merged = ['--ros-args']
    for path in files:
        merged += ['--params-file', path]
    merged += stack_args({node: pending[node][1] for node in NODES})
    graph.__dict__.pop('_stack_pending')
    _start(graph, 'control_stack', merged)


def _driver_on_events_executor() -> None:
    """Make the driver's node (``cli/run.py`` ``_Watcher``) spin on the events executor."""
    import rclpy.executors
    from rclpy.experimental import EventsExecutor
    rclpy.executors.SingleThreadedExecutor = lambda context=None: EventsExecutor(
        context=context)


def main() -> int:
    """Run the chugo command line with the wrapped Graph.start.

    ``--driver-events`` (before the chugo arguments): the driver's own node spins on the
    events executor as well (what ``cli/run.py`` could do; measured in
    ``bench/results/loop_profile.md``). ``--four``: keep the four control processes.
    """
    argv = sys.argv[1:]
    if argv[:1] == ['--driver-events']:
        argv = argv[1:]
        _driver_on_events_executor()
    if argv[:1] == ['--four']:
        argv = argv[1:]
    else:
        run_module.Graph.start = start
    return chugo_main(argv)


if __name__ == '__main__':
    sys.exit(main())
