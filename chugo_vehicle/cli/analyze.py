"""``chugo analyze BAG``: the paper's slip and disturbance tables for a recorded run."""
from __future__ import annotations

import json
from pathlib import Path

from chugo_vehicle.bag.reader import open_verified
from chugo_vehicle.core.metrics import evaluate
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.series import configuration_error, load_run
from chugo_vehicle.eval.tables import single_run_markdown
from chugo_vehicle.paths import config_path


def add_parser(subparsers) -> None:
    """Register ``chugo analyze``."""
    parser = subparsers.add_parser('analyze', help=__doc__.split(':', 1)[1].strip())
    parser.add_argument('bag', nargs='+', help='bag directory or .mcap file')
    parser.add_argument('--vehicle', default=None, help='vehicle description YAML')
    parser.add_argument('--json', dest='json_path', default=None,
                        help='also write the figures as JSON to this file')
    parser.add_argument('--min-speed', type=float, default=0.5,
                        help='count samples with |omega| and |omega_ref| above this [rad/s]')
    parser.add_argument('--t-start', type=float, default=0.5,
                        help='ignore the first seconds (start-up) [s]')
    parser.set_defaults(func=run)


def run(args) -> int:
    """Print Markdown tables for each bag; optionally write JSON."""
    vehicle = load_vehicle(args.vehicle or config_path('vehicle.yaml'))
    figures = {}
    for bag in args.bag:
        open_verified(bag).close()  # damaged or unclosed: one line, exit 1 (not wrong numbers)
        recorded = load_run(bag, vehicle)
        evaluation = evaluate(recorded.series, min_speed_rad_s=args.min_speed,
                              t_start=args.t_start)
        print(single_run_markdown(Path(bag).name, evaluation))
        errors = configuration_error(recorded)
        if errors:
            print('| estimate | RMS error [deg] | max error [deg] |\n|---|---:|---:|')
            for name, err in errors.items():
                print(f'| {name} | {err["rms_deg"]:.2f} | {err["max_deg"]:.2f} |')
            print()
        figures[str(bag)] = {**evaluation.as_dict(), 'configuration_error': errors}
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(figures, indent=2) + '\n')
    return 0
