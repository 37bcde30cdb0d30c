"""``chugo kinematics``: print wheel references for a few body configurations."""
from __future__ import annotations

import math

from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics, ReferenceModel
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path

#: (label, q in degrees: theta_a, theta_b, alpha_rear, alpha_middle, alpha_front)
CASES = [
    ('flat floor', (0, 0, 0, 0, 0)),
    ('front wheels on the 45 deg slope', (17.0, 0.0, 0, 0, 45)),
    ('middle wheel on the 45 deg slope (paper eq. 6)', (-10.0, 10.0, 0, 45, 0)),
    ('front wheels climbing a step face', (25.0, 0.0, 0, 0, 90)),
    ('rear wheels at a step face', (0.0, 12.8, 90, 0, 0)),
]


def add_parser(subparsers) -> None:
    """Register ``chugo kinematics``."""
    parser = subparsers.add_parser('kinematics', help=__doc__.split(':', 1)[1].strip())
    parser.add_argument('--vehicle', default=None, help='vehicle description YAML')
    parser.add_argument('--speed', type=float, default=0.25,
                        help='reference axle speed xdot [m/s] (Table I: 0.25)')
    parser.set_defaults(func=run)


def run(args) -> int:
    """Print proposed and fixed references for each case."""
    vehicle = load_vehicle(args.vehicle or config_path('vehicle.yaml'))
    kin = Kinematics(vehicle)
    names = ' '.join(f'{n:>8}' for n in vehicle.wheel_names)
    print(f'{vehicle.name}: wheel references [rad/s] for xdot = {args.speed} m/s')
    for label, degrees in CASES:
        q = BodyConfiguration(*(math.radians(d) for d in degrees))
        print(f'\n{label}: theta_a={degrees[0]} theta_b={degrees[1]} '
              f'alpha(rear, middle, front)={degrees[2:]} deg')
        print(f'  {"model":<9}{names}')
        for model in (ReferenceModel.PROPOSED, ReferenceModel.FIXED):
            omega, result = kin.wheel_references([args.speed, 0.0, 0.0], q, model)
            values = ' '.join(f'{w:8.3f}' for w in omega)
            flag = '  (near-singular: bounded)' if result.near_singular else ''
            print(f'  {model.value:<9}{values}{flag}')
    return 0
