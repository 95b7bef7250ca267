"""Throughput of `wheelvib.simulate` from Python against the command line's, and with two
threads against one (a benchmark, not a test: run it on a release build of the wheel).

    pip install ./crates/python                       # release build
    cargo build --release                              # the CLI to compare with
    python crates/python/bench/throughput.py [--cli target/release/wheelvib] [--seconds 300] [--rounds 5]

For each round: the CLI's `simulate` of two copies of a recording with one job (its
in-process figure, from its summary line, reading the CSV included), Python's `simulate` of
the same samples in one thread (read from the CSV with polars, and from a DataFrame already
in memory), then two threads each simulating its own copy. Prints each round and the medians (M samples/s) with the ratios.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import polars as pl

import wheelvib


def road(seconds: float, fs: float = 1000.0, seed: int = 1) -> pl.DataFrame:
    """A random road under both tyres (band-limited noise, a few mm)."""
    n = int(seconds * fs) + 1
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    kernel = np.ones(25) / 25.0
    front = np.convolve(rng.normal(0, 0.004, n), kernel, mode="same")
    rear = np.convolve(rng.normal(0, 0.004, n), kernel, mode="same")
    return pl.DataFrame({"t_s": t, "front_m": front, "rear_m": rear})


def cli_rate(cli: str, folder: Path, out: Path) -> float:
    """The CLI's in-process figure: its summary line over the folder's recordings, one job
    (reading the CSV files included)."""
    done = subprocess.run([cli, "simulate", str(folder), "--out", str(out), "--force",
                           "--jobs", "1"], capture_output=True, text=True, check=True)
    m = re.search(r"\(([\d.]+) ([Mk]) samples/s\)", done.stderr)
    if not m:
        raise SystemExit(f"no rate in the CLI's summary: {done.stderr}")
    return float(m.group(1)) * (1.0 if m.group(2) == "M" else 1e-3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/wheelvib")
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    df = road(a.seconds)
    n = df.height
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "rec"
        folder.mkdir()
        path = folder / "bench_0.csv"
        df.write_csv(path, float_precision=17)
        df.write_csv(folder / "bench_1.csv", float_precision=17)
        df = pl.read_csv(path)  # the very samples the CLI reads
        wheelvib.simulate(df)  # warm-up
        rows = []
        for r in range(a.rounds):
            c = cli_rate(a.cli, folder, Path(tmp) / "out")
            t0 = time.perf_counter()
            wheelvib.simulate(pl.read_csv(path))
            with_csv = n / (time.perf_counter() - t0) / 1e6
            t0 = time.perf_counter()
            wheelvib.simulate(df)
            one = n / (time.perf_counter() - t0) / 1e6
            t0 = time.perf_counter()
            with ThreadPoolExecutor(2) as pool:
                list(pool.map(lambda i: wheelvib.simulate(df, chair=str(i)), range(2)))
            two = 2 * n / (time.perf_counter() - t0) / 1e6
            rows.append((c, with_csv, one, two))
            print(f"round {r + 1}: CLI {c:.2f}; Python from the CSV {with_csv:.2f} "
                  f"({with_csv / c:.2f}), from the DataFrame {one:.2f} ({one / c:.2f}); "
                  f"2 threads {two:.2f} ({two / one:.2f}x) M samples/s")
    med = [statistics.median(x) for x in zip(*rows)]
    print(f"median: CLI {med[0]:.2f}; Python from the CSV {med[1]:.2f} ({med[1] / med[0]:.2f} "
          f"of the CLI), from the DataFrame {med[2]:.2f} ({med[2] / med[0]:.2f}); 2 threads "
          f"{med[3]:.2f} M samples/s ({med[3] / med[2]:.2f}x one thread)")


if __name__ == "__main__":
    main()
