"""YAML in and out through libyaml when PyYAML has it (the same documents, a fraction of the time).

PyYAML's ``safe_load`` / ``safe_dump`` run its pure-Python scanner and emitter: about 8-10 ms
for one of the config files, 14 ms for a bag's ``metadata.yaml``. The recorder writes the
metadata twice per bag and one QoS list per topic, and the simulator reads three config
files per episode, so on a live graph that was about 55 ms of every episode boundary. The
C classes (``CSafeLoader``, ``CSafeDumper``, in every PyYAML wheel) read and write the same
documents in a fifth to a seventh of the time; without libyaml the Python ones are used.
Errors are ``yaml.YAMLError`` either way (their text differs slightly between the two).
"""
from __future__ import annotations

from typing import Any

import yaml

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def safe_load(text: str) -> Any:
    """Parse one YAML document with the safe constructors (``yaml.safe_load``)."""
    return yaml.load(text, Loader=_LOADER)


def safe_dump(data: Any, **options) -> str:
    """Serialize plain data (``yaml.safe_dump``; ``options`` as its keyword arguments)."""
    return yaml.dump(data, Dumper=_DUMPER, **options)


__all__ = ['safe_load', 'safe_dump']
