"""The topics a recording holds by default (every topic of docs/interfaces.md) and selection."""
from __future__ import annotations

from chugo_vehicle.bag.qos import QosProfile
from chugo_vehicle.core.errors import ChugoError

_JOINTS = 'sensor_msgs/msg/JointState'
_ODOM = 'nav_msgs/msg/Odometry'
# Relative names (resolved in the recorder's namespace) and their contract types, so the
# recorder can subscribe before the publishers exist and miss nothing of a fast run.
CONTRACT_TYPES = {
    'cmd_vel': 'geometry_msgs/msg/Twist',
    'analog_inputs': _JOINTS,
    'passive_joint_states': _JOINTS,
    'body_tilt': 'geometry_msgs/msg/Vector3Stamped',
    'wheel_states': _JOINTS,
    'body_configuration': _JOINTS,
    'odom': _ODOM,
    'wheel_references': _JOINTS,
    'wheel_effort_commands': _JOINTS,
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'clock': 'rosgraph_msgs/msg/Clock',
    'robot_description': 'std_msgs/msg/String',
    'sim/odom': _ODOM,
    'sim/body_configuration': _JOINTS,
    'sim/wheel_ground_truth': _JOINTS,
    'sim/scenario_status': 'diagnostic_msgs/msg/DiagnosticStatus',
}
DEFAULT_TOPICS = tuple(CONTRACT_TYPES)
# The contract's QoS (docs/interfaces.md): reliable everywhere, the description latched.
CONTRACT_QOS = {'robot_description': QosProfile(depth=1, durability='transient_local')}


def contract_type(topic: str, namespace: str = '/') -> str | None:
    """Return the contract type of a fully qualified topic in ``namespace``, if it has one."""
    for name, type_name in CONTRACT_TYPES.items():
        if resolve_topic(name, namespace) == topic:
            return type_name
    return None


def contract_qos(topic: str, namespace: str = '/') -> QosProfile:
    """Return the QoS the contract gives a fully qualified topic (reliable keep-all else)."""
    for name, qos in CONTRACT_QOS.items():
        if resolve_topic(name, namespace) == topic:
            return qos
    return QosProfile(history='keep_all', depth=1000)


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
