"""The walk-through of docs/python.md, as one script a notebook can be cut from.

    pip install ./crates/python matplotlib "dask[distributed]"
    python docs/python/walkthrough.py [OUT_DIR]          # default: out/python

It loads the bundled seat-pad recording, runs it on two cushions, compares their exposure,
plots the pelvis on both next to the measured one, and runs an archive of recordings on a
local Dask cluster. The tests run it (crates/python/tests/test_walkthrough.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed; the figure goes to a PNG
import matplotlib.pyplot as plt
import polars as pl

import wheelvib
from dask.distributed import Client, LocalCluster
from wheelvib.dask import simulate_archive

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "out" / "python"
    out.mkdir(parents=True, exist_ok=True)

    # --- 1. Load a recording --------------------------------------------------------------
    # A field trial's seat pad and pelvis accelerometers, in g with gravity, time stamps
    # jittered as a logger writes them: `simulate` resamples it exactly as the CLI does.
    rec = pl.read_csv(ROOT / "datasets" / "field_seat_pad_class_c.csv")
    print(rec.head(3))

    # --- 2. Simulate two cushions ---------------------------------------------------------
    # Driven at the measured seat pad: the model predicts what reaches the pelvis and the head
    # through each cushion (the bundled presets, `wheelvib.Model.cushions()`).
    cushions = ["paper_foam", "soft_foam"]
    runs = {
        name: wheelvib.simulate(
            rec, drive="seat", model=wheelvib.Model().with_cushion(name), trial=name
        )
        for name in cushions
    }

    # --- 3. Compare exposure --------------------------------------------------------------
    # One row per location and source: the model's pelvis on each cushion, and the measured
    # pelvis (the same on both: it is the recording).
    exposure = pl.concat(
        r["exposure"].with_columns(pl.lit(name).alias("cushion")) for name, r in runs.items()
    )
    summary = exposure.select(
        "cushion", "location", "source", "aw_m_s2", "vdv_m_s1_75", "crest_factor", "a8_m_s2"
    ).sort("location", "source", "cushion")
    print(summary)
    summary.write_csv(out / "exposure_by_cushion.csv")

    # --- 4. Plot with matplotlib ----------------------------------------------------------
    # Left: two seconds of the pelvis, measured and modelled on each cushion. Right: the VDV
    # that reaches the pelvis and the head on each cushion, the measured pelvis dashed.
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), width_ratios=[3, 2])
    first = runs[cushions[0]]["response"]
    shown = first.filter((pl.col("t_s") >= 10.0) & (pl.col("t_s") < 12.0))
    left.plot(shown["t_s"], shown["measured_pelvis_acc_m_s2"], color="0.55", lw=1.6,
              label="pelvis, measured")
    for name, r in runs.items():
        resp = r["response"].filter((pl.col("t_s") >= 10.0) & (pl.col("t_s") < 12.0))
        left.plot(resp["t_s"], resp["pelvis_acc_m_s2"], lw=1.0, label=f"pelvis, model on {name}")
    left.set_xlabel("time (s)")
    left.set_ylabel("acceleration, offset removed (m/s²)")
    left.legend(loc="upper right", fontsize=8)
    model_rows = summary.filter(pl.col("source") == "model")
    locations = ["pelvis", "head"]
    width = 0.8 / len(cushions)
    for i, name in enumerate(cushions):
        vdv = [model_rows.filter((pl.col("cushion") == name) & (pl.col("location") == loc))
               ["vdv_m_s1_75"][0] for loc in locations]
        right.bar([k + i * width for k in range(len(locations))], vdv, width, label=name)
    measured = summary.filter((pl.col("location") == "pelvis") & (pl.col("source") == "measured"))
    right.axhline(measured["vdv_m_s1_75"][0], color="0.4", ls="--", lw=1,
                  label="pelvis, measured")
    right.set_xticks([k + width * (len(cushions) - 1) / 2 for k in range(len(locations))],
                     locations)
    right.set_ylabel("VDV (m/s^1.75)")
    right.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "cushions.png", dpi=110)
    print("figure:", out / "cushions.png")

    # --- 5. Run an archive on a local cluster ---------------------------------------------
    # A manifest names each recording's trial and chair; every task runs one recording as
    # `wheelvib simulate --manifest` does, into the same hive layout. For a real cluster,
    # `Client("tcp://scheduler:8786")`, with the recordings and out on a file system every
    # worker sees.
    manifest = out / "manifest.csv"
    manifest.write_text(
        "file,trial,chair\n"
        + "".join(
            f"{ROOT / 'datasets' / f},{t},c1\n"
            for f, t in [
                ("door_threshold_2cm.csv", "threshold"),
                ("curb_drop_5cm.csv", "curb"),
                ("route_threshold_pavement_curb.csv", "route"),
            ]
        )
    )
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        report = simulate_archive(manifest, out / "archive", client)
    print(report.select("status", "trial", "chair", "samples", "seconds"))
    seat = (
        pl.scan_parquet(out / "archive" / "exposure" / "**" / "*.parquet", hive_partitioning=True)
        .filter(pl.col("location") == "seat")
        .select("trial", "chair", "aw_m_s2", "vdv_m_s1_75")
        .collect()
        .sort("trial")
    )
    print(seat)


if __name__ == "__main__":
    # Dask starts its worker processes by importing this file again: the work stays under
    # this guard (a notebook needs none).
    main()
