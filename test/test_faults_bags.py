"""Fault injection, bags: damaged and unclosed bags are refused, never read as numbers."""
from __future__ import annotations

from pathlib import Path
import shutil
import struct
import subprocess
import sys

import pytest

from chugo_vehicle.bag.reader import open_bag, open_verified
from chugo_vehicle.core.errors import ChugoError

SAMPLE = Path(__file__).resolve().parent.parent / 'bags' / 'step_proposed'


def _copy(tmp_path) -> tuple[Path, Path]:
    bag = tmp_path / SAMPLE.name
    shutil.copytree(SAMPLE, bag)
    return bag, next(bag.glob('*.mcap'))


def _flip(mcap: Path, at_fraction=1 / 3, n=64) -> None:
    data = bytearray(mcap.read_bytes())
    start = int(len(data) * at_fraction)
    for i in range(start, start + n):
        data[i] ^= 0xFF
    mcap.write_bytes(bytes(data))


def _cut_summary(mcap: Path) -> None:
    """Truncate the file where its summary section starts (as a killed recorder leaves it)."""
    data = mcap.read_bytes()
    footer = data[-8 - 29:-8]                     # opcode, length, 2 offsets, CRC
    assert footer[0] == 0x02
    summary_start = struct.unpack_from('<Q', footer, 9)[0]
    assert 0 < summary_start < len(data)
    mcap.write_bytes(data[:summary_start])


def _analyze(bag: Path):
    return subprocess.run([sys.executable, '-m', 'chugo_vehicle.cli.main', 'analyze',
                           str(bag)], capture_output=True, text=True, timeout=120)


def test_clean_sample_bag_is_analyzed(tmp_path):
    bag, _ = _copy(tmp_path)
    result = _analyze(bag)
    assert result.returncode == 0, result.stderr
    assert 'slip' in result.stdout.lower()


def test_flipped_bytes_are_refused_in_one_line(tmp_path):
    bag, mcap = _copy(tmp_path)
    _flip(mcap)
    result = _analyze(bag)
    assert result.returncode != 0
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'damaged' in lines[0], result.stderr
    assert result.stdout.strip() == ''            # no figures from damaged data
    with pytest.raises(ChugoError):
        open_verified(bag)


def test_unclosed_bag_points_at_reindex(tmp_path):
    bag, mcap = _copy(tmp_path)
    _cut_summary(mcap)
    result = _analyze(bag)
    assert result.returncode != 0
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'chugo bag reindex' in lines[0], result.stderr
    reindexed = subprocess.run([sys.executable, '-m', 'chugo_vehicle.cli.main', 'bag',
                                'reindex', str(bag)], capture_output=True, text=True,
                               timeout=120)
    assert reindexed.returncode == 0, reindexed.stderr
    assert _analyze(bag).returncode == 0


def test_huge_record_length_is_damage_not_memory_error(tmp_path):
    bag, mcap = _copy(tmp_path)
    _cut_summary(mcap)
    data = bytearray(mcap.read_bytes())
    struct.pack_into('<Q', data, 9, 10 ** 15)     # the header record's length: 1 PB
    mcap.write_bytes(bytes(data))
    reader = open_bag(bag)                        # reads are bounded by the file size
    assert not reader.closed_cleanly and reader.message_count == 0
    assert any('damaged' in p or 'truncated' in p for p in reader.problems)


def test_reader_context_manager_opens_and_closes(tmp_path):
    bag, _ = _copy(tmp_path)
    with open_bag(bag) as reader:
        stream = reader.messages()
        assert next(stream).topic
        assert reader._streams                   # a running read holds its file
    assert reader.closed and not reader._streams
    assert list(stream) == []                    # the running read ends with the close
    with pytest.raises(ChugoError):
        next(reader.messages())


def test_reader_opens_on_enter_and_reopens_after_close(tmp_path):
    """A reader is built closed; entering opens it, leaving closes it, entering again reopens."""
    from chugo_vehicle.bag.reader import BagReader
    bag, _ = _copy(tmp_path)
    reader = BagReader(bag)
    assert reader.closed and reader.topics == {} and list(reader.messages()) == []
    with reader:
        assert not reader.closed and reader.message_count > 0
        count = reader.message_count
    assert reader.closed
    with reader:
        assert sum(1 for _ in reader.messages()) == count


@pytest.mark.parametrize('error', [MemoryError, KeyboardInterrupt])
def test_damage_handlers_let_memory_error_and_interrupts_through(tmp_path, monkeypatch,
                                                                 error):
    """Running out of memory or Ctrl-C while scanning is not read as damage."""
    import chugo_vehicle.bag.reader as reader_module
    bag, mcap = _copy(tmp_path)
    _cut_summary(mcap)                            # read by scanning, chunk by chunk

    def fail(*args, **kwargs):
        raise error()

    monkeypatch.setattr(reader_module, 'breakup_chunk', fail)
    with pytest.raises(error):
        open_bag(bag)
