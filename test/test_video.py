"""`chugo run --video FILE`: an offscreen side-view GIF of the run (sim/video.py)."""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import SESSION_DOMAIN_ID
import numpy as np
import pytest


def _chugo(*args, timeout=200):
    env = dict(os.environ, CHUGO_DOMAIN_ID=str(SESSION_DOMAIN_ID))
    return subprocess.run([str(Path(sys.prefix) / 'bin' / 'chugo'), 'run', *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.ros
@pytest.mark.slow
def test_flat_run_renders_a_moving_gif(tmp_path):
    from PIL import Image
    gif, summary = tmp_path / 'flat.gif', tmp_path / 'summary.json'
    proc = _chugo('flat', '--video', str(gif), '--summary-json', str(summary))
    assert proc.returncode == 0, proc.stderr
    info = json.loads(summary.read_text())['video']
    assert info['frames'] > 20 and info['path'] == str(gif)
    with Image.open(gif) as image:
        assert image.size == (400, 225) and image.n_frames > 5
        first = np.asarray(image.convert('RGB'), dtype=float)
        image.seek(image.n_frames - 1)
        last = np.asarray(image.convert('RGB'), dtype=float)
    assert np.abs(first - last).mean() > 1.0          # the vehicle moved across the view


def test_video_refuses_other_formats():
    proc = _chugo('flat', '--video', 'run.mp4', timeout=60)
    assert proc.returncode == 1 and 'Traceback' not in proc.stderr
    assert proc.stderr.strip().splitlines() == ['chugo: error: --video run.mp4: only .gif '
                                                'is written']
