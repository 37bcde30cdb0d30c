"""Message definitions and type hashes read from the installed message packages.

rosbag2 stores, per schema, the ``.msg`` text of the type followed by the text of every
dependency, each one introduced by a line of 80 ``=`` and a ``MSG: pkg/Name`` line (depth
first, dependencies of one file in sorted order, each type once). Type hashes (``RIHS01_…``)
come from the ``.json`` type descriptions that rosidl installs next to each ``.msg``.
"""
from __future__ import annotations

import functools
import json
import os
from pathlib import Path
import re
import sys

from chugo_vehicle.core.errors import ChugoError

DELIMITER = '=' * 80 + '\n'
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_TYPE_NAME = re.compile(r'^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$')
# A field line starts (after optional blanks) with its type, optionally an array suffix.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+')
_MAX_DEPTH = 50


def split_type_name(type_name: str) -> tuple[str, str]:
    """Return ``(package, Name)`` of ``pkg/msg/Name`` or ``pkg/Name``; raise on anything else."""
    match = _TYPE_NAME.match(type_name or '')
    if not match:
        raise ChugoError(f'not a message type name: {type_name!r} (expected pkg/msg/Name)')
    return match.group(1), match.group(2)


def normalize_type_name(type_name: str) -> str:
    """Return the ``pkg/msg/Name`` form of a message type name."""
    package, name = split_type_name(type_name)
    return f'{package}/msg/{name}'


@functools.lru_cache(maxsize=None)
def package_share(package: str) -> Path:
    """Return the share directory of an installed package (ament index, then sys.prefix)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package))
    except Exception:  # PackageNotFoundError, or the index missing from AMENT_PREFIX_PATH
        pass
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        candidate = Path(prefix) / 'share' / package
        if prefix and candidate.is_dir():
            return candidate
    raise ChugoError(f'unknown message type: package {package!r} is not installed')


def _msg_file(type_name: str, suffix: str) -> Path:
    package, name = split_type_name(type_name)
    path = package_share(package) / 'msg' / f'{name}{suffix}'
    if not path.is_file():
        raise ChugoError(f'unknown message type: {normalize_type_name(type_name)} '
                         f'(no {path.name} in {path.parent})')
    return path


def _dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Return the full concatenated ``ros2msg`` definition of a message type, as rosbag2 does."""
    seen = set()

    def append(dep_name: str, depth: int) -> str:
        if depth <= 0:
            raise ChugoError(f'message definition of {type_name} nests too deeply')
        package, _ = split_type_name(dep_name)
        text = _msg_file(dep_name, '.msg').read_text(encoding='utf-8')
        result = text
        for dep in _dependencies(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            result += '\n' + DELIMITER + f'MSG: {dep}\n' + append(dep, depth - 1)
        return result

    return append(type_name, _MAX_DEPTH)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the ``RIHS01_…`` type description hash of a message type."""
    path = _msg_file(type_name, '.json')
    try:
        hashes = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ChugoError(f'unreadable type description {path}: {exc}') from None
    wanted = normalize_type_name(type_name)
    for entry in hashes:
        if entry.get('type_name') == wanted:
            return str(entry['hash_string'])
    raise ChugoError(f'no type hash for {wanted} in {path}')


def import_message_class(type_name: str):
    """Import and return the Python class of a message type (needs the generated package)."""
    import importlib
    package, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f'{package}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ChugoError(f'unknown message type: {normalize_type_name(type_name)} '
                         '(its Python package is not installed)') from None
