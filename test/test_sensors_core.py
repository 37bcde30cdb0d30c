"""Calibration volts → rad and the documented filter lag (no ROS)."""
from __future__ import annotations

import math

from hypothesis import given, strategies as st
import numpy as np
import pytest

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import bridge_settings, bridge_specs
from chugo_vehicle.core.sensors import AngleFilter, ChannelCalibration


@given(st.floats(-1.19, 1.19))
def test_nominal_calibration_inverts_the_simulator_transfer(angle):
    volts = 2.5 + 2.0 * angle              # the simulator's I/O card (config/sim.yaml)
    assert ChannelCalibration().to_angle(volts) == pytest.approx(angle, abs=1e-12)


def test_offset_gain_sign():
    cal = ChannelCalibration(offset_v=1.0, gain_rad_per_v=0.25, sign=-1).validate()
    assert cal.to_angle(3.0) == pytest.approx(-0.5)


@pytest.mark.parametrize('volts', [math.nan, math.inf, -0.1, 5.1])
def test_implausible_readings_rejected(volts):
    with pytest.raises(ChugoError):
        ChannelCalibration().to_angle(volts)


def test_angle_range_enforced():
    cal = ChannelCalibration(min_rad=-0.5, max_rad=0.5)
    with pytest.raises(ChugoError, match='outside'):
        cal.to_angle(4.0)                   # 0.75 rad


@pytest.mark.parametrize('field,value', [('gain_rad_per_v', 0.0), ('sign', 2),
                                         ('min_rad', 2.0), ('offset_v', math.nan)])
def test_invalid_calibration(field, value):
    with pytest.raises(ChugoError):
        ChannelCalibration(**{field: value}).validate()


@pytest.mark.parametrize('tau', [0.01, 0.02, 0.05])
def test_filter_lag_on_a_ramp_equals_tau(tau):
    f = AngleFilter(tau)
    dt, rate = 0.01, 0.3
    for k in range(400):
        angle, est_rate = f.update(k * dt, rate * k * dt)
    lag = (rate * 399 * dt - angle) / rate
    assert lag == pytest.approx(tau, rel=1e-6)
    assert f.lag_s == tau
    assert est_rate == pytest.approx(rate, rel=1e-6)


def test_filter_cuts_noise_and_restarts_after_a_gap():
    rng = np.random.default_rng(0)
    f = AngleFilter(0.02)
    out = [f.update(k * 0.01, 0.1 + rng.normal(0, 0.01))[0] for k in range(2000)]
    assert np.std(out[100:]) < 0.6 * 0.01          # a = 1/3 ⇒ σ·sqrt(a/(2−a)) = 0.45σ
    angle, rate = f.update(100.0, 0.7)             # a long gap: restart at the reading
    assert (angle, rate) == (0.7, 0.0)


def test_bridge_settings_validate_every_channel():
    values = {s.name: s.default for s in bridge_specs()}
    settings = bridge_settings(values)
    assert set(settings.channels) == {'pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2'}
    values['tilt_2.sign'] = 0
    with pytest.raises(ChugoError, match='tilt_2.sign'):
        bridge_settings(values)
