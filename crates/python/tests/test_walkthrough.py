"""docs/python/walkthrough.py (the walk-through of docs/python.md) runs as documented."""

from __future__ import annotations

import subprocess
import sys

import polars as pl

from conftest import REPO


def test_the_documented_walkthrough_runs(tmp_path):
    done = subprocess.run(
        [sys.executable, str(REPO / "docs" / "python" / "walkthrough.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "cushions.png").stat().st_size > 10_000
    by_cushion = pl.read_csv(tmp_path / "exposure_by_cushion.csv")
    assert set(by_cushion["cushion"]) == {"paper_foam", "soft_foam"}
    # The softer cushion changes what reaches the pelvis (the seat is measured: the same).
    def aw(location: str, source: str) -> dict[str, float]:
        rows = by_cushion.filter((pl.col("location") == location) & (pl.col("source") == source))
        return {r["cushion"]: r["aw_m_s2"] for r in rows.iter_rows(named=True)}

    pelvis, seat = aw("pelvis", "model"), aw("seat", "measured")
    assert pelvis["paper_foam"] != pelvis["soft_foam"]
    assert seat["paper_foam"] == seat["soft_foam"]
    parts = list((tmp_path / "archive").rglob("*.parquet"))
    assert len(parts) == 3 * 5, parts
