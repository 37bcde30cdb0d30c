"""`chugo --version` names the package version of package.xml."""
from __future__ import annotations

from pathlib import Path
import re
import subprocess
import sys


def test_version_matches_package_xml(repo_root):
    text = (repo_root / 'package.xml').read_text()
    expected = re.search(r'<version>([^<]+)</version>', text).group(1)
    proc = subprocess.run([str(Path(sys.prefix) / 'bin' / 'chugo'), '--version'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f'chugo {expected}'
