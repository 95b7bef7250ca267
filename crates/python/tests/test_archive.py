"""Archives: `simulate_files` and a real `dask.distributed.LocalCluster` with worker
processes write what `wheelvib simulate --manifest` writes, skip what is current, and
report a bad recording without losing the others."""

from __future__ import annotations

from pathlib import Path

import polars as pl
import pytest

import wheelvib
from conftest import copy


def archive(root: Path, datasets: Path) -> Path:
    """Three road recordings and one broken file, with a manifest naming them."""
    rec = root / "rec"
    copy(datasets / "door_threshold_2cm.csv", rec / "door.csv")
    copy(datasets / "curb_drop_5cm.csv", rec / "curb.csv")
    copy(datasets / "sine_2hz_5mm.csv", rec / "sine.csv")
    (rec / "broken.csv").write_text("t_s,road_m,speed_m_s\n0.0,0.0,1.0\n0.001,abc,1.0\n")
    manifest = rec / "manifest.csv"
    manifest.write_text(
        "file,trial,chair\n"
        "door.csv,threshold,c1\n"
        "curb.csv,curb,c1\n"
        "sine.csv,sine,c2\n"
        "broken.csv,broken,c3\n"
    )
    return manifest


def tables(out: Path) -> dict[str, pl.DataFrame]:
    """Every Parquet part under `out`, by its path relative to `out`."""
    return {str(p.relative_to(out)): pl.read_parquet(p) for p in sorted(out.rglob("*.parquet"))}


def check_report(report: pl.DataFrame, skipped: bool = False) -> None:
    by_trial = {r["trial"]: r for r in report.iter_rows(named=True)}
    assert list(report["trial"]) == ["threshold", "curb", "sine", "broken"], "manifest order"
    for trial in ("threshold", "curb", "sine"):
        assert by_trial[trial]["status"] == ("up to date" if skipped else "done"), by_trial[trial]
    bad = by_trial["broken"]
    assert bad["status"] == "FAILED"
    assert "broken.csv" in bad["error"] and "row" in bad["error"] and "road_m" in bad["error"]


def test_simulate_files_writes_what_the_command_line_writes(cli, datasets, tmp_path):
    manifest = archive(tmp_path, datasets)
    by_cli = tmp_path / "cli"
    done = cli("simulate", "--manifest", manifest, "--out", by_cli, "--quiet", check=False)
    assert done.returncode == 2, done.stderr  # the broken file: bad input, the others written
    out = tmp_path / "py"
    with pytest.raises(wheelvib.ArchiveError) as e:
        wheelvib.simulate_files(manifest, out)
    assert "1 of 4 recording(s) failed" in str(e.value)
    check_report(e.value.report)
    assert e.value.failed.height == 1
    a, b = tables(out), tables(by_cli)
    assert sorted(a) == sorted(b) and len(a) == 15  # 3 recordings x 5 tables
    for name in a:
        assert a[name].equals(b[name], null_equal=True), name
    assert not any("broken" in name for name in a), "nothing of the broken recording"
    # Run again: the three are current and skipped; the broken one fails again.
    again = wheelvib.simulate_files(manifest, out, raise_on_failure=False)
    check_report(again, skipped=True)


def test_dask_local_cluster_runs_one_task_per_recording(cli, datasets, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from wheelvib.dask import simulate_archive

    manifest = archive(tmp_path, datasets)
    by_cli = tmp_path / "cli"
    cli("simulate", "--manifest", manifest, "--out", by_cli, "--jobs", "2", "--quiet", check=False)
    out = tmp_path / "dask"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        report = simulate_archive(manifest, out, client, raise_on_failure=False)
        check_report(report)
        # The tasks ran in the workers' processes, not in this one.
        pids = client.run(lambda: __import__("os").getpid())
        assert len(pids) == 2
        a, b = tables(out), tables(by_cli)
        assert sorted(a) == sorted(b) and len(a) == 15
        for name in a:
            assert a[name].equals(b[name], null_equal=True), name
        # The same archive again: everything current is skipped; failures still raise.
        with pytest.raises(wheelvib.ArchiveError):
            simulate_archive(manifest, out, client)
        again = simulate_archive(manifest, out, client, raise_on_failure=False)
        check_report(again, skipped=True)
        # A setting every recording shares is refused before any task is sent.
        with pytest.raises(ValueError, match="knee"):
            simulate_archive(manifest, out, client, drive="knee")


def long_archive(root: Path, cli, n: int = 3) -> Path:
    """`n` recordings of 120 s at 1 kHz (long enough that a task is still running when its
    worker is killed), with a manifest."""
    rec = root / "long"
    rec.mkdir(parents=True)
    lines = ["file,trial,chair"]
    for i in range(n):
        f = rec / f"rough{i}.csv"
        cli("synth", "iso8608", "--out", f, "--duration-s", "120", "--seed", str(i + 1))
        lines.append(f"{f.name},rough,c{i}")
    manifest = rec / "manifest.csv"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def test_a_worker_killed_mid_task_loses_no_recording(cli, tmp_path):
    """A worker process dies while it solves a recording: Dask retries the task on the
    other worker, every recording ends `done`, only complete tables exist (no temporaries
    left by the killed run), and the outputs equal the command line's."""
    distributed = pytest.importorskip("dask.distributed")
    import os
    import time

    from wheelvib.dask import _one

    manifest = long_archive(tmp_path, cli)
    by_cli = tmp_path / "cli"
    cli("simulate", "--manifest", manifest, "--out", by_cli, "--jobs", "2", "--quiet")
    out = tmp_path / "dask"
    recs = wheelvib.read_manifest(manifest)
    settings = {"out_dir": str(out)}
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        futures = [
            client.submit(_one, r, settings, key=f"rec-{i}", pure=False)
            for i, r in enumerate(recs)
        ]
        # Wait (bounded) until a worker is running one of them, then kill that worker's
        # process; its nanny starts a new one.
        deadline = time.monotonic() + 120
        busy = {}
        while not busy and time.monotonic() < deadline:
            busy = {w: keys for w, keys in client.processing().items() if keys}
        assert busy, "no task started"
        victim, keys = next(iter(busy.items()))

        async def die() -> None:
            os._exit(1)

        client.run(die, workers=[victim], wait=False)
        reports = client.gather(futures)
        # The killed worker's task was retried: the scheduler counts it as suspicious.
        suspicious = client.run_on_scheduler(
            lambda dask_scheduler: sum(
                ts.suspicious for k, ts in dask_scheduler.tasks.items() if str(k).startswith("rec-")
            )
        )
        assert suspicious >= 1, f"no task was running on the killed worker ({keys})"
    assert [r["status"] for r in reports] == ["done"] * len(recs), reports
    leftovers = [p for p in out.rglob("*") if p.is_file() and p.name.startswith(".")]
    assert not leftovers, leftovers
    a, b = tables(out), tables(by_cli)
    assert sorted(a) == sorted(b) and len(a) == 5 * len(recs)
    for name in a:
        assert a[name].equals(b[name], null_equal=True), name
