"""Read the few CDR fields the player needs straight from serialized bytes (no ROS)."""
from __future__ import annotations

import struct

from chugo_vehicle.core.errors import ChugoError

# CDR encapsulation identifiers (first two bytes): plain CDR / PL_CDR, big or little endian.
_LITTLE = {b'\x00\x01', b'\x00\x03'}
_BIG = {b'\x00\x00', b'\x00\x02'}


def header_stamp_ns(data: bytes) -> int:
    """Return ``header.stamp`` [ns] of a serialized message whose first field is a Header."""
    if len(data) < 12:
        raise ChugoError(f'serialized message too short for a header ({len(data)} bytes)')
    kind = bytes(data[:2])
    if kind in _LITTLE:
        sec, nanosec = struct.unpack_from('<iI', data, 4)
    elif kind in _BIG:
        sec, nanosec = struct.unpack_from('>iI', data, 4)
    else:
        raise ChugoError(f'unknown CDR encapsulation {kind.hex()}')
    return sec * 1_000_000_000 + nanosec
