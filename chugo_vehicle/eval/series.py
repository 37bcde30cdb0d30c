"""Turn a recorded bag into time-aligned run series for the evaluation (ROS-free).

Messages are decoded with the ``mcap`` and ``mcap-ros2-support`` readers straight from the
schemas stored in the file, so any bag with the contract's topics works — recorded here or on
a real robot; ``JointState`` and ``Odometry`` in little-endian CDR take a ``struct`` path of
the same values (:mod:`chugo_vehicle.bag.fast_decode`). Samples are joined on
``header.stamp``: every control-path message carries the stamp of the sensor sample it
answers (``docs/interfaces.md``), so ``wheel_states`` at t, ``wheel_references`` and
``wheel_effort_commands`` stamped t and the ground truth at t are one row.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import struct
from typing import Iterable

from mcap.exceptions import McapError
from mcap.reader import make_reader
import numpy as np

from chugo_vehicle.bag.fast_decode import DecoderFactory
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.metrics import RunSeries
from chugo_vehicle.core.vehicle import VehicleDescription

TOPICS = ('wheel_states', 'wheel_references', 'wheel_effort_commands',
          'sim/wheel_ground_truth', 'sim/odom', 'body_configuration',
          'sim/body_configuration')


# What reading a damaged or foreign file can raise.
_DAMAGE = (McapError, EOFError, ValueError, KeyError, IndexError, struct.error,
           UnicodeDecodeError, RuntimeError)


def find_mcap(path: str | Path) -> Path:
    """Return the .mcap file of a bag directory or the file itself.

    :raises ChugoError: if there is none.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise ChugoError(f'{path}: no .mcap file in this directory')
        return files[0]
    if not path.exists():
        raise ChugoError(f'{path}: no such file or directory')
    return path


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_topics(path: str | Path, topics: Iterable[str] = TOPICS) -> dict:
    """Return {topic: [(stamp_ns, decoded message), ...]} for the wanted topics.

    A damaged tail (e.g. a recorder killed mid-write) ends the read with what came before.
    """
    wanted = {t.lstrip('/') for t in topics}
    out = {t: [] for t in wanted}
    mcap_path = find_mcap(path)
    try:
        with open(mcap_path, 'rb') as stream:
            reader = make_reader(stream, validate_crcs=True,
                                 decoder_factories=[DecoderFactory()])
            try:
                # decode only the wanted topics (bags name them with or without the '/')
                names = sorted(wanted | {'/' + t for t in wanted})
                for _schema, channel, message, decoded in reader.iter_decoded_messages(
                        topics=names):
                    name = channel.topic.lstrip('/')
                    if name in wanted:
                        stamp = _stamp_ns(decoded) if hasattr(decoded, 'header') \
                            else message.log_time
                        out[name].append((stamp, decoded))
            except _DAMAGE as exc:
                if not any(out.values()):
                    raise ChugoError(f'{mcap_path}: cannot read messages: {exc}') from None
    except OSError as exc:
        raise ChugoError(f'{mcap_path}: {exc.strerror}') from None
    except _DAMAGE as exc:
        raise ChugoError(f'{mcap_path}: not a readable MCAP file ({type(exc).__name__}: '
                         f'{exc})') from None
    return out


def _by_stamp(entries) -> dict:
    return dict(entries)


def _ordered(msg, field: str, names) -> np.ndarray | None:
    """Return the named JointState field in ``names`` order, or None if incomplete."""
    values = list(getattr(msg, field))
    if len(values) != len(msg.name):
        return None
    index = {n: i for i, n in enumerate(msg.name)}
    try:
        return np.array([values[index[n]] for n in names], dtype=float)
    except KeyError:
        return None


@dataclass(frozen=True)
class RecordedRun:
    """A run read from a bag: the measures' series plus traces for plots."""

    series: RunSeries
    configuration_t: np.ndarray       # (M,) times of estimated-configuration samples
    configuration: np.ndarray         # (M, 5) estimated θa, θb, α_rear, α_middle, α_front
    configuration_true: np.ndarray    # (M, 5) ground truth at the same stamps (NaN if none)


def load_run(path: str | Path, vehicle: VehicleDescription) -> RecordedRun:
    """Load a bag into a :class:`RecordedRun`.

    :raises ChugoError: if the bag lacks ``wheel_states`` or ``wheel_references``.
    """
    return run_from_topics(read_topics(path), vehicle, path)


