"""The ``metadata.yaml`` of a rosbag2 bag directory (version 9, as Jazzy writes it)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from chugo_vehicle import yamlio
from chugo_vehicle.bag.qos import profiles_from_node, QosProfile
from chugo_vehicle.core.errors import ChugoError

METADATA_FILENAME = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
TOP_KEY = 'rosbag2_bagfile_information'


@dataclass
class TopicInfo:
    """A recorded topic: name, type, QoS offered by its publishers, hash and message count."""

    name: str
    type_name: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0

    def to_dict(self) -> dict:
        """Return the ``topics_with_message_count`` entry rosbag2 writes."""
        return {
            'topic_metadata': {
                'name': self.name,
                'type': self.type_name,
                'serialization_format': self.serialization_format,
                'offered_qos_profiles': [p.to_dict() for p in self.offered_qos_profiles],
                'type_description_hash': self.type_description_hash,
            },
            'message_count': int(self.message_count),
        }


@dataclass
class FileInfo:
    """One storage file of the bag with its time range and message count."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagMetadata:
    """Everything ``metadata.yaml`` says about a bag."""

    topics: list = field(default_factory=list)
    files: list = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    storage_identifier: str = 'mcap'
    compression_format: str = ''
    compression_mode: str = ''
    custom_data: dict = field(default_factory=dict)
    ros_distro: str = ROS_DISTRO
    version: int = METADATA_VERSION

    @property
    def relative_file_paths(self) -> list:
        """Return the storage files' paths relative to the bag directory."""
        return [f.path for f in self.files]

    def to_dict(self) -> dict:
        """Return the mapping under ``rosbag2_bagfile_information`` (rosbag2's key order)."""
        return {
            'version': self.version,
            'storage_identifier': self.storage_identifier,
            'duration': {'nanoseconds': int(self.duration_ns)},
            'starting_time': {'nanoseconds_since_epoch': int(self.starting_time_ns)},
            'message_count': int(self.message_count),
            'topics_with_message_count': [t.to_dict() for t in self.topics],
            'compression_format': self.compression_format,
            'compression_mode': self.compression_mode,
            'relative_file_paths': self.relative_file_paths,
            'files': [{
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': int(f.starting_time_ns)},
                'duration': {'nanoseconds': int(f.duration_ns)},
                'message_count': int(f.message_count),
            } for f in self.files],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }

    @classmethod
    def from_dict(cls, node: dict) -> 'BagMetadata':
        """Parse the mapping under ``rosbag2_bagfile_information`` (versions 4 to 9)."""
        try:
            version = int(node['version'])
            topics = []
            for entry in node.get('topics_with_message_count') or []:
                meta = entry['topic_metadata']
                qos = meta.get('offered_qos_profiles') if version >= 4 else None
                topics.append(TopicInfo(
                    name=str(meta['name']), type_name=str(meta['type']),
                    serialization_format=str(meta.get('serialization_format', 'cdr')),
                    offered_qos_profiles=profiles_from_node(qos),
                    type_description_hash=str(meta.get('type_description_hash') or ''),
                    message_count=int(entry.get('message_count', 0))))
            files = [FileInfo(path=str(f['path']),
                              starting_time_ns=int(f['starting_time']['nanoseconds_since_epoch']),
                              duration_ns=int(f['duration']['nanoseconds']),
                              message_count=int(f['message_count']))
                     for f in node.get('files') or []]
            if not files:
                files = [FileInfo(path=str(p)) for p in node.get('relative_file_paths') or []]
            return cls(
                topics=topics, files=files, version=version,
                starting_time_ns=int(node['starting_time']['nanoseconds_since_epoch']),
                duration_ns=int(node['duration']['nanoseconds']),
                message_count=int(node['message_count']),
                storage_identifier=str(node.get('storage_identifier', '')),
                compression_format=str(node.get('compression_format') or ''),
                compression_mode=str(node.get('compression_mode') or ''),
                custom_data=dict(node.get('custom_data') or {}),
                ros_distro=str(node.get('ros_distro') or ''))
        except ChugoError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ChugoError(f'invalid bag metadata: missing or bad field {exc}') from None


def dump_metadata(metadata: BagMetadata) -> str:
    """Return the text of ``metadata.yaml``."""
    return yamlio.safe_dump({TOP_KEY: metadata.to_dict()}, sort_keys=False,
                            default_flow_style=False)


def serialized_metadata(metadata: BagMetadata) -> str:
    """Return the YAML rosbag2 stores in the MCAP ``rosbag2`` metadata record."""
    return yamlio.safe_dump(metadata.to_dict(), sort_keys=False, default_flow_style=False)


def write_metadata(directory: Path, metadata: BagMetadata) -> Path:
    """Write ``metadata.yaml`` atomically (temporary file, then rename)."""
    path = Path(directory) / METADATA_FILENAME
    tmp = path.with_suffix('.yaml.tmp')
    try:
        tmp.write_text(dump_metadata(metadata), encoding='utf-8')
        tmp.replace(path)
    except OSError as exc:
        raise ChugoError(f'cannot write {path}: {exc.strerror or exc}') from None
    return path


def read_metadata(directory: Path) -> BagMetadata:
    """Read ``metadata.yaml`` of a bag directory."""
    path = Path(directory) / METADATA_FILENAME
    try:
        node = yamlio.safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        raise ChugoError(f'cannot read {path}: {exc.strerror or exc}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ChugoError(f'{path} is not valid YAML: {str(exc).splitlines()[0]}') from None
    if not isinstance(node, dict) or not isinstance(node.get(TOP_KEY), dict):
        raise ChugoError(f'{path} has no {TOP_KEY} mapping')
    return BagMetadata.from_dict(node[TOP_KEY])


__all__ = ['BagMetadata', 'FileInfo', 'QosProfile', 'TopicInfo', 'dump_metadata',
           'read_metadata', 'serialized_metadata', 'write_metadata', 'METADATA_FILENAME']
