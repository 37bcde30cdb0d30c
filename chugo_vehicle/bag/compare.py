"""Compare stamped JointState-like topics of two bags sample by sample (no ROS needed).

Used to check a lockstep replay: the outputs the live graph produced while a recorded run's
sensor topics were replayed, against the outputs recorded in the original run, matched on
``header.stamp``.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from mcap.records import Schema

from chugo_vehicle.bag.cdr import header_stamp_ns
from chugo_vehicle.bag.fast_decode import DecoderFactory
from chugo_vehicle.bag.reader import BagReader
from chugo_vehicle.core.errors import ChugoError


@dataclass(frozen=True)
class TopicComparison:
    """How one topic's samples of two bags agree (matched on header stamp)."""

    topic: str
    field: str
    matched: int
    only_reference: int
    only_candidate: int
    identical: int
    max_abs_diff: float

    def as_dict(self) -> dict:
        """Return the comparison as a plain mapping."""
        return dict(vars(self))


def stamped_values(reader: BagReader, topic: str, field: str) -> dict[int, tuple]:
    """Return ``{header stamp [ns]: field values}`` of a topic (the first message per stamp).

    The first, because a later message can share the stamp without answering that sample:
    the controller's sensor watchdog stamps its zero command with the node clock, which a
    stopped replay or run leaves at the last sample's stamp.
    """
    info = reader.topics.get(topic)
    if info is None:
        raise ChugoError(f'{reader.path}: no topic {topic}')
    schema = Schema(id=1, name=info.type_name, encoding=info.schema_encoding or 'ros2msg',
                    data=info.definition.encode('utf-8'))
    decoder = DecoderFactory().decoder_for('cdr', schema)
    if decoder is None:
        raise ChugoError(f'cannot decode {topic} [{info.type_name}]')
    out = {}
    for message in reader.messages([topic]):
        stamp = header_stamp_ns(message.data)
        if stamp not in out:
            out[stamp] = tuple(float(v) for v in getattr(decoder(message.data), field))
    return out


def compare_topic(reference: BagReader, candidate: BagReader, topic: str,
                  field: str) -> TopicComparison:
    """Compare one field of a topic of two bags, sample by sample."""
    ref = stamped_values(reference, topic, field)
    cand = stamped_values(candidate, topic, field)
    common = sorted(set(ref) & set(cand))
    identical = 0
    worst = 0.0
    for stamp in common:
        a, b = ref[stamp], cand[stamp]
        if a == b:
            identical += 1
            continue
        if len(a) != len(b):
            worst = math.inf
            continue
        worst = max(worst, max(abs(x - y) for x, y in zip(a, b)))
    return TopicComparison(topic=topic, field=field, matched=len(common),
                           only_reference=len(set(ref) - set(cand)),
                           only_candidate=len(set(cand) - set(ref)),
                           identical=identical, max_abs_diff=worst)
