"""Turn a bag that was not closed cleanly (killed recorder, truncated copy) into a clean one.

Every readable message is rewritten, bytes and times unchanged, with the recorded schemas,
QoS profiles and type hashes, into a new ``NAME_0.mcap`` with summary and a ``metadata.yaml``;
the original file is kept next to it as ``NAME_0.mcap.unclosed``.
"""
from __future__ import annotations

from pathlib import Path
import shutil
import tempfile

from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.bag.writer import BagWriter
from chugo_vehicle.core.errors import ChugoError


def reindex(path) -> tuple[Path, int]:
    """Rewrite the bag directory at ``path``; return (bag directory, messages kept)."""
    if not Path(path).is_dir():
        raise ChugoError(f'{path} is not a bag directory (reindex works on the directory a '
                         'recorder left)')
    reader = open_bag(path)
    if reader.closed_cleanly:
        raise ChugoError(f'{path} was closed cleanly: nothing to reindex')
    if len(reader.files) != 1:
        raise ChugoError(f'{path}: only single-file bags can be reindexed')
    source = reader.files[0]
    directory = reader.directory
    stem = source.stem[:-2] if source.stem.endswith('_0') else source.stem
    scratch = Path(tempfile.mkdtemp(prefix='.reindex_', dir=directory))
    try:
        count = 0
        with BagWriter(scratch / 'bag', name=stem) as writer:
            for topic in reader.topics.values():
                writer.add_topic(topic.name, topic.type_name, topic.offered_qos_profiles,
                                 definition=topic.definition,
                                 type_description_hash=topic.type_description_hash)
            for message in reader.messages():
                writer.write(message.topic, message.data, message.log_time_ns,
                             message.publish_time_ns)
                count += 1
        target = directory / f'{stem}_0.mcap'
        keep = source.with_name(source.name + '.unclosed')
        source.replace(keep)
        (scratch / 'bag' / target.name).replace(target)
        (scratch / 'bag' / 'metadata.yaml').replace(directory / 'metadata.yaml')
    except OSError as exc:
        raise ChugoError(f'cannot reindex {path}: {exc.strerror or exc}') from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return directory, count
