"""The evaluation's direction on the real graph: fixed against proposed references.

Each run is a full ``chugo run`` (simulator + four control nodes over DDS, lockstep, climbing
profile), recorded to a bag and analysed like ``chugo experiment`` does. Margins are those
measured here (docs/evaluation.md; gains of docs/tuning.md): on the 45° slope proposed/fixed
slip 0.85, disturbance 0.96; on the 0.09 m step both ≈ 1.0 — the simulator shows no advantage
there, so the step test asserts what the proposed references do while the body bends
(Fig. 13) and that both modes cross, not a direction the runs do not show.
"""
from pathlib import Path

import numpy as np
import pytest

from chugo_vehicle.core.metrics import evaluate
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.series import load_run

CONFIG = Path(__file__).resolve().parent.parent / 'config'
VEHICLE = load_vehicle(CONFIG / 'vehicle.yaml')


def _run(scenario, mode, tmp_path):
    bag = tmp_path / f'{scenario}_{mode}'
    result = run_episode(EpisodeSpec(scenario, mode, 'climbing', 0), record=bag,
                         measure=False, timeout_s=300.0)
    recorded = load_run(bag, VEHICLE)
    return result, recorded, evaluate(recorded.series, t_start=0.5)


@pytest.mark.slow
def test_slope_proposed_below_fixed_on_both_ratios(tmp_path):
    """Simulation (1): proposed references give less slip and less disturbance than fixed."""
    fixed_run, _, fixed = _run('slope', 'fixed', tmp_path)
    proposed_run, _, proposed = _run('slope', 'proposed', tmp_path)
    assert fixed_run.outcome == 'success' and proposed_run.outcome == 'success'
    slip = proposed.slip.groups['average'] / fixed.slip.groups['average']
    disturbance = proposed.disturbance.groups['average'] / fixed.disturbance.groups['average']
    assert slip < 0.92, f'proposed/fixed slip {slip:.3f} (measured 0.85)'
    assert disturbance < 1.0, f'proposed/fixed disturbance {disturbance:.3f} (measured 0.96)'
    # With the tuned gains (docs/tuning.md: ki 30, the wheels track their references closely)
    # the gain sits in the middle and rear groups, which follow the front over the edge
    # (middle 5.1 % → 4.0 %, rear 6.6 % → 4.9 % measured); the front group is even
    # (7.2 % both; it was 8.1 % → 5.9 % with the earlier ki 3).
    assert proposed.slip.groups['middle'] < 0.9 * fixed.slip.groups['middle']
    assert proposed.slip.groups['rear'] < 0.9 * fixed.slip.groups['rear']


@pytest.mark.slow
def test_step_both_cross_and_proposed_references_follow_the_body(tmp_path):
    """Simulation (2): both cross; proposed raises each group's reference as it climbs."""
    fixed_run, fixed_rec, _ = _run('step', 'fixed', tmp_path)
    proposed_run, proposed_rec, _ = _run('step', 'proposed', tmp_path)
    assert fixed_run.outcome == 'success' and proposed_run.outcome == 'success'
    signs = np.array([w.sign for w in VEHICLE.wheels])
    names = VEHICLE.wheel_names
    front = [names.index('wheel_5'), names.index('wheel_7')]
    middle = names.index('wheel_4')
    rear = [names.index('wheel_1'), names.index('wheel_3')]

    def spread(recorded):
        ref = recorded.series.omega_ref * signs
        return (ref[:, front].mean(axis=1) / ref[:, middle],
                ref[:, rear].mean(axis=1) / ref[:, middle])

    fixed_front, fixed_rear = spread(fixed_rec)
    assert np.allclose(fixed_front, 1.0) and np.allclose(fixed_rear, 1.0)
    proposed_front, proposed_rear = spread(proposed_rec)
    # Fig. 13: the wheels at the step face get the larger reference — front first, rear last
    # (measured peaks: front ≈ 1.4, rear 1.10–1.66 across runs — the rear climb varies)
    assert proposed_front.max() > 1.2
    assert proposed_rear.max() > 1.05
    assert np.argmax(proposed_front) < np.argmax(proposed_rear)
