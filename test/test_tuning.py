"""bench/tune_controller.py: its stability model is WheelPid's law, and the defaults pass it."""
import importlib.util
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from chugo_vehicle.core.params import default_pid_gains
from chugo_vehicle.core.pid import PidGains, WheelPid

REPO = Path(__file__).resolve().parent.parent


def _tuner():
    spec = importlib.util.spec_from_file_location('tune_controller',
                                                  REPO / 'bench' / 'tune_controller.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize('kp, ki, kd', [(0.3, 30.0, 0.0), (0.2, 10.0, 0.004)])
def test_closed_loop_matrix_is_wheelpid_on_an_inertia(kp, ki, kd):
    """Iterating A equals running WheelPid against ω[k+1] = ω[k] + dt/I·τ[k] (no saturation)."""
    tuner = _tuner()
    gains = PidGains(kp=kp, ki=ki, kd=kd, torque_max_nm=1e6)
    inertia, dt = 0.02, 0.01
    a_cl = tuner.closed_loop_matrix(gains, inertia, dt)
    pid = WheelPid(1, gains)
    omega = 2.0
    pid.update([0.0], [omega], dt)          # first update: the filter starts at ω
    tau = pid.update([0.0], [omega], dt).torque_nm[0]
    omega_next = omega + dt / inertia * tau
    # State after two updates: ω, ∫e = −2·ω·dt, filter = ω (derivative zero so far).
    x = np.array([omega, -omega * dt, omega])
    x = a_cl @ x
    assert x[0] == pytest.approx(omega_next, rel=1e-12)
    for _ in range(20):
        tau = pid.update([0.0], [omega_next], dt).torque_nm[0]
        omega_next = omega_next + dt / inertia * tau
        x = a_cl @ x
        assert x[0] == pytest.approx(omega_next, rel=1e-9, abs=1e-12)


def test_defaults_pass_the_stability_check_and_a_limit_cycle_fails_it(prototype):
    tuner = _tuner()
    inertias = tuner.wheel_inertias(prototype)
    assert inertias['free_kgm2'] == pytest.approx(0.5 * 0.3 * 0.066 ** 2 + 30 ** 2 * 3e-6)
    gains = default_pid_gains(prototype.motor.torque_limit_nm)
    assert tuner.stability(gains, inertias['free_kgm2'], 0.01)['radius'] < 0.9
    assert tuner.stability(gains, inertias['loaded_kgm2'], 0.01)['radius'] < 1.0
    # kp 0.8 limit-cycled in the simulator at every ki tried (docs/tuning.md).
    ringing = PidGains(kp=0.8, ki=10.0, kd=0.0, torque_max_nm=10.0)
    assert tuner.stability(ringing, inertias['free_kgm2'], 0.01)['radius'] > 1.0


def test_quick_tuning_run_writes_its_results(tmp_path):
    result = subprocess.run([sys.executable, str(REPO / 'bench' / 'tune_controller.py'),
                             '--quick', '--out', str(tmp_path)], capture_output=True,
                            text=True, timeout=600, cwd=REPO)
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads((tmp_path / 'tuning.json').read_text())
    chosen = data['chosen']
    assert chosen['qualifies'] and chosen['flat']['status'] == 'success'
    assert chosen['flat']['disturbance_pct'] < 1.0
    assert (tmp_path / 'tuning.md').read_text().startswith('# Controller tuning')
