"""bench/control_loop.py runs end to end (a smoke test: no timing is asserted)."""
import json
from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent


def test_control_loop_benchmark_runs(tmp_path):
    """One short rate measured twice on the control stack, no lockstep: the JSON's shape."""
    out = tmp_path / 'x.json'
    result = subprocess.run([sys.executable, str(REPO / 'bench' / 'control_loop.py'),
                             '--seconds', '1', '--rates', '100', '--repeats', '2',
                             '--skip-lockstep', '--stack', '--output', str(out)],
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads(out.read_text())
    assert set(data) >= {'rates', 'lockstep_rtf', 'core', 'machine'}
    rate = data['rates']['100']
    assert set(rate) >= {'p50_ms', 'p99_ms', 'max_ms', 'missed_cycles', 'achieved_hz',
                         'floor_p99_ms', 'p99_over_floor_median'}
    assert len(rate['repeats']) == 2
    assert rate['p99_median_ms'] == round(
        (rate['repeats'][0]['p99_ms'] + rate['repeats'][1]['p99_ms']) / 2, 3)
    assert set(data['core']) == {'references_per_s', 'pid_updates_per_s'}
    assert out.with_suffix('.md').exists()
