"""Read rosbag2 MCAP bags: a bag directory or a bare ``.mcap``, whole or damaged.

A cleanly closed file is read through its summary (log-time order). A file without summary
(recorder killed) or with a damaged record is scanned from the start and read up to the
damage; :attr:`BagReader.problems` then says what happened. Every read checks the CRCs, and
no record length read from the file can make a read larger than the file itself.
:func:`open_verified` is the strict path for consumers that must not see damaged data
(``chugo analyze``): one ChugoError line, pointing at ``chugo bag reindex`` where it helps.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import io
import os
from pathlib import Path
import struct

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema, Statistics
from mcap.stream_reader import breakup_chunk, StreamReader

from chugo_vehicle.bag.metadata import BagMetadata, METADATA_FILENAME, read_metadata
from chugo_vehicle.bag.qos import profiles_from_yaml
from chugo_vehicle.core.errors import ChugoError

MCAP_MAGIC = b'\x89MCAP0\r\n'
# What a damaged file can raise while it is parsed or decompressed: the damage handlers
# catch these and nothing else. MemoryError is not damage (reads are bounded by the file
# size, _BoundedReader, so it means memory ran out), nor is KeyboardInterrupt: both propagate.
_DAMAGE = (McapError, ValueError, struct.error, EOFError, OSError, KeyError, IndexError,
           UnicodeDecodeError, OverflowError, RuntimeError)


class _BoundedReader(io.BufferedReader):
    """A buffered file whose reads never ask for more than the bytes left in the file.

    A damaged length field then gives a short read (an MCAP error), not a huge allocation.
    """

    def __init__(self, raw):
        super().__init__(raw)
        self._size = os.fstat(raw.fileno()).st_size

    def read(self, size=-1):
        """Read at most ``size`` bytes, and never beyond the end of the file."""
        if size is not None and size >= 0:
            size = min(size, max(self._size - self.tell(), 0))
        return super().read(size)


def _open_bounded(path: Path) -> _BoundedReader:
    return _BoundedReader(io.FileIO(path, 'rb'))


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, CDR bytes and the two timestamps [ns]."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class TopicSummary:
    """A topic found in a bag file."""

    name: str
    type_name: str
    message_count: int = 0
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    definition: str = ''
    schema_encoding: str = ''


@dataclass
class FileSummary:
    """What one MCAP file holds, from its summary or from a scan."""

    path: Path
    size: int = 0
    profile: str = ''
    indexed: bool = False  # closed cleanly: footer with summary and statistics
    topics: dict = field(default_factory=dict)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    compression: set = field(default_factory=set)
    chunk_count: int = 0
    rosbag2_metadata: dict = field(default_factory=dict)
    problem: str | None = None


def _resolve(path) -> tuple[Path | None, list[Path], BagMetadata | None, list[str]]:
    path = Path(path)
    problems = []
    if not path.exists():
        raise ChugoError(f'no such bag: {path}')
    if path.is_file():
        return None, [path], None, problems
    if not path.is_dir():
        raise ChugoError(f'not a bag directory or .mcap file: {path}')
    metadata = None
    if (path / METADATA_FILENAME).is_file():
        metadata = read_metadata(path)
        if metadata.storage_identifier and metadata.storage_identifier != 'mcap':
            raise ChugoError(f'{path}: storage {metadata.storage_identifier!r} is not supported '
                             '(only mcap)')
        files = [path / rel for rel in metadata.relative_file_paths]
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise ChugoError(f'{path}: metadata.yaml lists missing file(s) {", ".join(missing)}')
    else:
        files = sorted(path.glob('*.mcap'), key=_split_index)
        if not files:
            raise ChugoError(f'{path} holds neither metadata.yaml nor any .mcap file')
        problems.append(f'{path} has no {METADATA_FILENAME}: the recording was not closed '
                        'cleanly')
    return path, files, metadata, problems


def _split_index(path: Path):
    stem, _, index = path.stem.rpartition('_')
    return (stem, int(index)) if index.isdigit() else (path.stem, 0)


def _check_magic(path: Path) -> None:
    try:
        with open(path, 'rb') as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise ChugoError(f'cannot read {path}: {exc.strerror or exc}') from None
    if head != MCAP_MAGIC:
        raise ChugoError(f'{path} is not an MCAP file')


def _describe(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ''
    return f'{type(exc).__name__}{": " + text if text else ""}'


class BagReader:
    """Read the topics and messages of a bag directory or a single ``.mcap`` file.

    Constructed closed, like rosbags' ``Reader``: :meth:`open` (or entering a ``with``
    block) resolves the bag and reads every file's summary, or scans a file that has none;
    :meth:`close` (or leaving the block) ends running reads and refuses new ones.
    :func:`open_bag` returns an opened reader.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.closed = True
        self._streams: set = set()              # files held open by running reads
        self.directory: Path | None = None
        self.files: list[Path] = []
        self.metadata: BagMetadata | None = None
        self.problems: list[str] = []
        self.file_summaries: list[FileSummary] = []
        self.topics: dict = {}
        self.readable_count: int | None = None  # set by verify()

    def open(self) -> 'BagReader':  # noqa: A003 - rosbags' Reader.open
        """Read the bag's files and summaries (again, after a close); return the reader.

        :raises ChugoError: if the path is not a bag or a file cannot be read.
        """
        if not self.closed:
            return self
        self.directory, self.files, self.metadata, self.problems = _resolve(self.path)
        for file in self.files:
            _check_magic(file)
        self.closed = False
        try:
            self.file_summaries = [self._summarize(f) for f in self.files]
        except BaseException:
            self.close()
            raise
        for summary in self.file_summaries:
            if summary.problem:
                self.problems.append(summary.problem)
        self.topics = self._merge_topics()
        self.readable_count = None
        return self

    def __enter__(self) -> 'BagReader':
        """Open the reader (a no-op if it is open already)."""
        return self.open()

    def __exit__(self, *exc_info) -> None:
        """Close the reader."""
        self.close()

    @contextlib.contextmanager
    def _open(self, path: Path):
        """Open one file for a read, held until the read ends or the reader closes."""
        if self.closed:
            raise ChugoError(f'{self.path}: the bag reader is closed')
        try:
            stream = _open_bounded(path)
        except OSError as exc:
            raise ChugoError(f'cannot read {path}: {exc.strerror or exc}') from None
        self._streams.add(stream)
        try:
            yield stream
        finally:
            self._streams.discard(stream)
            stream.close()

    def close(self) -> None:
        """Close the reader: release the files of running reads, refuse new ones."""
        self.closed = True
        for stream in list(self._streams):
            stream.close()
        self._streams.clear()

    @property
    def closed_cleanly(self) -> bool:
        """Return whether every file has its summary and the directory its metadata.yaml."""
        has_metadata = self.directory is None or self.metadata is not None
        return has_metadata and all(s.indexed and not s.problem for s in self.file_summaries)

    @property
    def message_count(self) -> int:
        """Return the number of readable messages."""
        return sum(s.message_count for s in self.file_summaries)

    @property
    def start_ns(self) -> int | None:
        """Return the earliest log time [ns], or None for an empty bag."""
        starts = [s.start_ns for s in self.file_summaries if s.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        """Return the latest log time [ns], or None for an empty bag."""
        ends = [s.end_ns for s in self.file_summaries if s.end_ns is not None]
        return max(ends) if ends else None

    def _merge_topics(self) -> dict:
        topics = {}
        for summary in self.file_summaries:
            for name, topic in summary.topics.items():
                if name in topics:
                    topics[name].message_count += topic.message_count
                else:
                    topics[name] = TopicSummary(**vars(topic))
        if self.metadata is not None:  # the directory's QoS and hashes win (as rosbag2)
            for info in self.metadata.topics:
                topic = topics.get(info.name)
                if topic is not None:
                    topic.offered_qos_profiles = info.offered_qos_profiles or \
                        topic.offered_qos_profiles
                    topic.type_description_hash = info.type_description_hash or \
                        topic.type_description_hash
        return topics

    def _summarize(self, path: Path) -> FileSummary:
        summary = FileSummary(path=path, size=path.stat().st_size)
        try:
            with self._open(path) as stream:
                reader = SeekingReader(stream, validate_crcs=True)
                summary.profile = reader.get_header().profile
                mcap_summary = reader.get_summary()
                if mcap_summary is None or mcap_summary.statistics is None:
                    raise McapError('no summary')
                self._from_index(summary, mcap_summary, reader)
                summary.indexed = True
                return summary
        except _DAMAGE:
            pass
        for _ in self._scan(summary, count_only=True):
            pass  # a counting scan yields nothing
        if summary.problem is None:
            summary.problem = (f'{path.name} has no summary: the recording was not closed '
                               f'cleanly; recovered {summary.message_count} messages by scanning')
        return summary

    @staticmethod
    def _topic_of(channel: Channel, schema: Schema | None) -> TopicSummary:
        try:
            qos = profiles_from_yaml(channel.metadata.get('offered_qos_profiles', ''))
        except ChugoError:
            qos = []
        return TopicSummary(
            name=channel.topic, type_name=schema.name if schema else '',
            serialization_format=channel.message_encoding, offered_qos_profiles=qos,
            type_description_hash=channel.metadata.get('topic_type_hash', ''),
            definition=schema.data.decode('utf-8', 'replace') if schema else '',
            schema_encoding=schema.encoding if schema else '')

    def _from_index(self, summary: FileSummary, mcap_summary, reader: SeekingReader):
        stats: Statistics = mcap_summary.statistics
        for channel_id, channel in mcap_summary.channels.items():
            topic = self._topic_of(channel, mcap_summary.schemas.get(channel.schema_id))
            topic.message_count = stats.channel_message_counts.get(channel_id, 0)
            summary.topics[channel.topic] = topic
        summary.message_count = stats.message_count
        if stats.message_count:
            summary.start_ns, summary.end_ns = stats.message_start_time, stats.message_end_time
        summary.chunk_count = stats.chunk_count
        summary.compression = {c.compression or 'none' for c in mcap_summary.chunk_indexes}
        for record in reader.iter_metadata():
            if record.name == 'rosbag2':
                summary.rosbag2_metadata = dict(record.metadata)

    def _scan(self, summary: FileSummary, count_only: bool, topics=None):
        """Read the file record by record; yield messages; note the first damage found."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts = {} if count_only else None
        try:
            with self._open(summary.path) as stream:
                reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
                for record in reader.records:
                    if isinstance(record, Chunk):
                        if count_only:
                            summary.chunk_count += 1
                            summary.compression.add(record.compression or 'none')
                        inner = breakup_chunk(record, validate_crc=True)
                    else:
                        inner = [record]
                    for item in inner:
                        if isinstance(item, Schema):
                            schemas[item.id] = item
                        elif isinstance(item, Channel):
                            channels[item.id] = item
                            if count_only and item.topic not in summary.topics:
                                summary.topics[item.topic] = self._topic_of(
                                    item, schemas.get(item.schema_id))
                        elif isinstance(item, Metadata) and count_only and \
                                item.name == 'rosbag2':
                            summary.rosbag2_metadata = dict(item.metadata)
                        elif isinstance(item, Message):
                            channel = channels.get(item.channel_id)
                            if channel is None:
                                raise McapError(f'message on unknown channel {item.channel_id}')
                            if count_only:
                                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                                summary.message_count += 1
                                t = item.log_time
                                summary.start_ns = t if summary.start_ns is None else min(
                                    summary.start_ns, t)
                                summary.end_ns = t if summary.end_ns is None else max(
                                    summary.end_ns, t)
                            elif topics is None or channel.topic in topics:
                                schema = schemas.get(channel.schema_id)
                                yield BagMessage(channel.topic, schema.name if schema else '',
                                                 item.data, item.log_time, item.publish_time)
        except _DAMAGE as exc:
            if self.closed:
                return                    # closed while reading: not damage
            if count_only:
                summary.problem = (f'{summary.path.name} is truncated or damaged '
                                   f'({_describe(exc)}); readable up to the damage: '
                                   f'{summary.message_count} messages')
        finally:
            if count_only:
                for name, count in counts.items():
                    summary.topics[name].message_count = count

    def messages(self, topics=None):
        """Yield readable messages: log-time order for clean files, file order otherwise."""
        wanted = None if topics is None else set(topics)
        for summary in self.file_summaries:
            if summary.indexed:
                yield from self._indexed_messages(summary, wanted)
            else:
                yield from self._scan(summary, count_only=False, topics=wanted)

    def verify(self) -> int:
        """Read every record (decompressing, checking CRCs); return how many messages are readable.

        Besides reading the messages through the index, indexed files are also scanned record
        by record, so damage outside the chunks (message indexes, summary) is found too.
        """
        for summary in self.file_summaries:
            if summary.indexed and not summary.problem:
                scan = FileSummary(path=summary.path)
                for _ in self._scan(scan, count_only=True):
                    pass
                if scan.problem or scan.message_count != summary.message_count:
                    summary.problem = scan.problem or (
                        f'{summary.path.name}: {scan.message_count} messages found by scanning, '
                        f'{summary.message_count} in the summary')
                    self.problems.append(summary.problem)
        self.readable_count = sum(1 for _ in self.messages())
        return self.readable_count

    def _indexed_messages(self, summary: FileSummary, wanted):
        types = {name: t.type_name for name, t in summary.topics.items()}
        try:
            with self._open(summary.path) as stream:
                reader = SeekingReader(stream, validate_crcs=True)
                for _, channel, message in reader.iter_messages(
                        topics=None if wanted is None else sorted(wanted)):
                    yield BagMessage(channel.topic, types.get(channel.topic, ''), message.data,
                                     message.log_time, message.publish_time)
        except _DAMAGE as exc:
            if self.closed:
                return                    # closed while reading: not damage
            if summary.problem is None:
                summary.problem = (f'{summary.path.name} is damaged ({_describe(exc)}): '
                                   'stopped reading there')
                self.problems.append(summary.problem)


def open_bag(path) -> BagReader:
    """Return an opened reader of a bag directory or ``.mcap`` file (ChugoError on bad input)."""
    return BagReader(path).open()


def open_verified(path) -> BagReader:
    """Open a bag and read all of it once, checking CRCs and structure.

    :raises ChugoError: (one line) if a file is damaged, truncated or was not closed cleanly.
    """
    reader = open_bag(path)
    reader.verify()
    if reader.closed_cleanly and not reader.problems:
        return reader
    damage = [s.problem for s in reader.file_summaries
              if s.problem and 'no summary' not in s.problem]
    if damage:
        raise ChugoError(f'{path}: damaged bag, refusing to read it: {damage[0]} '
                         f'(`chugo bag reindex {path}` keeps the readable part)')
    raise ChugoError(f'{path}: the recording was not closed cleanly; run '
                     f'`chugo bag reindex {path}` first')
