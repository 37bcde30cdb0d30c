"""``chugo bag info|play|record`` on good and bad input: one clear line, exit != 0."""
import shutil
import signal
import subprocess

from conftest import executable
from mcap.reader import make_reader
import pytest

from chugo_vehicle.bag.qos import QosProfile
from chugo_vehicle.bag.writer import BagWriter, WriterOptions

STRING_CDR = b'\x00\x01\x00\x00\x06\x00\x00\x00hello\x00\x00\x00'


def _chugo(*args, timeout=60):
    return subprocess.run([executable('chugo'), *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    """Write a clean bag with 200 String messages over 2 s in many chunks."""
    directory = tmp_path_factory.mktemp('cli') / 'good'
    with BagWriter(directory, options=WriterOptions(chunk_size=1024)) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String', [QosProfile()])
        for i in range(200):
            writer.write('/chatter', STRING_CDR, 10**18 + i * 10**7)
    return directory


def _one_error_line(result, *words):
    assert result.returncode != 0
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_info_describes_a_clean_bag_and_its_bare_mcap(good_bag):
    """Topics, types, counts, duration, size, compression, for the directory and the file."""
    for target in (good_bag, good_bag / 'good_0.mcap'):
        result = _chugo('bag', 'info', str(target))
        assert result.returncode == 0, result.stderr
        out = result.stdout
        assert 'Topic: /chatter | Type: std_msgs/msg/String | Count: 200' in out
        assert 'Duration:          1.990000000s' in out
        assert 'Messages:          200' in out
        assert 'zstd' in out and 'Closed cleanly:    yes' in out
        assert 'Bag size:' in out and 'KiB' in out


@pytest.mark.parametrize('command', ['info', 'play'])
def test_missing_and_non_mcap_paths(command, tmp_path):
    """A path that does not exist, and a text file named .mcap."""
    _one_error_line(_chugo('bag', command, str(tmp_path / 'nope')), 'no such bag')
    fake = tmp_path / 'fake.mcap'
    fake.write_text('not a bag\n')
    _one_error_line(_chugo('bag', command, str(fake)), 'not an MCAP file')
    empty = tmp_path / 'empty'
    empty.mkdir()
    _one_error_line(_chugo('bag', command, str(empty)), 'neither metadata.yaml nor')


def test_truncated_and_corrupted_files(good_bag, tmp_path):
    """Info reads up to the damage, says so in one warning line, and exits non-zero."""
    whole = (good_bag / 'good_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(whole[:len(whole) // 2])
    result = _chugo('bag', 'info', str(cut))
    _one_error_line(result, 'truncated or damaged')
    readable = int(result.stdout.split('Messages:')[1].split()[0])
    assert 0 < readable < 200
    with open(good_bag / 'good_0.mcap', 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[4]
    corrupt = bytearray(whole)
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2  # inside compressed data
    corrupt[middle:middle + 16] = b'\xff' * 16
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(corrupt))
    result = _chugo('bag', 'info', str(bad))
    _one_error_line(result, 'damaged')
    assert 'Closed cleanly:    NO' in result.stdout


def test_bag_without_metadata_yaml_is_recovered_with_a_warning(good_bag, tmp_path):
    """A directory holding only the .mcap: info works and says it was not closed cleanly."""
    directory = tmp_path / 'nometa'
    directory.mkdir()
    shutil.copy(good_bag / 'good_0.mcap', directory)
    result = _chugo('bag', 'info', str(directory))
    _one_error_line(result, 'no metadata.yaml', 'not closed cleanly')
    assert 'Count: 200' in result.stdout


def test_reindex_makes_a_truncated_bag_clean(good_bag, tmp_path):
    """Reindex keeps every readable message; the result opens in rosbags."""
    from rosbags.highlevel import AnyReader
    directory = tmp_path / 'cut'
    directory.mkdir()
    whole = (good_bag / 'good_0.mcap').read_bytes()
    (directory / 'good_0.mcap').write_bytes(whole[:len(whole) * 2 // 3])
    before = _chugo('bag', 'info', str(directory))
    readable = int(before.stdout.split('Messages:')[1].split()[0])
    result = _chugo('bag', 'reindex', str(directory))
    assert result.returncode == 0, result.stderr
    assert f'{readable} messages kept' in result.stdout
    assert (directory / 'good_0.mcap.unclosed').is_file()
    after = _chugo('bag', 'info', str(directory))
    assert after.returncode == 0 and 'Closed cleanly:    yes' in after.stdout
    with AnyReader([directory]) as reader:
        assert sum(1 for _ in reader.messages()) == readable
    _one_error_line(_chugo('bag', 'reindex', str(directory)), 'nothing to reindex')


def test_broken_metadata_yaml(good_bag, tmp_path):
    """Invalid YAML or a missing key in metadata.yaml is named in one line."""
    directory = tmp_path / 'badmeta'
    shutil.copytree(good_bag, directory)
    (directory / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
    _one_error_line(_chugo('bag', 'info', str(directory)), 'not valid YAML')
    (directory / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  version: 9\n')
    _one_error_line(_chugo('bag', 'play', str(directory)), 'invalid bag metadata')


def test_play_refuses_unknown_message_type(tmp_path):
    """A bag whose type is not installed cannot be published: one line, exit 1."""
    directory = tmp_path / 'alien'
    with BagWriter(directory) as writer:
        writer.add_topic('/alien', 'no_such_msgs/msg/Thing', [QosProfile()],
                         definition='int32 x\n', type_description_hash='')
        writer.write('/alien', b'\x00\x01\x00\x00\x01\x00\x00\x00', 1)
    assert _chugo('bag', 'info', str(directory)).returncode == 0
    _one_error_line(_chugo('bag', 'play', str(directory)), 'unknown message type',
                    'no_such_msgs/msg/Thing')


def test_play_rejects_bad_options(good_bag):
    """Out-of-range rate and a topic not in the bag."""
    _one_error_line(_chugo('bag', 'play', str(good_bag), '--rate', '0'), 'rate')
    _one_error_line(_chugo('bag', 'play', str(good_bag), '--topics', '/nope'),
                    '/nope is not in the bag')


def test_record_cli_stops_cleanly_and_rejects_bad_output(tmp_path):
    """``chugo bag record`` finalizes on Ctrl-C; an existing non-empty output is refused."""
    output = tmp_path / 'rec'
    proc = subprocess.Popen([executable('chugo'), 'bag', 'record', '-o', str(output), 'chatter'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline_ok = _wait_file(output / 'rec_0.mcap')
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert deadline_ok and proc.returncode == 0, err
    assert (output / 'metadata.yaml').is_file()
    result = _chugo('bag', 'info', str(output))
    assert result.returncode == 0 and 'Messages:          0' in result.stdout
    _one_error_line(_chugo('bag', 'record', '-o', str(output)), 'not empty')


def _wait_file(path, timeout=15.0):
    import time
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            time.sleep(0.5)
            return True
        time.sleep(0.05)
    return False
