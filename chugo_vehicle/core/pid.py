"""Per-wheel PID torque control and the common saturation factor (Chugo et al. 2009, 3.4).

Eq. (17): τ_i = kp·e + ki·∫e dt + kd·de/dt with e = ω_ref − ω [rad/s]. Two standard
refinements, both documented in ``docs/nodes.md``:

- the derivative acts on the *filtered measurement* (−dω_f/dt), not on the error, so a step in
  the reference gives no derivative kick, and the first-order filter keeps encoder noise out;
- anti-windup by conditional integration: a wheel's integrator stops while the output is
  saturated and its error would drive it further into saturation; the integral term is also
  clamped to ±τmax.

Eqs. (18)–(19): c_i = τmax/|τ_i| if |τ_i| > τmax else 1; the paper's eq. (19) writes
``τ_i_out = c_i·τ_i where c = min{c_1..c_n}`` — it means the *common* factor c, applied to
every wheel, so the torque vector keeps its direction (the wheels stay synchronised).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from chugo_vehicle.core.errors import ChugoError


@dataclass(frozen=True)
class PidGains:
    """Gains of eq. (17) and the limits around it."""

    kp: float                     # [N·m/(rad/s)]
    ki: float                     # [N·m/rad]
    kd: float                     # [N·m/(rad/s²)]
    torque_max_nm: float          # τmax of eq. (18), at the wheel shaft
    derivative_filter_s: float = 0.02   # time constant of the measurement filter [s]

    def validate(self) -> 'PidGains':
        """Return self if every gain is finite and in range, else raise ChugoError."""
        for name in ('kp', 'ki', 'kd', 'derivative_filter_s'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ChugoError(f'pid: {name} must be finite and >= 0, got {value}')
        if not math.isfinite(self.torque_max_nm) or self.torque_max_nm <= 0.0:
            raise ChugoError(f'pid: torque_max_nm must be finite and > 0, '
                             f'got {self.torque_max_nm}')
        return self


def saturation_factor(torques: Sequence[float], torque_max_nm: float) -> float:
    """Return the common factor c = min_i c_i in (0, 1] of eqs. (18)–(19)."""
    tau = np.abs(np.asarray(torques, dtype=float))
    if tau.size == 0:
        return 1.0
    if not np.all(np.isfinite(tau)):
        raise ChugoError('saturation: non-finite torque')
    peak = float(tau.max())
    if peak <= torque_max_nm:
        return 1.0
    return torque_max_nm / peak


def saturate_common(torques: Sequence[float], torque_max_nm: float):
    """Return (c·τ, c): every wheel scaled by the one factor c of eq. (19)."""
    tau = np.asarray(torques, dtype=float)
    c = saturation_factor(tau, torque_max_nm)
    out = tau * c
    # Guard against rounding putting the peak a hair above τmax.
    return np.clip(out, -torque_max_nm, torque_max_nm), c


@dataclass(frozen=True)
class PidOutput:
    """One control step's result."""

    torque_nm: np.ndarray         # c·τ, what the motors get
    raw_torque_nm: np.ndarray     # τ_i of eq. (17) before saturation
    c: float                      # common saturation factor, (0, 1]
    error: np.ndarray             # ω_ref − ω [rad/s]


