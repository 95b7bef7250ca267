"""Shared fixtures: the repository, the command-line binary, the bundled datasets."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
DATASETS = REPO / "datasets"


def _binary() -> Path:
    """The `wheelvib` binary the tests compare with: $WHEELVIB_BIN, else the debug build in
    $CARGO_TARGET_DIR or the repository's target folder."""
    if os.environ.get("WHEELVIB_BIN"):
        return Path(os.environ["WHEELVIB_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "debug" / "wheelvib"


@pytest.fixture(scope="session")
def cli():
    """Runs `wheelvib ARGS…`, failing the test with its stderr when it fails."""
    binary = _binary()
    if not binary.exists():
        pytest.fail(f"no wheelvib binary at {binary}: build it (cargo build) or set WHEELVIB_BIN")

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        done = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
        if check and done.returncode != 0:
            pytest.fail(f"wheelvib {' '.join(map(str, args))}: exit {done.returncode}\n{done.stderr}")
        return done

    return run


@pytest.fixture()
def datasets() -> Path:
    return DATASETS


def copy(src: Path, dst: Path) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    return dst