def run_from_topics(data: dict, vehicle: VehicleDescription,
                    path: str | Path = 'run') -> RecordedRun:
    """Build a :class:`RecordedRun` from {topic: [(stamp_ns, message), ...]}.

    The one alignment rule of every engine (a bag read by :func:`read_topics`, or the
    in-process pipeline's messages): rows are the ``wheel_states`` stamps, joined by stamp.

    :raises ChugoError: if ``wheel_states`` or ``wheel_references`` is missing.
    """
    names = vehicle.wheel_names
    states = data['wheel_states']
    if not states:
        raise ChugoError(f'{path}: no wheel_states messages — not a run of this contract')
    refs = _by_stamp(data['wheel_references'])
    if not refs:
        raise ChugoError(f'{path}: no wheel_references messages')
    efforts = _by_stamp(data['wheel_effort_commands'])
    truth = _by_stamp(data['sim/wheel_ground_truth'])
    odom = _by_stamp(data['sim/odom'])
    middle = [i for i, w in enumerate(vehicle.wheels) if w.group == 'middle' and w.drives_x]
    rows = {k: [] for k in ('t', 'omega', 'ref', 'effort', 'speed', 'axle', 'force', 'x')}
    last_ref = None
    for stamp, msg in sorted(states, key=lambda e: e[0]):
        omega = _ordered(msg, 'velocity', names)
        if omega is None:
            continue
        ref_msg = refs.get(stamp)
        ref = _ordered(ref_msg, 'velocity', names) if ref_msg is not None else last_ref
        if ref is None:
            continue
        last_ref = ref
        eff_msg = efforts.get(stamp)
        effort = _ordered(eff_msg, 'effort', names) if eff_msg is not None else None
        gt = truth.get(stamp)
        axle = _ordered(gt, 'velocity', names) if gt is not None else None
        force = _ordered(gt, 'effort', names) if gt is not None else None
        rows['t'].append(stamp * 1e-9)
        rows['omega'].append(omega)
        rows['ref'].append(ref)
        rows['effort'].append(effort if effort is not None else np.zeros(len(names)))
        rows['axle'].append(axle if axle is not None else np.full(len(names), np.nan))
        rows['force'].append(force if force is not None else np.full(len(names), np.nan))
        rows['speed'].append(float(np.mean(axle[middle])) if axle is not None else np.nan)
        pose = odom.get(stamp)
        rows['x'].append(pose.pose.pose.position.x if pose is not None else np.nan)
    if len(rows['t']) < 2:
        raise ChugoError(f'{path}: fewer than 2 usable samples (wheel_states matched to '
                         'wheel_references by stamp)')
    have_truth = not np.all(np.isnan(rows['speed']))
    series = RunSeries(
        t=np.array(rows['t']) - rows['t'][0], wheel_names=names,
        groups={w.name: w.group for w in vehicle.wheels},
        drives_x=[w.drives_x for w in vehicle.wheels],
        signs=[w.sign for w in vehicle.wheels], wheel_radius_m=vehicle.wheel_radius_m,
        omega=np.array(rows['omega']), omega_ref=np.array(rows['ref']),
        effort=np.array(rows['effort']),
        reference_speed=np.array(rows['speed']) if have_truth
        else np.full(len(rows['t']), np.nan),
        axle_speed=np.array(rows['axle']) if have_truth else None,
        normal_force=np.array(rows['force']) if have_truth else None,
        torque_limit_nm=vehicle.motor.torque_limit_nm,
        x_position=np.array(rows['x']))
    est = data['body_configuration']
    true_cfg = _by_stamp(data['sim/body_configuration'])
    order = BodyConfiguration.NAMES
    cfg_t, cfg, cfg_true = [], [], []
    t0 = rows['t'][0]
    for stamp, msg in sorted(est, key=lambda e: e[0]):
        values = _ordered(msg, 'position', order)
        if values is None:
            continue
        gt = true_cfg.get(stamp)
        gt_values = _ordered(gt, 'position', order) if gt is not None else None
        cfg_t.append(stamp * 1e-9 - t0)
        cfg.append(values)
        cfg_true.append(gt_values if gt_values is not None else np.full(5, np.nan))
    return RecordedRun(series=series, configuration_t=np.array(cfg_t),
                       configuration=np.array(cfg).reshape(-1, 5),
                       configuration_true=np.array(cfg_true).reshape(-1, 5))


def configuration_error(run: RecordedRun) -> dict:
    """Return RMS and max |error| [deg] of each estimated configuration value vs truth."""
    out = {}
    names = BodyConfiguration.NAMES
    if run.configuration.size == 0:
        return out
    err = np.degrees(run.configuration - run.configuration_true)
    for i, name in enumerate(names):
        col = err[:, i][np.isfinite(err[:, i])]
        if col.size:
            out[name] = {'rms_deg': float(np.sqrt(np.mean(col ** 2))),
                         'max_deg': float(np.max(np.abs(col)))}
    return out
