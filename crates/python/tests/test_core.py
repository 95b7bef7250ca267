"""The package against the command line: the same numbers, bit for bit, for the same
samples and settings; and bad input refused with the command line's message."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest

import wheelvib
from wheelvib import read_tables


def assert_same_tables(a: dict[str, pl.DataFrame], b: dict[str, pl.DataFrame]) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        x, y = a[name], b[name]
        assert x.columns == y.columns, name
        assert x.height == y.height, name
        # Bit for bit, NaN included (polars' equals treats NaN as equal to NaN).
        assert x.equals(y, null_equal=True), f"{name} differs"


def seat_record(n: int = 6000, fs: float = 500.0) -> pl.DataFrame:
    """A seat-pad record with gravity and a bias, on a uniform time grid."""
    t = np.arange(n) / fs
    seat = 9.81 + 0.04 + 0.9 * np.sin(2 * np.pi * 4.5 * t) + 0.3 * np.sin(2 * np.pi * 11 * t)
    return pl.DataFrame({"t_s": t, "seat_acc_m_s2": seat})


def write_csv(df: pl.DataFrame, path) -> None:
    # repr() round-trips every double, so the file holds the same bits as the frame.
    with open(path, "w") as f:
        f.write(",".join(df.columns) + "\n")
        for row in df.iter_rows():
            f.write(",".join(repr(float(v)) for v in row) + "\n")


def test_model_matches_the_command_line(cli):
    m = wheelvib.Model()
    want = json.loads(cli("model", "--json").stdout)
    assert m.masses == want["masses"]
    modes = m.modes()
    assert modes.height == len(want["modes"])
    assert np.array_equal(
        modes["natural_freq_hz"].to_numpy(), [x["natural_freq_hz"] for x in want["modes"]]
    )
    f = np.asarray(want["transmissibility"]["freq_hz"])
    ratio = np.asarray(want["transmissibility"]["pelvis"]) / np.asarray(
        want["transmissibility"]["seat"]
    )
    got = m.transmissibility(f, "pelvis", "seat")
    assert np.allclose(got, ratio, rtol=1e-12, atol=0)
    # The same model from its parameter text.
    again = wheelvib.Model.from_toml(m.params_toml())
    assert np.array_equal(again.transmissibility(f), got)


ROAD_DATASETS = sorted(
    p.name for p in (Path(__file__).resolve().parents[3] / "datasets").glob("*.csv")
    if not p.name.startswith("field_")
)


@pytest.mark.parametrize("name", ROAD_DATASETS)
def test_every_bundled_road_equals_the_command_line(cli, datasets, tmp_path, name):
    src = datasets / name
    cli("simulate", src, "--out", tmp_path, "--quiet")
    trial = src.stem
    assert_same_tables(wheelvib.simulate(pl.read_csv(src), trial=trial),
                       read_tables(tmp_path, trial, "0"))


def test_the_bundled_field_record_equals_the_command_line(cli, datasets, tmp_path):
    """Seat pad and pelvis in g, jittered time stamps: resampled onto the reader's grid,
    driven at the seat, the pelvis compared with the model."""
    src = datasets / "field_seat_pad_class_c.csv"
    cli("simulate", src, "--drive", "seat", "--out", tmp_path, "--quiet")
    trial = src.stem
    got = wheelvib.simulate(pl.read_csv(src), drive="seat", trial=trial)
    assert "measured_pelvis_acc_m_s2" in got["response"].columns
    assert_same_tables(got, read_tables(tmp_path, trial, "0"))
    # And with a rest interval for the offsets.
    out = tmp_path / "rest"
    cli("simulate", src, "--drive", "seat", "--rest-s", "1:3", "--out", out, "--quiet")
    got = wheelvib.simulate(pl.read_csv(src), drive="seat", rest_s=(1.0, 3.0), trial=trial)
    assert_same_tables(got, read_tables(out, trial, "0"))


def test_simulate_a_road_equals_the_command_line(cli, datasets, tmp_path):
    src = datasets / "door_threshold_2cm.csv"
    cli("simulate", src, "--out", tmp_path, "--quiet")
    want = read_tables(tmp_path, "door_threshold_2cm", "0")
    got = wheelvib.simulate(pl.read_csv(src), trial="door_threshold_2cm")
    assert set(want) == {"response", "windows", "exposure", "alarms", "spectra"}
    assert_same_tables(got, want)
    # Keyword arrays instead of a frame, and a chosen set of tables.
    road = pl.read_csv(src)
    some = wheelvib.simulate(
        t_s=road["t_s"].to_numpy(),
        road_m=road["road_m"].to_numpy(),
        speed_m_s=road["speed_m_s"].to_numpy(),
        tables=["exposure", "alarms"],
        trial="door_threshold_2cm",
    )
    assert sorted(some) == ["alarms", "exposure"]
    assert some["exposure"].equals(want["exposure"])


def test_simulate_accelerations_equals_the_command_line(cli, tmp_path):
    df = seat_record()
    path = tmp_path / "seat_c1.csv"
    write_csv(df, path)
    out = tmp_path / "out"
    cli("simulate", path, "--drive", "seat", "--window-s", "2", "--out", out, "--quiet")
    want = read_tables(out, "seat_c1", "0")
    got = wheelvib.simulate(df, drive="seat", window_s=2.0, trial="seat_c1")
    assert_same_tables(got, want)
    # In g: the same record divided by g reads back through the same factor.
    g = df.with_columns(pl.col("seat_acc_m_s2") / wheelvib.STANDARD_GRAVITY_M_S2).rename(
        {"seat_acc_m_s2": "seat_acc_g"}
    )
    in_g = wheelvib.simulate(g, drive="seat", window_s=2.0, trial="seat_c1")
    seat = in_g["exposure"].filter(pl.col("location") == "seat")["aw_m_s2"][0]
    assert math.isclose(seat, got["exposure"].filter(pl.col("location") == "seat")["aw_m_s2"][0],
                        rel_tol=1e-12)


def test_the_solver_streams_what_simulate_solves():
    df = seat_record()
    batch = wheelvib.simulate(df, drive="seat")
    mean = float(np.mean(df["seat_acc_m_s2"].to_numpy()))
    # A known offset: rows come out as the chunks go in, not at the end.
    solver = wheelvib.Solver(drive="seat", offsets={"seat": mean})
    parts, windows = [], []
    for start in range(0, df.height, 777):
        out = solver.push(df.slice(start, 777))
        parts.append(out["response"])
        windows += out["windows"]
    end = solver.finish()
    parts.append(end["response"])
    streamed = pl.concat([p for p in parts if p.height])
    assert sum(p.height for p in parts[:-1]) > 0, "rows before finish()"
    assert streamed.height == df.height
    want = batch["response"]
    pelvis = "pelvis_acc_m_s2"
    # The offset here is numpy's mean, not the readers' compensated one: equal to rounding.
    assert np.allclose(streamed[pelvis].to_numpy(), want[pelvis].to_numpy(), rtol=0, atol=1e-12)
    assert len(windows) + len(end["windows"]) == batch["windows"].height
    assert {r["location"] for r in end["exposure"]} == {"seat", "head", "pelvis"}
    # The record mean by default: everything comes at finish(), bit for bit.
    held = wheelvib.Solver(drive="seat")
    assert held.push(df)["response"].height == 0
    last = held.finish()["response"]
    assert last[pelvis].equals(want[pelvis])


def test_the_meter_and_the_weighting_agree_with_the_exposure_table():
    df = seat_record()
    out = wheelvib.simulate(df, drive="seat")
    seat = out["exposure"].filter(pl.col("location") == "seat").row(0, named=True)
    x = df["seat_acc_m_s2"].to_numpy()
    # The stage removes the record mean (compensated sum); numpy's agrees to rounding.
    offset = np.mean(x)
    meter = wheelvib.ExposureMeter(500.0, "wk")
    rng = np.random.default_rng(7)
    at = 0
    while at < len(x):
        n = int(rng.integers(1, 900))
        meter.push(x[at : at + n] - offset)
        at += n
    for key in ("aw_m_s2", "mtvv_m_s2", "vdv_m_s1_75", "crest_factor"):
        assert math.isclose(getattr(meter, key), seat[key], rel_tol=1e-9), key
    # Chunking does not matter: one push gives the same bits.
    one = wheelvib.ExposureMeter(500.0, "wk")
    one.push(x - offset)
    assert one.result() == meter.result()
    # The weighting within ISO 8041-1's 0.1 dB of the analog definition in its band.
    w = wheelvib.Weighting("wk", 1000.0)
    f = np.geomspace(0.5, 80.0, 40)
    db = 20 * np.log10(w.magnitude(f) / w.analog_magnitude(f))
    assert np.max(np.abs(db)) < 0.1
    y = w.apply(np.ones(2000))
    assert y.shape == (2000,) and abs(y[-1]) < 0.05  # Wk blocks a constant


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: wheelvib.Weighting("wz", 1000.0), "not one of"),
        (lambda: wheelvib.Weighting("wk", -5.0), "rate"),
        (lambda: wheelvib.simulate(t_s=[0.0, 0.001, 0.002], front_m=[0, float("nan"), 0],
                                   rear_m=[0, 0, 0]), r"front_m: row 2 \(index 1\)"),
        (lambda: wheelvib.simulate(t_s=[0.0, 0.001, 0.0025], front_m=[0, 0, 0], rear_m=[0, 0, 0]),
         "uniform grid"),
        (lambda: wheelvib.simulate(seat_record(), drive="seat", window_s=-1.0), "window"),
        (lambda: wheelvib.simulate(seat_record(), drive="knee"), "knee"),
        (lambda: wheelvib.simulate(seat_record()), "drive"),
        (lambda: wheelvib.simulate(seat_record(), drive="seat", tables=["respons"]), "respons"),
        (lambda: wheelvib.simulate({"t_s": [0.0, 1.0], "bogus": [1.0, 2.0]}), "bogus"),
        (lambda: wheelvib.Model("no/such/params.toml"), "no/such/params.toml"),
        (lambda: wheelvib.simulate(t_s=[0.0, 0.002, 0.001], front_m=[0, 0, 0], rear_m=[0, 0, 0]),
         r"t_s: row 3 \(index 2\).*does not follow"),
        (lambda: wheelvib.simulate(t_s=[0.0, 0.001, 0.002], front_m=[0, 0], rear_m=[0, 0, 0]),
         "front_m has 2 values, t_s has 3"),
        (lambda: wheelvib.Solver(windw_s=1.0), "windw_s"),
    ],
)
def test_bad_input_raises_value_error_naming_it(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_bad_metrics_settings_name_the_key(tmp_path):
    bad = tmp_path / "metrics.toml"
    bad.write_text("[occupant]\nsex = \"male\"\nage_years = -3\nyears = 10\n")
    with pytest.raises(ValueError, match="age_years"):
        wheelvib.simulate(seat_record(), drive="seat", metrics=bad)
