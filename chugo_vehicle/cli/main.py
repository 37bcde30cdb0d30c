"""``chugo``: run scenarios, experiments, analyses and bag tools.

Each subcommand lives in its own module exposing ``add_parser(subparsers)``, which registers
the subcommand and sets ``func`` (taking the parsed args, returning an exit code).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from chugo_vehicle.core.errors import ChugoError

SUBCOMMAND_MODULES = ('run', 'experiment', 'analyze', 'bag', 'demo_kinematics')


def version() -> str:
    """Return the installed package's version number (from package.xml via setup.py)."""
    from importlib.metadata import PackageNotFoundError, version as dist_version
    try:
        return dist_version('chugo_vehicle')
    except PackageNotFoundError:
        return 'unknown'


def build_parser() -> argparse.ArgumentParser:
    """Return the parser with every available subcommand registered."""
    parser = argparse.ArgumentParser(prog='chugo', description=__doc__.splitlines()[0])
    parser.add_argument('--version', action='version', version=f'chugo {version()}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f'chugo_vehicle.cli.{name}')
        except ModuleNotFoundError as exc:
            if exc.name == f'chugo_vehicle.cli.{name}':
                continue  # not built yet
            raise
        module.add_parser(subparsers)
    return parser


def main(argv=None) -> int:
    """Entry point of ``chugo``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, 'func', None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ChugoError as exc:
        print(f'chugo: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('chugo: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
