"""Shared plumbing of the control nodes: QoS, parameters, message checks, diagnostics."""
from __future__ import annotations

import array
import time
from typing import Callable, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import ParamSpec
from chugo_vehicle.core.stamps import stamp_seconds, StampGuard, Verdict
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.paths import config_path

#: Sensor and control-path streams: reliable keep-last 10, so lockstep answers every sample.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: What the simulator, the bridge and the generator publish with: as CONTROL_QOS, but the
#: writer keeps the last 300 samples. A reliable keep-last writer drops a sample a slow reader
#: has not acknowledged once its history is full; with 10, a recorder starved of CPU for
#: ~0.1 s under load lost a run of every stream (test_episode_engines saw a gap of 15
#: samples). The readers keep CONTROL_QOS's 10, so what a control node sees is unchanged.
PUBLISH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=300,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Commands (cmd_vel): reliable depth 10.
COMMAND_QOS = CONTROL_QOS
#: Diagnostics: reliable depth 10.
DIAGNOSTICS_QOS = CONTROL_QOS

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def stamp_to_s(stamp) -> float:
    """Return a builtin_interfaces/Time as float seconds (the stamp policy's conversion)."""
    return stamp_seconds(stamp.sec, stamp.nanosec)


def stamp_to_ns(stamp) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds (exact, for lockstep matching)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int) -> Time:
    """Return integer nanoseconds (>= 0) as a builtin_interfaces/Time."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def steady_clock() -> Clock:
    """Return a monotonic clock for watchdogs and diagnostics (independent of sim time)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


# ---------------------------------------------------------------- parameters
def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    text = spec.description
    if spec.choices:
        text += f' (one of: {", ".join(spec.choices)})'
    descriptor = ParameterDescriptor(description=text, read_only=spec.read_only)
    if spec.low is not None and spec.high is not None and not spec.choices:
        if isinstance(spec.default, bool):
            pass
        elif isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low),
                                                     to_value=int(spec.high), step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def declare_all(node, specs: Sequence[ParamSpec]) -> dict:
    """Declare every spec on the node; return name → value.

    A tuple default declares a string array (read as a list; an empty tuple declares the
    type only, and reads as ``[]`` when no override gives a value).

    :raises ChugoError: if an override has the wrong type or is out of range.
    """
    values = {}
    for spec in specs:
        default = spec.default
        if isinstance(default, tuple):
            default = list(default) if default else Parameter.Type.STRING_ARRAY
        try:
            param = node.declare_parameter(spec.name, default, _descriptor(spec))
        except (ParameterException, TypeError) as exc:
            raise ChugoError(f'parameter {spec.name}: {exc}') from None
        value = param.value
        if isinstance(spec.default, tuple):
            value = list(value or [])
        values[spec.name] = value
    return values


