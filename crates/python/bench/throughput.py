"""Throughput of `wheelvib.simulate` from Python against the command line's, and with two
threads against one (a benchmark, not a test: run it on a release build of the wheel).

    pip install ./crates/python                       # release build
    cargo build --release                              # the CLI to compare with
    python crates/python/bench/throughput.py [--cli target/release/wheelvib] [--seconds 300] [--rounds 5]

For each round: the CLI's `simulate` of a recording (its in-process figure, from its
summary line), Python's `simulate` of the same samples in one thread, then two threads each
simulating its own copy. Prints each round and the medians (M samples/s) with the ratios.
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


def cli_rate(cli: str, path: Path, out: Path) -> float:
    done = subprocess.run([cli, "simulate", str(path), "--out", str(out), "--force"],
                          capture_output=True, text=True, check=True)
    m = re.search(r"\(([\d.]+) M samples/s\)", done.stderr)
    if not m:
        raise SystemExit(f"no rate in the CLI's summary: {done.stderr}")
    return float(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/wheelvib")
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    df = road(a.seconds)
    n = df.height
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_0.csv"
        df.write_csv(path, float_precision=17)
        df = pl.read_csv(path)  # the very samples the CLI reads
        wheelvib.simulate(df)  # warm-up
        rows = []
        for r in range(a.rounds):
            c = cli_rate(a.cli, path, Path(tmp) / "out")
            t0 = time.perf_counter()
            wheelvib.simulate(df)
            one = n / (time.perf_counter() - t0) / 1e6
            t0 = time.perf_counter()
            with ThreadPoolExecutor(2) as pool:
                list(pool.map(lambda i: wheelvib.simulate(df, chair=str(i)), range(2)))
            two = 2 * n / (time.perf_counter() - t0) / 1e6
            rows.append((c, one, two))
            print(f"round {r + 1}: CLI {c:.2f}, Python 1 thread {one:.2f} ({one / c:.2f}), "
                  f"2 threads {two:.2f} ({two / one:.2f}x) M samples/s")
    med = [statistics.median(x) for x in zip(*rows)]
    print(f"median: CLI {med[0]:.2f}, Python {med[1]:.2f} ({med[1] / med[0]:.2f} of the CLI), "
          f"2 threads {med[2]:.2f} M samples/s ({med[2] / med[1]:.2f}x one thread)")


if __name__ == "__main__":
    main()
