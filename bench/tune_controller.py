"""Choose the traction controller's PID gains (eq. 17) on the fixed baseline, reproducibly.

Procedure (``docs/tuning.md``):

1. Discrete stability. Each candidate (kp, ki, kd) is closed around the wheel's rotational
   inertia as the controller sees it at 100 Hz with a zero-order hold — ``WheelPid``'s exact
   law (integral including the current error, derivative on the first-order-filtered
   measurement) on ω[k+1] = ω[k] + dt/I · τ[k]. Two inertias bound the real plant: the *free*
   wheel (rotor reflected through the gearbox + the wheel itself: what the loop sees at high
   frequency, where the soft contact decouples the wheel from the vehicle, or with a wheel in
   the air) and the *loaded* wheel (plus its share m·r²/n of the vehicle mass, n = wheels
   pushing along x). The spectral radius of the closed loop must stay below ``--max-radius``
   for the free wheel and below 1 for the loaded one; others are rejected unsimulated.
2. Simulation. Each stable candidate drives the ROS-free harness
   (``chugo_vehicle.sim.harness.run_closed_loop`` with ``ReferenceModel.FIXED``: the flat
   Jacobian, exactly the node graph's fixed mode) on the flat 1 m cruise and the 45° slope
   (``--profile``). The package's metrics (``core/metrics.evaluate``, t_start 0.5 s) give the
   eq. (21) disturbance of each run.
3. Constraints and objective. A candidate qualifies if both runs succeed, the wheel speed's
   overshoot at the start step (0 → 0.25 m/s) is at most ``--max-overshoot`` percent and the
   flat cruise shows no limit cycle (peak-to-peak wheel speed after 2 s under 1 % of the
   reference). A candidate's score is the worst flat + slope mean |disturbance| over itself
   and its grid neighbours (one kp or ki step away, same kd; a neighbour that failed a run,
   limit-cycled or was rejected as unstable scores infinity), so the choice sits inside a
   region that works rather than on a lucky point next to a cliff. The least score wins.

Usage: ``nice -n 10 .venv/bin/python bench/tune_controller.py [--profile slope_mu04] [--quick]``
writes ``bench/results/tuning.{json,md}``. Deterministic: same code and config, same result.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import ReferenceModel
from chugo_vehicle.core.metrics import evaluate, RunSeries
from chugo_vehicle.core.params import default_pid_gains
from chugo_vehicle.core.pid import PidGains
from chugo_vehicle.core.vehicle import load_vehicle, VehicleDescription
from chugo_vehicle.paths import config_path
from chugo_vehicle.sim.config import load_scenario, load_sim_config
from chugo_vehicle.sim.harness import run_closed_loop, RunTrace, TrackerGains
from chugo_vehicle.sim.simulator import VehicleSimulator

RESULTS = Path(__file__).resolve().parent / 'results'
T_START_S = 0.5                    # as the evaluation (eval/episode.py)
BEFORE = (0.3, 3.0, 0.0)           # the gains before this procedure
GRID = {'kp': (0.2, 0.3, 0.4, 0.5), 'ki': (10.0, 20.0, 30.0, 45.0, 60.0), 'kd': (0.0, 0.002)}
QUICK_GRID = {'kp': (0.2, 0.3), 'ki': (20.0, 30.0), 'kd': (0.0,)}


# ---------------------------------------------------------------- discrete stability
def wheel_inertias(vehicle: VehicleDescription) -> dict:
    """Return the free and loaded wheel inertias [kg·m²] about the axle.

    Free: the solid wheel's 0.5·m·r² plus the reflected rotor (the URDF's axle inertia,
    ``sim/urdf.py``). Loaded: plus m_vehicle·r² shared by the wheels that push along x.
    """
    r = vehicle.wheel_radius_m
    free = 0.5 * vehicle.wheel_mass_kg * r * r + vehicle.reflected_inertia_kgm2
    mass = sum(link.mass_kg for link in vehicle.links.values())
    pushing = sum(1 for w in vehicle.wheels if w.drives_x)
    return {'free_kgm2': free, 'loaded_kgm2': free + mass * r * r / pushing,
            'vehicle_mass_kg': mass, 'pushing_wheels': pushing}


def closed_loop_matrix(gains: PidGains, inertia: float, dt: float) -> np.ndarray:
    """Return A of x[k+1] = A·x[k], x = (ω, ∫e, ω_filtered), for WheelPid on I·ω̇ = τ."""
    b = dt / inertia
    a = dt / (gains.derivative_filter_s + dt)
    kp, ki, kd = gains.kp, gains.ki, gains.kd
    return np.array([[1.0 - b * (kp + ki * dt + kd * a / dt), b * ki, b * kd * a / dt],
                     [-dt, 1.0, 0.0],
                     [a, 0.0, 1.0 - a]])


def stability(gains: PidGains, inertia: float, dt: float) -> dict:
    """Return the closed-loop poles' spectral radius and the dominant pole's ζ and ωn."""
    a_cl = closed_loop_matrix(gains, inertia, dt)
    # Without kd the filter state is decoupled (its pole 1 − a is no property of the loop).
    poles = np.linalg.eigvals(a_cl if gains.kd > 0.0 else a_cl[:2, :2])
    radius = float(np.max(np.abs(poles)))
    z = complex(poles[np.argmax(np.abs(poles))])
    if z == 0:
        return {'radius': radius, 'zeta': 1.0, 'wn_radps': float('inf')}
    s = np.log(z) / dt
    wn = abs(s)
    zeta = -s.real / wn if wn > 0 else 1.0
    return {'radius': round(radius, 4), 'zeta': round(float(zeta), 3),
            'wn_radps': round(float(wn), 1)}


def model_step(gains: PidGains, inertia: float, dt: float, steps: int = 200) -> dict:
    """Return overshoot [%], 10–90 % rise and 2 % settling time [s] of the linear model."""
    a_cl = closed_loop_matrix(gains, inertia, dt)
    # Reference step of 1: the error is 1 − ω, so the input enters ω and ∫e additively.
    b = dt / inertia
    x = np.zeros(3)
    inp = np.array([b * (gains.kp + gains.ki * dt), dt, 0.0])
    omega = []
    for _ in range(steps):
        x = a_cl @ x + inp
        omega.append(x[0])
        if not np.isfinite(x[0]) or abs(x[0]) > 1e6:
            return {'overshoot_pct': float('inf'), 'rise_s': None, 'settling_s': None}
    return step_figures(np.arange(1, steps + 1) * dt, np.array(omega), 1.0)


def step_figures(t: np.ndarray, omega: np.ndarray, target: float, band: float = 0.02) -> dict:
    """Return overshoot [%], 10–90 % rise time and ±band settling time [s] of a step."""
    y = omega / target
    overshoot = max(0.0, float(np.max(y)) - 1.0) * 100.0
    above10 = np.nonzero(y >= 0.1)[0]
    above90 = np.nonzero(y >= 0.9)[0]
    rise = float(t[above90[0]] - t[above10[0]]) if above10.size and above90.size else None
    outside = np.nonzero(np.abs(y - 1.0) > band)[0]
    if outside.size == 0:
        settling = float(t[0])
    elif outside[-1] + 1 < len(t):
        settling = float(t[outside[-1] + 1])
    else:
        settling = None
    return {'overshoot_pct': round(overshoot, 2),
            'rise_s': None if rise is None else round(rise, 3),
            'settling_s': None if settling is None else round(settling, 3)}


# ---------------------------------------------------------------- simulation
def series_from_trace(trace: RunTrace, vehicle: VehicleDescription) -> RunSeries:
    """Return the metrics' RunSeries of a harness trace (as eval/series.py builds one)."""
    a = trace.arrays()
    middle = [i for i, w in enumerate(vehicle.wheels) if w.group == 'middle' and w.drives_x]
    return RunSeries(
        t=a['t_s'] - a['t_s'][0], wheel_names=vehicle.wheel_names,
        groups={w.name: w.group for w in vehicle.wheels},
        drives_x=[w.drives_x for w in vehicle.wheels],
        signs=[w.sign for w in vehicle.wheels], wheel_radius_m=vehicle.wheel_radius_m,
        omega=a['wheel_velocity_radps'], omega_ref=a['reference_radps'],
        effort=a['torque_nm'], reference_speed=a['axle_speed_mps'][:, middle].mean(axis=1),
        axle_speed=a['axle_speed_mps'], normal_force=a['normal_force_n'],
        torque_limit_nm=vehicle.motor.torque_limit_nm, x_position=a['base_xyz_m'][:, 0])