class WheelPid:
    """PID of eq. (17) for n wheels with the common saturation of eqs. (18)–(19).

    :param n: number of wheels.
    :param gains: validated :class:`PidGains` (may be replaced at runtime via :attr:`gains`).
    """

    def __init__(self, n: int, gains: PidGains):
        if n <= 0:
            raise ChugoError(f'pid: need at least one wheel, got {n}')
        self.n = int(n)
        self.gains = gains.validate()
        self.reset()

    def reset(self) -> None:
        """Forget the integrators and the derivative filter state."""
        self._integral = np.zeros(self.n)          # ∫e dt [rad]
        self._filtered = None                      # filtered ω [rad/s]
        self._derivative = np.zeros(self.n)        # dω_f/dt [rad/s²]
        self.last_c = 1.0

    def set_gains(self, gains: PidGains) -> None:
        """Replace the gains, keeping the integral term's torque bounded by the new τmax."""
        self.gains = gains.validate()
        if gains.ki > 0.0:
            bound = gains.torque_max_nm / gains.ki
            self._integral = np.clip(self._integral, -bound, bound)

    @property
    def integral(self) -> np.ndarray:
        """Return a copy of the integrators ∫e dt [rad]."""
        return self._integral.copy()

    @property
    def integral_torque_nm(self) -> np.ndarray:
        """Return the integral terms ki·∫e dt of eq. (17) [N·m] (a copy)."""
        return self.gains.ki * self._integral

    def set_integral_torque(self, torque_nm: Sequence[float]) -> None:
        """Set the integrators so that their terms ki·∫e dt are ``torque_nm`` [N·m].

        Bounded like the update keeps them (|ki·∫e| ≤ τmax); a no-op while ki = 0.
        """
        g = self.gains
        tau = np.asarray(torque_nm, dtype=float)
        if tau.shape != (self.n,) or not np.all(np.isfinite(tau)):
            raise ChugoError(f'pid: expected {self.n} finite integral torques')
        if g.ki > 0.0:
            bound = g.torque_max_nm / g.ki
            self._integral = np.clip(tau / g.ki, -bound, bound)

    def update(self, reference: Sequence[float], measured: Sequence[float],
               dt_s: float) -> PidOutput:
        """Return the saturated torques for one control period.

        :param reference: ω_ref per wheel [rad/s].
        :param measured: ω per wheel [rad/s].
        :param dt_s: time since the previous update [s], > 0.
        :raises ChugoError: on wrong lengths, non-finite values or a bad dt.
        """
        ref = np.asarray(reference, dtype=float)
        meas = np.asarray(measured, dtype=float)
        if ref.shape != (self.n,) or meas.shape != (self.n,):
            raise ChugoError(f'pid: expected {self.n} references and measurements, got '
                             f'{ref.shape} and {meas.shape}')
        if not (np.all(np.isfinite(ref)) and np.all(np.isfinite(meas))):
            raise ChugoError('pid: non-finite reference or measurement')
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ChugoError(f'pid: dt must be finite and > 0, got {dt_s}')
        g = self.gains
        error = ref - meas
        # Derivative on the first-order-filtered measurement (no reference kick).
        if self._filtered is None:
            self._filtered = meas.copy()
            self._derivative = np.zeros(self.n)
        else:
            a = dt_s / (g.derivative_filter_s + dt_s)
            filtered = self._filtered + a * (meas - self._filtered)
            self._derivative = (filtered - self._filtered) / dt_s
            self._filtered = filtered
        candidate = self._integral + error * dt_s
        if g.ki > 0.0:
            bound = g.torque_max_nm / g.ki
            candidate = np.clip(candidate, -bound, bound)
        raw = g.kp * error + g.ki * candidate - g.kd * self._derivative      # eq. (17)
        out, c = saturate_common(raw, g.torque_max_nm)                       # eqs. (18)-(19)
        # Conditional integration: hold a wheel's integrator if saturated and e pushes outwards.
        winding = (c < 1.0) & (np.sign(error) == np.sign(raw)) & (error != 0.0)
        self._integral = np.where(winding, self._integral, candidate)
        self.last_c = c
        return PidOutput(torque_nm=out, raw_torque_nm=raw, c=c, error=error)


def ramp_to_rest(reference: np.ndarray, decel_radps2: float, dt_s: float) -> np.ndarray:
    """Return ``reference`` one step of ``dt_s`` [s] closer to rest at ``decel_radps2``.

    One factor for all wheels (the largest |ω_ref| drops by decel·dt), so the direction of
    travel is kept; 0 stays 0.
    """
    peak = float(np.max(np.abs(reference)))
    if peak > 0.0:
        return reference * (max(peak - decel_radps2 * dt_s, 0.0) / peak)
    return reference


@dataclass(frozen=True)
class StepOutput:
    """One control step's answer: the torques and how they came about."""

    torque_nm: np.ndarray
    c: float
    stale: bool          # no fresh reference: the wheels are being brought to rest
    zeroed: bool         # no reference ever used since the start or a reset: zero torque
    error: str = ''      # the PID refused its inputs (zero torque)


class ControlStep:
    """The traction controller's step for one wheel sample, as the node and the core engine run it.

    Picks the reference's use (fresh: track it; stale: ramp the last one to rest at
    ``stop_decel_radps2``; none ever: zero torque), derives dt from the last answered sample
    (reset beyond 10 control periods), runs :class:`WheelPid` (eqs. 17-19) and, when given,
    an ``allocate(raw, torque, c) -> (torque, c)`` step before the answer.

    :param settings: the controller settings (``control_period_s``, ``stop_decel_radps2``).
    """

    def __init__(self, pid: WheelPid, settings):
        self.pid = pid
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Forget the references used and the last answer (a restart or a sensor timeout)."""
        self.last_ref = None             # ω_ref of the last fresh reference used
        self.brake_ref = None            # the ramp-to-rest reference while refs are stale
        self.last_answer_t = None        # stamp of the last PID update [s]
        self.pid.reset()

    def step(self, t: float, reference: np.ndarray | None, omega: np.ndarray,
             allocate=None) -> StepOutput:
        """Answer the wheel sample at ``t`` [s]; ``reference`` None means stale or missing."""
        s = self.settings
        stale = reference is None
        if stale and self.last_ref is None:
            self.pid.reset()
            self.last_answer_t = None
            return StepOutput(np.zeros(len(omega)), 1.0, True, True)
        dt = s.control_period_s if self.last_answer_t is None else t - self.last_answer_t
        if not 0.0 < dt <= 10.0 * s.control_period_s:
            self.pid.reset()
            dt = s.control_period_s
        if stale:
            ref = self.last_ref if self.brake_ref is None else self.brake_ref
            target = self.brake_ref = ramp_to_rest(ref, s.stop_decel_radps2, dt)
        else:
            target = self.last_ref = reference
            self.brake_ref = None
        error = ''
        try:
            result = self.pid.update(target, omega, dt)
            torque, c = result.torque_nm, result.c
            if allocate is not None:
                torque, c = allocate(result.raw_torque_nm, torque, c)
        except ChugoError as exc:            # defensive: the callers checked the inputs
            torque, c, error = np.zeros(len(omega)), 1.0, str(exc)
            self.pid.reset()
        self.last_answer_t = t
        return StepOutput(torque, c, stale, False, error)
