"""The traction controller's lockstep wait, ROS-free: which sample waits, and for what.

A wheel sample at t is answered with the newest reference stamped strictly before t; in
lockstep that is the reference computed from the previous sample (stamped ``prev_t``). If it
has not arrived yet the sample waits (a :class:`PendingSample`) until it does or its wall
deadline passes; with the load allocation it also waits for that sample's configuration.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class PendingSample:
    """A wheel sample waiting for the inputs stamped from the previous one."""

    t: float                  # its stamp [s]
    omega: np.ndarray         # its wheel speeds [rad/s]
    header: Any               # its header, copied into the answer
    deadline_s: float         # monotonic time after which it is answered anyway [s]
    prev_t: float             # the previous sample's stamp [s]


def inputs_ready(refs, configs, t: float, prev_t: float | None,
                 need_configuration: bool) -> bool:
    """Return True if the inputs computed from the sample at ``prev_t`` are there for ``t``.

    :param refs: (stamp [s], values) of the received references.
    :param configs: (stamp [s], configuration) of the received body configurations.
    :param need_configuration: the load allocation also needs that sample's configuration
        (else, if both wait in the executor, the reference's callback could answer before
        the configuration's runs).
    """
    if prev_t is None:
        return True
    return any(prev_t <= rt < t for rt, _ in refs) and (
        not need_configuration or any(prev_t <= ct < t for ct, _ in configs))