def on_parameter_change(node, specs: Sequence[ParamSpec],
                        validate: Callable[[dict], object],
                        apply: Callable[[object], None]) -> None:
    """Validate every runtime parameter change as a whole; apply it or reject it."""
    names = {s.name for s in specs}

    def callback(params) -> SetParametersResult:
        values = {s.name: node.get_parameter(s.name).value for s in specs}
        for p in params:
            if p.name in names:
                values[p.name] = p.value
        try:
            settings = validate(values)
        except (ChugoError, KeyError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        apply(settings)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def vehicle_spec() -> ParamSpec:
    """Return the read-only parameter naming the vehicle description file."""
    return ParamSpec('vehicle_description', '', 'path of vehicle.yaml (empty: the '
                     "package's config/vehicle.yaml)", read_only=True)


def load_vehicle_param(node):
    """Declare ``vehicle_description`` and load it (ChugoError on failure)."""
    path = declare_all(node, [vehicle_spec()])['vehicle_description']
    return load_vehicle(path or config_path('vehicle.yaml'))


def offer_reset(node, reset: Callable[[], None]):
    """Serve ``~/reset`` (std_srvs/Trigger): the episode boundary of the reset contract.

    ``reset`` returns the node to its state right after construction for everything a
    sample touches (stamp guards, filters, estimators, controller memory); parameters and
    diagnostics counters stay. The reply says so, or why it failed.
    """
    def callback(request, response):
        try:
            reset()
        except ChugoError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success, response.message = True, f'{node.get_name()}: reset'
        node.get_logger().info('episode reset')
        return response

    return node.create_service(Trigger, '~/reset', callback)


# ---------------------------------------------------------------- message checks
def named_values(msg, names: Sequence[str], field: str, required: bool = True):
    """Return msg.<field> reordered to ``names`` as a float array (or None if empty).

    :raises ChugoError: on unknown or missing names, a length mismatch or non-finite values.
    """
    values = getattr(msg, field)
    expected = names if isinstance(names, tuple) else tuple(names)
    if len(values) == len(expected) and tuple(msg.name) == expected and expected:
        # Fast path: the names in the expected order (every well-formed message).
        array_ = np.array(values, dtype=float)
        if not np.isfinite(array_).all():
            raise ChugoError(f'non-finite {field}')
        return array_
    got = list(msg.name)
    values = list(values)
    if not values:
        if required:
            raise ChugoError(f'{field} is empty')
        return None
    if len(values) != len(got):
        raise ChugoError(f'{len(got)} names but {len(values)} {field} values')
    if len(set(got)) != len(got):
        raise ChugoError('duplicate joint names')
    unknown = set(got) - set(names)
    if unknown:
        raise ChugoError(f'unknown names {sorted(unknown)}')
    missing = [n for n in names if n not in got]
    if missing:
        raise ChugoError(f'missing names {missing}')
    array = np.array([values[got.index(n)] for n in names], dtype=float)
    if not np.all(np.isfinite(array)):
        raise ChugoError(f'non-finite {field}')
    return array


# ---------------------------------------------------------------- diagnostics
class Diagnostics:
    """Counters, input rates and a throttled warning, published as a DiagnosticArray.

    :param node: the owning node (publishes ``diagnostics``, logs warnings).
    :param period_s: publication period in wall time (steady clock).
    """

    def __init__(self, node, expected_stream: str | None = None, period_s: float = 1.0,
                 warn_period_s: float = 2.0):
        self.node = node
        self.expected_stream = expected_stream
        self._drops_in_period = 0
        self.counters: dict[str, int] = {}
        self.values: dict[str, str] = {}
        self._rate_counts: dict[str, int] = {}
        self._rates: dict[str, float] = {}
        self._last = time.monotonic()
        self._warned: dict[str, float] = {}
        self.warn_period_s = warn_period_s
        self.level = OK
        self.message = 'ok'
        #: Called at the start of every report: format per-message state only once a second.
        self.refresh: list[Callable[[], None]] = []
        self._pub = node.create_publisher(DiagnosticArray, 'diagnostics', DIAGNOSTICS_QOS)
        self._timer = node.create_timer(period_s, self.publish, clock=steady_clock())

    def count(self, key: str, n: int = 1) -> None:
        """Add to a counter."""
        self.counters[key] = self.counters.get(key, 0) + n

    def tick(self, stream: str) -> None:
        """Count one message of a stream for its rate."""
        self._rate_counts[stream] = self._rate_counts.get(stream, 0) + 1

    def drop(self, reason_key: str, why: str) -> None:
        """Count a dropped message and warn about it, throttled per reason."""
        self.count('dropped')
        self._drops_in_period += 1
        self.warn(reason_key, f'dropped {reason_key}', why)

    def warn(self, key: str, what: str, why: str) -> None:
        """Count ``key`` and log ``what (n so far): why``, at most once per warn period per key."""
        self.count(key)
        now = time.monotonic()
        if now - self._warned.get(key, -1e9) >= self.warn_period_s:
            self._warned[key] = now
            self.node.get_logger().warning(f'{what} ({self.counters[key]} so far): {why}')

    def set_status(self, level: int, message: str) -> None:
        """Set the level and message of the next report."""
        self.level, self.message = level, message

    def build(self) -> DiagnosticArray:
        """Return the current report (rates over the time since the last one)."""
        for refresh in self.refresh:
            refresh()
        now = time.monotonic()
        span = max(now - self._last, 1e-6)
        self._rates = {k: v / span for k, v in self._rate_counts.items()}
        self._rate_counts = dict.fromkeys(self._rate_counts, 0)
        self._last = now
        level, message = self.level, self.message
        if self._drops_in_period and level == OK:
            level, message = WARN, f'{self._drops_in_period} message(s) dropped'
        self._drops_in_period = 0
        if self.expected_stream and self._rates.get(self.expected_stream, 0.0) == 0.0:
            level, message = max(level, WARN), f'no {self.expected_stream} received'
        status = DiagnosticStatus(level=level, name=f'{self.node.get_name()}',
                                  message=message,
                                  hardware_id=self.node.get_fully_qualified_name())
        items = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.counters.items())]
        items += [KeyValue(key=f'rate_{k}_hz', value=f'{v:.2f}')
                  for k, v in sorted(self._rates.items())]
        items += [KeyValue(key=k, value=str(v)) for k, v in sorted(self.values.items())]
        status.values = items
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        return array

    def publish(self) -> None:
        """Publish the current report."""
        self._pub.publish(self.build())


def admit_sample(diag: Diagnostics, stream: str, guard: StampGuard,
                 parse: Callable[[], tuple], invalid_key: str, out_of_order_key: str):
    """Take one message of ``stream``: ``(t, values, verdict)``, or None if it is dropped.

    The message is counted for the stream's rate, ``parse()`` returns its ``(t, values)`` or
    raises ChugoError (garbage), then the stream's guard judges the stamp. A dropped message
    (garbage or an ``INVALID`` stamp under ``invalid_key``, a ``DROP`` under
    ``out_of_order_key``) is counted and warned about, throttled (:meth:`Diagnostics.drop`);
    on ``RESTART`` the caller resets its stream state before using the values.
    """
    diag.tick(stream)
    try:
        t, values = parse()
    except ChugoError as exc:
        diag.drop(invalid_key, str(exc))
        return None
    verdict = guard.check(t)
    if verdict is Verdict.INVALID:
        diag.drop(invalid_key, guard.reason)
        return None
    if verdict is Verdict.DROP:
        diag.drop(out_of_order_key, guard.reason)
        return None
    return t, values, verdict


def publish_joint_state(pub, msg, stamp, position=None, velocity=None, effort=None) -> None:
    """Stamp a reused JointState, set the given fields (as :func:`float_array`), publish it.

    A field left ``None`` keeps what the message holds (the reused message of one stream
    always sets the same fields).
    """
    msg.header.stamp = stamp
    if position is not None:
        msg.position = float_array(position)
    if velocity is not None:
        msg.velocity = float_array(velocity)
    if effort is not None:
        msg.effort = float_array(effort)
    pub.publish(msg)


def float_array(values) -> array.array:
    """Return float64 values as the ``array.array('d')`` a message sequence field stores.

    Assigning it skips the per-element type checks the generated setters run on a list.
    """
    return array.array('d', np.asarray(values, dtype=float).tobytes())
