"""Committed records carry no absolute paths of the machine that made them."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Absolute paths of a developer's machine: home and work folders, temporary folders, venvs.
ABSOLUTE = re.compile(r"(?<![\w.])/(?:work|root|home|tmp|Users|opt/venv)/[\w.+-]")
RECORD_SUFFIXES = {".md", ".json", ".csv", ".yml", ".yaml", ".txt", ".toml"}


def tracked_records() -> list[Path]:
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True,
                         check=True).stdout.split()
    return [ROOT / f for f in out if Path(f).suffix in RECORD_SUFFIXES and (ROOT / f).is_file()]


def test_no_absolute_machine_paths_in_committed_records():
    bad = []
    for path in tracked_records():
        for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if ABSOLUTE.search(line):
                bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()[:120]}")
    assert not bad, "absolute paths in committed records:\n" + "\n".join(bad)
