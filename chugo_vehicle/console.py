"""Console entry points: run a node's main (or ``chugo run``), then leave without teardown.

Once a node's ``main`` has returned, everything of ours is closed: the nodes destroyed, the
bag written, rclpy shut down (its logging too). What the interpreter would still do is
tear its modules down and run the middleware's C++ static destructors; with rclpy loaded
that took 0.15–0.2 s per process here, a fixed 100 ms sleep among it (``strace``). A graph
stops its processes in two rounds (the recorder first) and then its driver, so every run
paid that three times (``docs/performance.md``, "Start-up and stop"). These entry points
flush and leave with ``os._exit``. ``python -m chugo_vehicle.nodes.NAME`` and the node
modules' ``main`` called in-process keep the normal exit.
"""
from __future__ import annotations

import importlib
import logging
import os
import sys

#: ``chugo`` commands that leave this way: the other commands may hold worker pools or
#: temporary directories whose clean-up runs at the interpreter's exit.
FAST_EXIT_COMMANDS = ('run',)


def exit_now(code) -> None:
    """Flush Python's logging and the standard streams; end the process with ``code``."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # closed or gone: nothing left to lose
            pass
    os._exit(int(code or 0))


def _node(name: str):
    def entry() -> None:
        exit_now(importlib.import_module(f'chugo_vehicle.nodes.{name}').main())
    entry.__name__ = entry.__qualname__ = name
    entry.__doc__ = f'Run the {name} executable (``{name}:main``), then :func:`exit_now`.'
    return entry


sensor_bridge = _node('sensor_bridge')
body_estimator = _node('body_estimator')
reference_generator = _node('reference_generator')
traction_controller = _node('traction_controller')
vehicle_sim = _node('vehicle_sim')
bag_recorder = _node('bag_recorder')
bag_player = _node('bag_player')
control_stack = _node('control_stack')


def chugo() -> None:
    """Run the ``chugo`` command line; ``chugo run`` leaves with :func:`exit_now`."""
    from chugo_vehicle.cli.main import main
    code = main()
    if sys.argv[1:2] and sys.argv[1] in FAST_EXIT_COMMANDS:
        exit_now(code)
    sys.exit(code)
