"""The one home of value validation: numbers, mappings, rates and parameter specs (no ROS).

Configuration files (``core/vehicle.py``, ``sim/config.py``) and node parameters
(``core/params.py``, ``sim/node_params.py``, ``bag/config.py``) check their values with these
helpers; each raises :class:`ChugoError` with the caller's ``label`` (what and where: a file
section and key, or ``parameter NAME``) in front of one short reason.

A node's parameters are a list of :class:`ParamSpec`: ``nodes/_common.declare_all`` declares
them (descriptor, range, read-only flag) and the node's pure ``*_settings`` function checks the
values against the same specs (:func:`check_ranges`) before building its settings.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping

from chugo_vehicle.core.errors import ChugoError


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: default, description and (for numbers) an inclusive range.

    A tuple default declares a string array (an empty tuple: a string array without a value;
    the node reads it as an empty list).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()


def number(value: Any, label: str, *, positive: bool = False, nonnegative: bool = False,
           low: float | None = None, high: float | None = None) -> float:
    """Return ``value`` as a finite float, or raise ChugoError naming ``label``.

    :param positive: require > 0.
    :param nonnegative: require >= 0.
    :param low: inclusive lower bound.
    :param high: inclusive upper bound.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ChugoError(f'{label}: expected a number, got {value!r}')
    number_ = float(value)
    if not math.isfinite(number_):
        raise ChugoError(f'{label}: must be finite, got {value!r}')
    if positive and number_ <= 0.0:
        raise ChugoError(f'{label}: must be > 0, got {number_}')
    if nonnegative and number_ < 0.0:
        raise ChugoError(f'{label}: must be >= 0, got {number_}')
    if low is not None and number_ < low:
        raise ChugoError(f'{label}: must be >= {low}, got {number_}')
    if high is not None and number_ > high:
        raise ChugoError(f'{label}: must be <= {high}, got {number_}')
    return number_


def mapping(value: Any, label: str, allowed, required=frozenset()) -> Mapping:
    """Return ``value`` if it is a mapping with ``allowed`` keys only and every ``required``."""
    if not isinstance(value, Mapping):
        raise ChugoError(f'{label}: expected a mapping, got {type(value).__name__}')
    unknown = set(value) - set(allowed) - set(required)
    if unknown:
        raise ChugoError(f'{label}: unknown key(s) {sorted(unknown)}')
    missing = set(required) - set(value)
    if missing:
        raise ChugoError(f'{label}: missing key(s) {sorted(missing)}')
    return value


def is_integer_multiple(physics_rate_hz: float, control_rate_hz: float) -> bool:
    """Return whether the physics rate is an integer multiple (>= 1) of the control rate.

    The simulator steps a whole number of physics steps per control period, so that every
    sample's stamp is an exact multiple of the control period.
    """
    ratio = physics_rate_hz / control_rate_hz
    return ratio >= 1.0 and abs(ratio - round(ratio)) <= 1e-9


def check_ranges(specs, values: Mapping[str, Any]) -> None:
    """Raise ChugoError if a value lies outside its spec's range or choices."""
    for spec in specs:
        if spec.name not in values:
            continue
        if spec.choices:
            text = str(values[spec.name]).strip().lower()
            if text not in spec.choices:
                raise ChugoError(f'parameter {spec.name}: must be one of {spec.choices}, '
                                 f'got {values[spec.name]!r}')
        elif spec.low is not None or spec.high is not None:
            number(values[spec.name], f'parameter {spec.name}', low=spec.low, high=spec.high)
