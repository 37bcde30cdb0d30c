"""Run ``chugo ...`` with ``chugo run``'s control nodes in one ``control_stack`` process.

Kept for the benches and scripts that called it before ``chugo run --control-stack`` existed:
``python bench/stack_run.py [--driver-events] [--four] run step --profile climbing ...`` is
``chugo run --control-stack step --profile climbing ...``. ``--driver-events`` is accepted
and ignored (the driver always spins on the events executor now); ``--four`` keeps the four
control processes (no ``--control-stack``).
"""
import sys

from chugo_vehicle.cli.main import main as chugo_main


def main() -> int:
    """Run the chugo command line, with ``--control-stack`` added to ``run``."""
    argv = sys.argv[1:]
    if argv[:1] == ['--driver-events']:
        argv = argv[1:]
    four = argv[:1] == ['--four']
    if four:
        argv = argv[1:]
    if argv[:1] == ['run'] and not four:
        argv = ['run', '--control-stack'] + argv[1:]
    return chugo_main(argv)


if __name__ == '__main__':
    sys.exit(main())
