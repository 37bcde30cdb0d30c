"""The paper's evaluation measures, ROS-free: slip ratio (eq. 20), disturbance ratio (eq. 21).

A run is a :class:`RunSeries` — time-aligned arrays of wheel velocities, references, torques
and the simulator's (or a motion-capture system's) axle speeds — and :func:`evaluate` turns it
into per-wheel and per-group figures laid out like the paper's Tables II–IV.

How a run is averaged (``docs/evaluation.md`` says the same):

- only wheels that push along x take part; the lateral wheels (2 and 6 on the prototype) have
  ω_ref ≈ 0 when driving straight, where both ratios are undefined;
- a sample counts for a wheel when |ω| and |ω_ref| exceed ``min_speed_rad_s`` (both ratios
  divide by ω, and near standstill they are noise) and the run is under way (``t >= t_start``);
- the figure of a wheel is the mean of the absolute ratio over its counted samples, in
  percent; a group's figure is the mean over its wheels; "average" is the mean of the three
  groups (this reproduces the paper's averages of Tables II and III except Table III's
  disturbance, whose 2.0 is not the mean of its groups' 2.7, 1.9, 2.5).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence
import warnings

import numpy as np

from chugo_vehicle.core.errors import ChugoError

GROUP_ORDER = ('front', 'middle', 'rear')


@dataclass(frozen=True)
class RunSeries:
    """Time-aligned samples of one run (N samples, n wheels)."""

    t: np.ndarray                 # (N,) sample times [s]
    wheel_names: Sequence[str]    # (n,)
    groups: Mapping[str, str]     # wheel name -> 'rear' | 'middle' | 'front'
    drives_x: Sequence[bool]      # (n,) whether the wheel pushes along x
    signs: Sequence[int]          # (n,) mounting signs (positive push = sign * ω > 0)
    wheel_radius_m: float
    omega: np.ndarray             # (N, n) measured wheel velocity [rad/s]
    omega_ref: np.ndarray         # (N, n) reference [rad/s]
    effort: np.ndarray            # (N, n) commanded torque [N·m]
    reference_speed: np.ndarray   # (N,) v_w: middle axle's world speed [m/s] (eq. 20)
    axle_speed: np.ndarray | None = None    # (N, n) each axle's speed along its tangent
    normal_force: np.ndarray | None = None  # (N, n) [N]; 0 = no contact
    torque_limit_nm: float | None = None
    x_position: np.ndarray | None = None    # (N,) base x [m], for time to cross

    def validate(self) -> 'RunSeries':
        """Check shapes and finiteness; return self.

        :raises ChugoError: naming the offending array.
        """
        n_samples, n_wheels = len(self.t), len(self.wheel_names)
        if n_samples < 2:
            raise ChugoError(f'run has {n_samples} samples; need at least 2')
        for name in ('omega', 'omega_ref', 'effort', 'axle_speed', 'normal_force'):
            value = getattr(self, name)
            if value is None:
                continue
            if np.shape(value) != (n_samples, n_wheels):
                raise ChugoError(f'run series: {name} has shape {np.shape(value)}, '
                                 f'expected {(n_samples, n_wheels)}')
        if np.shape(self.reference_speed) != (n_samples,):
            raise ChugoError('run series: reference_speed must have one value per sample')
        return self


@dataclass(frozen=True)
class Table:
    """Per-group figures [percent] of one measure, plus the per-wheel detail."""

    groups: dict            # 'front' | 'middle' | 'rear' | 'average' -> percent (nan if none)
    wheels: dict            # wheel name -> percent (nan if no counted sample)
    samples: dict           # wheel name -> number of counted samples


@dataclass(frozen=True)
class Evaluation:
    """Everything computed for one run."""

    slip: Table                       # eq. (20), against the middle axle's speed
    slip_own_axle: Table | None       # each wheel against its own axle speed (extra column)
    disturbance: Table                # eq. (21)
    peak_torque_nm: float
    saturated_fraction: float | None  # share of samples with c < 1 (a torque at the limit)
    duration_s: float
    contact_loss_s: dict = field(default_factory=dict)   # group -> longest time w/o contact
    kept_contact: bool | None = None

    def as_dict(self) -> dict:
        """Return a JSON-friendly dict (NaN becomes None)."""
        def clean(value):
            if isinstance(value, dict):
                return {k: clean(v) for k, v in value.items()}
            if isinstance(value, Table):
                return {'groups': clean(value.groups), 'wheels': clean(value.wheels),
                        'samples': value.samples}
            if isinstance(value, float) and not np.isfinite(value):
                return None
            return value
        return {
            'slip': clean(self.slip),
            'slip_own_axle': clean(self.slip_own_axle) if self.slip_own_axle else None,
            'disturbance': clean(self.disturbance),
            'peak_torque_nm': self.peak_torque_nm,
            'saturated_fraction': self.saturated_fraction,
            'duration_s': self.duration_s,
            'contact_loss_s': clean(self.contact_loss_s),
            'kept_contact': self.kept_contact,
        }


def slip_ratio(omega: np.ndarray, speed: np.ndarray, radius_m: float) -> np.ndarray:
    """Return ŝ = (rω − v_w)/(rω), eq. (20); NaN where ω = 0."""
    r_omega = radius_m * np.asarray(omega, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(r_omega != 0.0, (r_omega - speed) / r_omega, np.nan)


def disturbance_ratio(omega_ref: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Return d̂ = (ω_ref − ω)/ω, eq. (21); NaN where ω = 0."""
    omega = np.asarray(omega, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(omega != 0.0, (np.asarray(omega_ref) - omega) / omega, np.nan)


def _table(ratios: np.ndarray, mask: np.ndarray, run: RunSeries) -> Table:
    wheels, samples = {}, {}
    for i, name in enumerate(run.wheel_names):
        if not run.drives_x[i]:
            continue
        counted = mask[:, i] & np.isfinite(ratios[:, i])
        samples[name] = int(counted.sum())
        wheels[name] = float(100.0 * np.mean(np.abs(ratios[counted, i]))) \
            if counted.any() else float('nan')
    groups = {}
    for group in GROUP_ORDER:
        values = [wheels[n] for n in wheels if run.groups[n] == group
                  and np.isfinite(wheels[n])]
        groups[group] = float(np.mean(values)) if values else float('nan')
    finite = [groups[g] for g in GROUP_ORDER if np.isfinite(groups[g])]
    groups['average'] = float(np.mean(finite)) if finite else float('nan')
    return Table(groups=groups, wheels=wheels, samples=samples)


def _longest_run(flags: np.ndarray, t: np.ndarray) -> float:
    """Return the longest time span over which ``flags`` stays True."""
    longest, start = 0.0, None
    for k, flag in enumerate(flags):
        if flag and start is None:
            start = t[k]
        if (not flag or k == len(flags) - 1) and start is not None:
            end = t[k]
            longest = max(longest, end - start)
            start = None
    return float(longest)


def _forward_positive(run: RunSeries):
    """Return (ω, ω_ref) sign-corrected so that a forward push is positive."""
    signs = np.asarray(run.signs, dtype=float)
    return (np.asarray(run.omega, dtype=float) * signs,
            np.asarray(run.omega_ref, dtype=float) * signs)


def evaluate(run: RunSeries, *, min_speed_rad_s: float = 0.5, t_start: float = 0.0,
             contact_force_n: float = 1.0) -> Evaluation:
    """Compute the paper's measures and the extra ones for one run.

    :param min_speed_rad_s: a sample counts when |ω| and |ω_ref| exceed this.
    :param t_start: samples before this time are ignored (start-up transient).
    :param contact_force_n: a wheel is in contact when its normal force exceeds this.
    """
    run.validate()
    t = np.asarray(run.t, dtype=float)
    push, push_ref = _forward_positive(run)
    mask = (np.abs(push) > min_speed_rad_s) & (np.abs(push_ref) > min_speed_rad_s) \
        & (t >= t_start)[:, None]
    slip = _table(slip_ratio(push, np.asarray(run.reference_speed)[:, None],
                             run.wheel_radius_m), mask, run)
    own = None
    if run.axle_speed is not None:
        own = _table(slip_ratio(push, run.axle_speed, run.wheel_radius_m), mask, run)
    disturbance = _table(disturbance_ratio(push_ref, push), mask, run)
    effort = np.abs(np.asarray(run.effort, dtype=float))
    saturated = None
    if run.torque_limit_nm:
        saturated = float(np.mean(effort.max(axis=1) >= run.torque_limit_nm * (1 - 1e-6)))
    contact_loss, kept = {}, None
    if run.normal_force is not None:
        force = np.asarray(run.normal_force, dtype=float)
        for group in GROUP_ORDER:
            cols = [i for i, n in enumerate(run.wheel_names) if run.groups[n] == group]
            no_contact = ~(force[:, cols] > contact_force_n).any(axis=1)
            contact_loss[group] = _longest_run(no_contact & (t >= t_start), t)
        kept = all(v < 0.25 for v in contact_loss.values())
    return Evaluation(slip=slip, slip_own_axle=own, disturbance=disturbance,
                      peak_torque_nm=float(effort.max()), saturated_fraction=saturated,
                      duration_s=float(t[-1] - t[0]), contact_loss_s=contact_loss,
                      kept_contact=kept)


def ratio_over_time(run: RunSeries, measure: str, *, min_speed_rad_s: float = 0.5):
    """Return (t, {group: mean |ratio| [percent] per sample}) for plots like Fig. 14."""
    push, push_ref = _forward_positive(run)
    if measure == 'slip':
        ratios = slip_ratio(push, np.asarray(run.reference_speed)[:, None], run.wheel_radius_m)
    elif measure == 'disturbance':
        ratios = disturbance_ratio(push_ref, push)
    else:
        raise ChugoError(f'unknown measure {measure!r} (slip or disturbance)')
    valid = (np.abs(push) > min_speed_rad_s) & (np.abs(push_ref) > min_speed_rad_s)
    ratios = np.where(valid, np.abs(ratios), np.nan) * 100.0
    out = {}
    for group in GROUP_ORDER:
        cols = [i for i, n in enumerate(run.wheel_names)
                if run.groups[n] == group and run.drives_x[i]]
        if not cols:
            out[group] = np.full(len(run.t), np.nan)
            continue
        with warnings.catch_warnings():     # all-NaN samples (standstill) stay NaN
            warnings.simplefilter('ignore', RuntimeWarning)
            out[group] = np.nanmean(ratios[:, cols], axis=1)
    return np.asarray(run.t), out
