"""Write rosbag2-compatible bags: a directory with ``metadata.yaml`` and ``NAME_0.mcap``.

The MCAP file follows rosbag2's MCAP storage plugin: profile ``ros2``, one ``ros2msg`` schema
per type with the full concatenated definition, ``cdr`` channels whose metadata carries
``offered_qos_profiles`` and ``topic_type_hash``, a ``rosbag2`` metadata record, zstd chunks
and a summary with statistics. Chunks are closed at least every ``flush_period_s`` so that a
killed recorder leaves a file readable up to that long before the kill.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time

from mcap.writer import CompressionType, Writer

from chugo_vehicle.bag.definitions import message_definition, normalize_type_name, type_hash
from chugo_vehicle.bag.metadata import (
    BagMetadata, FileInfo, serialized_metadata, TopicInfo, write_metadata)
from chugo_vehicle.bag.qos import profiles_to_yaml
from chugo_vehicle.core.errors import ChugoError

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = 'chugo_vehicle bag writer (python mcap)'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


@dataclass(frozen=True)
class WriterOptions:
    """How the MCAP file is chunked, compressed and flushed."""

    compression: str = 'zstd'
    chunk_size: int = 1024 * 1024  # [bytes] uncompressed; a chunk closes when it grows past
    flush_period_s: float = 0.5  # [s] a non-empty chunk is closed and flushed at least this often

    def validate(self) -> 'WriterOptions':
        """Return self, or raise ChugoError naming the first bad option."""
        if self.compression not in COMPRESSIONS:
            raise ChugoError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'not {self.compression!r}')
        if not 1024 <= int(self.chunk_size) <= 1 << 30:
            raise ChugoError(f'chunk_size must be in [1 KiB, 1 GiB], not {self.chunk_size}')
        if not 0.0 < float(self.flush_period_s) <= 60.0:
            raise ChugoError(f'flush_period_s must be in (0, 60], not {self.flush_period_s}')
        return self


class BagWriter:
    """Context-manager writer of one bag directory; ``close()`` is idempotent."""

    def __init__(self, directory, name: str | None = None,
                 options: WriterOptions | None = None, clock=time.monotonic):
        self.directory = Path(directory)
        self.name = name or self.directory.name
        self.options = (options or WriterOptions()).validate()
        self.mcap_path = self.directory / f'{self.name}_0.mcap'
        self._clock = clock
        self._topics: dict[str, TopicInfo] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._first_ns = None
        self._last_ns = None
        self._count = 0
        self._pending = 0
        self._closed = False
        self._stream = None
        self._writer = None
        self._last_flush = clock()
        self._open()

    def _open(self):
        if self.directory.exists() and not self.directory.is_dir():
            raise ChugoError(f'output {self.directory} exists and is not a directory')
        if self.directory.is_dir() and any(self.directory.iterdir()):
            raise ChugoError(f'output directory {self.directory} already exists and is not empty')
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.mcap_path, 'xb')
            self._writer = Writer(self._stream, chunk_size=int(self.options.chunk_size),
                                  compression=COMPRESSIONS[self.options.compression])
            self._writer.start(profile=PROFILE, library=LIBRARY)
            self._stream.flush()
        except OSError as exc:
            self._abort()
            raise ChugoError(f'cannot create bag in {self.directory}: '
                             f'{exc.strerror or exc}') from None

    def __enter__(self) -> 'BagWriter':
        """Return the writer."""
        return self

    def __exit__(self, *exc_info) -> None:
        """Close the bag (finalizing file and metadata)."""
        self.close()

    @property
    def topics(self) -> dict:
        """Return the recorded topics by name (with their message counts)."""
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        """Return the number of messages written so far."""
        return self._count

    @property
    def closed(self) -> bool:
        """Return whether the bag has been closed."""
        return self._closed

    def has_topic(self, name: str) -> bool:
        """Return whether a topic has been added."""
        return name in self._topics

    def add_topic(self, name: str, type_name: str, offered_qos_profiles=(),
                  definition: str | None = None, type_description_hash: str | None = None):
        """Register a topic (its schema once per type, and a channel) before writing to it."""
        self._check_open()
        if name in self._topics:
            raise ChugoError(f'topic {name} is already in the bag')
        type_name = normalize_type_name(type_name)
        if definition is None:
            definition = message_definition(type_name)
        if type_description_hash is None:
            type_description_hash = type_hash(type_name)
        profiles = list(offered_qos_profiles)
        try:
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=type_name, encoding=SCHEMA_ENCODING,
                    data=definition.encode('utf-8'))
                self._schemas[type_name] = schema_id
            self._channels[name] = self._writer.register_channel(
                topic=name, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
                metadata={'offered_qos_profiles': profiles_to_yaml(profiles),
                          'topic_type_hash': type_description_hash})
        except OSError as exc:
            self._fail(exc)
        self._topics[name] = TopicInfo(name=name, type_name=type_name,
                                       offered_qos_profiles=profiles,
                                       type_description_hash=type_description_hash)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None):
        """Append one serialized message; log time = receive time, publish time = send time."""
        self._check_open()
        channel = self._channels.get(topic)
        if channel is None:
            raise ChugoError(f'topic {topic} was not added to the bag')
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        try:
            self._writer.add_message(channel_id=channel, log_time=log_time_ns,
                                     data=bytes(data), publish_time=publish_time_ns)
        except OSError as exc:
            self._fail(exc)
        self._topics[topic].message_count += 1
        self._count += 1
        self._pending += 1
        if self._first_ns is None:
            self._first_ns = self._last_ns = log_time_ns
        else:
            self._first_ns = min(self._first_ns, log_time_ns)
            self._last_ns = max(self._last_ns, log_time_ns)
        self.flush_if_due()

    def flush_if_due(self) -> bool:
        """Close the open chunk and flush if ``flush_period_s`` has passed; return if flushed."""
        if self._closed or not self._pending:
            return False
        if self._clock() - self._last_flush < self.options.flush_period_s:
            return False
        self.flush()
        return True

    def flush(self):
        """Close the open chunk and hand everything written so far to the operating system."""
        self._check_open()
        try:
            self._writer.flush()
        except OSError as exc:
            self._fail(exc)
        self._pending = 0
        self._last_flush = self._clock()

    def metadata(self) -> BagMetadata:
        """Return the bag's metadata as it stands."""
        start = self._first_ns or 0
        duration = (self._last_ns - self._first_ns) if self._count else 0
        return BagMetadata(
            topics=list(self._topics.values()),
            files=[FileInfo(path=self.mcap_path.name, starting_time_ns=start,
                            duration_ns=duration, message_count=self._count)],
            starting_time_ns=start, duration_ns=duration, message_count=self._count)

    def close(self):
        """Finish the MCAP (metadata record, summary) and write ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        metadata = self.metadata()
        try:
            self._writer.add_metadata('rosbag2',
                                      {'serialized_metadata': serialized_metadata(metadata)})
            self._writer.finish()
            self._stream.close()
        except OSError as exc:
            self._abort()
            raise ChugoError(f'cannot finish {self.mcap_path}: {exc.strerror or exc}') from None
        write_metadata(self.directory, metadata)

    def _check_open(self):
        if self._closed:
            raise ChugoError(f'bag {self.directory} is closed')

    def _fail(self, exc: OSError):
        self._closed = True
        self._abort()
        raise ChugoError(f'cannot write {self.mcap_path}: {exc.strerror or exc}') from None

    def _abort(self):
        if self._stream is not None:
            try:
                self._stream.close()
            except OSError:
                pass