def simulate(vehicle, scenario: str, profile: str, gains: PidGains) -> tuple:
    """Run the fixed baseline once; return (status, trace, the vehicle simulated)."""
    config = load_sim_config(profile=profile)
    with VehicleSimulator(vehicle, config, load_scenario(scenario), seed=0) as sim:
        trace = run_closed_loop(sim, ReferenceModel.FIXED, gains=TrackerGains(pid=gains))
        return trace.status, trace, sim.vehicle


def flat_figures(trace: RunTrace, vehicle) -> dict:
    """Return the start step's figures and the cruise's limit-cycle amplitude (middle wheel)."""
    a = trace.arrays()
    k = next(i for i, w in enumerate(vehicle.wheels) if w.group == 'middle' and w.drives_x)
    t, omega, ref = a['t_s'], a['wheel_velocity_radps'][:, k], a['reference_radps'][:, k]
    target = float(np.median(ref))
    step = step_figures(t, omega, target)
    push = [i for i, w in enumerate(vehicle.wheels) if w.drives_x]
    late = t >= 2.0
    ripple = np.ptp(a['wheel_velocity_radps'][late][:, push], axis=0) / abs(target)
    step['cruise_ripple_pct'] = round(float(ripple.max()) * 100.0, 3)
    return step


def evaluate_candidate(vehicle, kp, ki, kd, args, dt, inertias) -> dict:
    """Check the stability of one candidate; simulate it if stable; return its row."""
    gains = PidGains(kp=kp, ki=ki, kd=kd, torque_max_nm=vehicle.motor.torque_limit_nm)
    row = {'kp': kp, 'ki': ki, 'kd': kd,
           'free': stability(gains, inertias['free_kgm2'], dt),
           'loaded': stability(gains, inertias['loaded_kgm2'], dt)}
    row['stable'] = row['free']['radius'] <= args.max_radius and row['loaded']['radius'] < 1.0
    if not row['stable'] and not args.simulate_unstable:
        row['qualifies'] = False
        row['why'] = 'rejected by the stability check'
        row['objective'] = math.inf
        return row
    for scenario in ('flat', 'slope'):
        status, trace, simulated = simulate(vehicle, scenario, args.profile, gains)
        ev = evaluate(series_from_trace(trace, simulated), t_start=T_START_S)
        row[scenario] = {'status': status.text, 't_s': round(status.t_s, 2),
                         'disturbance_pct': round(ev.disturbance.groups['average'], 3),
                         'disturbance_groups_pct': {g: round(v, 3) for g, v in
                                                    ev.disturbance.groups.items()},
                         'slip_pct': round(ev.slip.groups['average'], 3),
                         'peak_torque_nm': round(ev.peak_torque_nm, 2)}
        if scenario == 'flat':
            row['flat'].update(flat_figures(trace, simulated))
    ok = row['flat']['status'] == 'success' and row['slope']['status'] == 'success'
    why = [] if ok else ['a run failed']
    if row['flat']['overshoot_pct'] > args.max_overshoot:
        why.append('overshoot')
    if row['flat']['cruise_ripple_pct'] > 1.0:
        why.append('limit cycle')
    if not row['stable']:
        why.append('unstable')
    row['qualifies'] = not why
    row['why'] = ', '.join(why)
    row['objective'] = round(row['flat']['disturbance_pct'] + row['slope']['disturbance_pct'],
                             3)
    return row


