"""The topics a recording holds by default (every topic of docs/interfaces.md) and selection."""
from __future__ import annotations

from chugo_vehicle.core.errors import ChugoError

# Relative names, resolved in the recorder's namespace.
DEFAULT_TOPICS = (
    'cmd_vel',
    'analog_inputs',
    'passive_joint_states',
    'body_tilt',
    'wheel_states',
    'body_configuration',
    'odom',
    'wheel_references',
    'wheel_effort_commands',
    'diagnostics',
    'clock',
    'robot_description',
    'sim/odom',
    'sim/body_configuration',
    'sim/wheel_ground_truth',
    'sim/scenario_status',
)


def resolve_topic(name: str, namespace: str = '/') -> str:
    """Return the fully qualified name of a topic given relative to ``namespace``."""
    name = (name or '').strip()
    if not name or any(c.isspace() for c in name) or name.endswith('/') or '//' in name:
        raise ChugoError(f'invalid topic name {name!r}')
    if name.startswith('~'):
        raise ChugoError(f'private topic names are not supported: {name!r}')
    if name.startswith('/'):
        return name
    namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{namespace}/{name}'


def select_topics(requested, namespace: str = '/') -> list[str]:
    """Return the fully qualified topics to record: the requested ones, or the default set."""
    names = [n for n in (requested or []) if n]
    if not names:
        names = list(DEFAULT_TOPICS)
    out = []
    for name in names:
        resolved = resolve_topic(name, namespace)
        if resolved not in out:
            out.append(resolved)
    return out
