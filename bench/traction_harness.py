"""ROS-free comparison of proposed and traction on the step and the slope (package PID).

The closed loop of ``chugo_vehicle.sim.harness`` with the package's own controller pieces:
references from ``Kinematics.wheel_references`` (true configuration of the previous sample,
as the node graph has it), ``WheelPid`` (eq. 17, kp 0.3, ki 3.0) and, for ``traction``, the
load estimate and the allocation before eq. (19). One seed per case: a direction check, not
statistics (those come from ``chugo experiment``).

    .venv/bin/python bench/traction_harness.py [MU ...]    # default 0.8 0.9 1.0
"""
from __future__ import annotations

import math
import sys

import numpy as np

from chugo_vehicle.core.allocation import TorqueAllocator
from chugo_vehicle.core.kinematics import FLAT, Kinematics, ReferenceModel
from chugo_vehicle.core.loads import LoadModel
from chugo_vehicle.core.pid import PidGains, WheelPid
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.simulator import RunState, VehicleSimulator


def run(vehicle, scenario: str, mu: float, mode: str, traction_mu: float, seed: int = 0):
    """Return (status text, t [s], mean |slip| [m/s], infeasible share) of one run."""
    model = ReferenceModel.parse(mode)
    kin = Kinematics(vehicle)
    loads = LoadModel(vehicle)
    allocator = TorqueAllocator(vehicle, traction_mu)
    signs = np.array([w.sign for w in vehicle.wheels], dtype=float)
    x_wheels = np.array([w.drives_x for w in vehicle.wheels])
    config = load_sim_config(profile='climbing', wheel_mu=mu)
    with VehicleSimulator(vehicle, config, load_scenario(scenario), seed=seed) as sim:
        tau_max = sim.torque_limit_nm
        pid = WheelPid(len(vehicle.wheels), PidGains(0.3, 3.0, 0.0, tau_max))
        heading = sim.scenario.start_yaw_rad
        twist0 = np.array(sim.scenario.command, dtype=float)
        sample = sim.sample()
        q_prev = FLAT
        slips, infeasible, steps = [], 0, 0
        while sim.status.state is RunState.RUNNING:
            truth = sample.truth
            q = q_prev if model is not ReferenceModel.FIXED else FLAT
            twist = twist0.copy()
            twist[2] = 2.0 * math.remainder(heading - truth.yaw_rad, 2 * math.pi)
            ref, _ = kin.wheel_references(twist, q, model)
            out = pid.update(ref, sample.wheel_velocity_radps, sim.control_period_s)
            tau = out.torque_nm
            if model is ReferenceModel.TRACTION:
                result = allocator.allocate(out.raw_torque_nm, loads.estimate(q).wheel_n,
                                            tau_max)
                tau = result.torque_nm
                infeasible += not result.feasible
            sim.apply_torques(tau)
            slip = signs * sample.wheel_velocity_radps * vehicle.wheel_radius_m - \
                truth.axle_speed_mps
            slips.append(np.mean(np.abs(slip[x_wheels])))
            q_prev = truth.configuration
            sample = sim.step()
            steps += 1
        status = sim.status
    return status.text, status.t_s, float(np.mean(slips)), infeasible / max(steps, 1)


def main(argv) -> int:
    """Print one line per (scenario, μ, mode)."""
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    mus = [float(a) for a in argv] or [0.8, 0.9, 1.0]
    for scenario in ('step', 'slope'):
        for mu in mus:
            for mode, traction_mu in (('fixed', 0.0), ('proposed', 0.0), ('traction', 0.4),
                                      ('traction', mu)):
                text, t, slip, share = run(vehicle, scenario, mu, mode, traction_mu or 0.4)
                label = mode if mode != 'traction' else f'traction mu_hat {traction_mu:.1f}'
                print(f'{scenario:5s} mu {mu:.1f} {label:22s} {text:10s} t {t:6.2f} s  '
                      f'mean|slip| {slip:.4f} m/s  infeasible {share:.0%}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