def _works(row: dict) -> bool:
    return 'flat' in row and row['stable'] and row['flat']['status'] == 'success' and \
        row['slope']['status'] == 'success' and row['flat']['cruise_ripple_pct'] <= 1.0


def robust_scores(rows: list, grid: dict) -> None:
    """Set each row's ``score``: its worst objective over itself and its grid neighbours."""
    index = {(grid['kp'].index(r['kp']), grid['ki'].index(r['ki']), r['kd']): r for r in rows}
    for (i, j, kd), row in index.items():
        scores = []
        for di, dj in ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)):
            other = index.get((i + di, j + dj, kd))
            if other is not None:
                scores.append(other['objective'] if _works(other) else math.inf)
        row['score'] = max(scores)


def markdown(result: dict) -> str:
    """Return the report of one tuning run."""
    c, b = result['chosen'], result['before']
    lines = [
        '# Controller tuning (fixed baseline, ROS-free harness)', '',
        f"Profile `{result['profile']}`, control period {result['control_period_s']} s, "
        f'objective: flat + slope mean |disturbance| (eq. 21, t_start {T_START_S} s), '
        f"constraints: both runs succeed, start-step overshoot ≤ {result['max_overshoot_pct']} %, "
        f"cruise ripple ≤ 1 %, free-wheel spectral radius ≤ {result['max_radius']}. "
        f"Wall time {result['wall_s']} s. Rerun: `nice -n 10 .venv/bin/python "
        f"bench/tune_controller.py --profile {result['profile']}`.", '',
        f"Inertias: free wheel {result['inertia']['free_kgm2']:.5f} kg·m², loaded wheel "
        f"{result['inertia']['loaded_kgm2']:.5f} kg·m² (vehicle "
        f"{result['inertia']['vehicle_mass_kg']} kg over {result['inertia']['pushing_wheels']} "
        'wheels).', '',
        '## Result', '',
        '| | kp | ki | kd | flat dist. [%] | slope dist. [%] | slope slip [%] | '
        'start overshoot [%] | rise [s] | settling 2 % [s] | free radius | loaded radius / ζ |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for name, r in (('before', b), ('chosen', c)):
        lines.append(
            f"| {name} | {r['kp']} | {r['ki']} | {r['kd']} | {r['flat']['disturbance_pct']} | "
            f"{r['slope']['disturbance_pct']} ({r['slope']['status']}) | "
            f"{r['slope']['slip_pct']} | {r['flat']['overshoot_pct']} | {r['flat']['rise_s']} | "
            f"{r['flat']['settling_s']} | {r['free']['radius']} | "
            f"{r['loaded']['radius']} / {r['loaded']['zeta']} |")
    lines += ['', 'Linear-model step response of the chosen gains (reference step, no load):', '',
              '| wheel | overshoot [%] | rise [s] | settling 2 % [s] |', '|---|---|---|---|']
    for name in ('free', 'loaded'):
        m = result['chosen_model_step'][name]
        lines.append(f"| {name} | {m['overshoot_pct']} | {m['rise_s']} | {m['settling_s']} |")
    lines += ['', '## Grid', '',
              '| kp | ki | kd | free radius | loaded radius | flat dist. [%] | slope dist. [%] | '
              'slope | overshoot [%] | ripple [%] | score | qualifies |',
              '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in result['grid']:
        if 'flat' not in r:
            lines.append(f"| {r['kp']} | {r['ki']} | {r['kd']} | {r['free']['radius']} | "
                         f"{r['loaded']['radius']} | – | – | not run | – | – | – | "
                         f"no ({r['why']}) |")
            continue
        lines.append(
            f"| {r['kp']} | {r['ki']} | {r['kd']} | {r['free']['radius']} | "
            f"{r['loaded']['radius']} | {r['flat']['disturbance_pct']} | "
            f"{r['slope']['disturbance_pct']} | {r['slope']['status']} | "
            f"{r['flat']['overshoot_pct']} | {r['flat']['cruise_ripple_pct']} | {r['score']} | "
            f"{'yes' if r['qualifies'] else 'no (' + r['why'] + ')'} |")
    return '\n'.join(lines) + '\n'


def _finite(value):
    """Return ``value`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def main(argv=None) -> int:
    """Run the grid, choose the gains, write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--profile', default='slope_mu04',
                        help='simulator profile of both runs (config/sim.yaml)')
    parser.add_argument('--quick', action='store_true', help='a small grid (smoke test)')
    parser.add_argument('--max-overshoot', type=float, default=30.0, metavar='PCT',
                        help='largest wheel-speed overshoot at the start step [%%]')
    parser.add_argument('--max-radius', type=float, default=0.9,
                        help='largest free-wheel closed-loop spectral radius (margin to 1)')
    parser.add_argument('--simulate-unstable', action='store_true',
                        help='simulate candidates the stability check rejects too')
    parser.add_argument('--out', type=Path, default=RESULTS, help='results directory')
    args = parser.parse_args(argv)
    try:
        vehicle = load_vehicle(config_path('vehicle.yaml'))
        load_sim_config(profile=args.profile)
    except ChugoError as exc:
        print(f'tune_controller: {exc}', file=sys.stderr)
        return 2
    dt = load_sim_config(profile=args.profile).control_period_ns * 1e-9
    inertias = wheel_inertias(vehicle)
    grid = QUICK_GRID if args.quick else GRID
    start = time.perf_counter()
    rows = []
    for kp, ki, kd in itertools.product(grid['kp'], grid['ki'], grid['kd']):
        row = evaluate_candidate(vehicle, kp, ki, kd, args, dt, inertias)
        rows.append(row)
        keys = ('kp', 'ki', 'kd', 'qualifies', 'why', 'objective')
        print(json.dumps({k: row.get(k) for k in keys}), flush=True)
    before = next((r for r in rows if (r['kp'], r['ki'], r['kd']) == BEFORE), None)
    if before is None or 'flat' not in before:
        args_all = argparse.Namespace(**{**vars(args), 'simulate_unstable': True})
        before = evaluate_candidate(vehicle, *BEFORE, args_all, dt, inertias)
    robust_scores(rows, grid)
    qualified = [r for r in rows if r['qualifies'] and math.isfinite(r['score'])]
    if not qualified:
        print('tune_controller: no candidate qualifies', file=sys.stderr)
        return 1
    chosen = min(qualified, key=lambda r: r['score'])
    gains = PidGains(kp=chosen['kp'], ki=chosen['ki'], kd=chosen['kd'],
                     torque_max_nm=vehicle.motor.torque_limit_nm)
    current = default_pid_gains(vehicle.motor.torque_limit_nm)
    result = {
        'study': 'PID gains of eq. (17) chosen on the fixed baseline (bench/tune_controller.py)',
        'profile': args.profile, 'control_period_s': dt, 'max_overshoot_pct': args.max_overshoot,
        'max_radius': args.max_radius, 'inertia': inertias,
        'chosen': chosen, 'before': before,
        'chosen_model_step': {name: model_step(gains, inertias[f'{name}_kgm2'], dt)
                              for name in ('free', 'loaded')},
        'grid': rows, 'wall_s': round(time.perf_counter() - start, 1)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'tuning.json').write_text(json.dumps(_finite(result), indent=2) + '\n',
                                          encoding='utf-8')
    (args.out / 'tuning.md').write_text(markdown(result), encoding='utf-8')
    print(f"chosen kp {chosen['kp']} ki {chosen['ki']} kd {chosen['kd']}: flat "
          f"{chosen['flat']['disturbance_pct']} %, slope {chosen['slope']['disturbance_pct']} % "
          f"(before {before['flat']['disturbance_pct']} %, "
          f"{before['slope']['disturbance_pct']} %)")
    if not math.isclose(current.kp, chosen['kp']) or not math.isclose(current.ki, chosen['ki']) \
            or not math.isclose(current.kd, chosen['kd']):
        print('note: the package defaults (config/controller.yaml, core/params.py) differ: '
              f'kp {current.kp} ki {current.ki} kd {current.kd}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
