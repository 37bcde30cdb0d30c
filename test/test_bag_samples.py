"""The sample bags committed under bags/ still decode with today's code and are documented."""
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from chugo_vehicle.bag.reader import open_bag

BAGS = Path(__file__).resolve().parent.parent / 'bags'
REQUIRED = ('step_fixed', 'step_proposed')  # the paper's simulation 2, both controllers


def committed_bags() -> list[Path]:
    """Return every bag directory (holding metadata.yaml) and bare .mcap under bags/."""
    if not BAGS.is_dir():
        return []
    found = sorted(p.parent for p in BAGS.glob('*/metadata.yaml'))
    found += sorted(p for p in BAGS.glob('*.mcap'))
    return found


def test_readme_documents_every_committed_bag():
    """bags/README.md exists and names each bag with the command that produced it."""
    readme = (BAGS / 'README.md').read_text()
    assert 'chugo bag play' in readme
    for bag in committed_bags():
        assert f'`bags/{bag.name}`' in readme, f'{bag.name} is not documented in bags/README.md'
    if committed_bags():
        names = {bag.name for bag in committed_bags()}
        assert set(REQUIRED) <= names, f'missing sample bags: {set(REQUIRED) - names}'


def test_every_committed_bag_decodes():
    """Each bag is closed cleanly and every message decodes with two independent readers."""
    from rosbags.highlevel import AnyReader
    for bag in committed_bags():
        reader = open_bag(bag)
        assert reader.closed_cleanly and not reader.problems, (bag, reader.problems)
        assert reader.verify() == reader.message_count > 0
        with AnyReader([bag]) as any_reader:
            count = 0
            for connection, _, raw in any_reader.messages():
                any_reader.deserialize(raw, connection.msgtype)
                count += 1
        assert count == reader.message_count, bag
        decoded = 0
        for file in reader.files:
            with open(file, 'rb') as stream:
                decoded += sum(1 for _ in make_reader(
                    stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
        assert decoded == reader.message_count, bag
        size = sum(f.stat().st_size for f in reader.files)
        assert size < 3_500_000, f'{bag.name} is {size} bytes; keep sample bags small'
