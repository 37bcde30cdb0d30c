"""The ament linters, run for real on the package, its tests and benchmarks."""
from pathlib import Path

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main
import pytest

REPO = Path(__file__).resolve().parent.parent
PATHS = [str(REPO / p) for p in ('chugo_vehicle', 'test', 'bench', 'launch', 'setup.py')
         if (REPO / p).exists()]


@pytest.mark.linter
def test_flake8():
    """ament_flake8 (flake8 + quotes, import-order, docstrings, builtins, comprehensions).

    ament's own configuration, with ``chugo_vehicle`` named as the application so imports
    group as stdlib, third party, then ours (test/ament_flake8.ini).
    """
    config = str(Path(__file__).parent / 'ament_flake8.ini')
    rc, errors = main_with_errors(argv=['--config', config, *PATHS])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)


@pytest.mark.linter
def test_pep257():
    """ament_pep257 with the ament convention; summaries sit on the first line (PEP 257).

    The ament convention ignores D212 but not its mirror D213; we write the summary on the
    opening line as PEP 257 itself shows, so D213 is ignored instead.
    """
    rc = pep257_main(argv=['--add-ignore', 'D213', '--',
                           str(REPO / 'chugo_vehicle'), str(REPO / 'bench')])
    assert rc == 0, 'Found code style errors / warnings'
