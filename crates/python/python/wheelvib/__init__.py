"""wheelvib: the wheelchair-occupant vibration model and ISO 2631 metrics, in Python.

The numbers come from the same Rust crates as the ``wheelvib`` command line, so a result
here is the result ``wheelvib simulate`` gives for the same samples and settings.

- :class:`Model`: the 11-mass model, its modes and transmissibility;
- :class:`Weighting`, :class:`ExposureMeter`: the ISO 2631-1 weightings and the streaming
  meter of a_w, MTVV, VDV, crest factor and A(8);
- :func:`simulate`: a recording held in arrays or a polars DataFrame through the model,
  returning the ``response``, ``windows``, ``exposure``, ``alarms`` (and ``spectra``)
  tables as polars DataFrames;
- :class:`Solver`: the streaming stage, for a live loop of one's own;
- :func:`simulate_files`: recordings on disk into the hive layout ``simulate`` writes;
  :mod:`wheelvib.dask` runs them on a Dask cluster.

Bad input raises ``ValueError`` with the command line's message (file, row, column, key,
value); the GIL is released while anything is solved.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import polars as pl

from . import _wheelvib
from ._wheelvib import ExposureMeter, Model, Solver as _Solver, Weighting

__version__ = _wheelvib.__version__

__all__ = [
    "ArchiveError",
    "ExposureMeter",
    "Model",
    "STANDARD_GRAVITY_M_S2",
    "Solver",
    "TABLES",
    "Weighting",
    "read_manifest",
    "read_tables",
    "simulate",
    "simulate_files",
]

#: Standard gravity (m/s²): the factor of ``<mass>_acc_g`` columns.
STANDARD_GRAVITY_M_S2 = 9.80665

#: The tables ``simulate`` writes, in order.
TABLES = ("response", "windows", "exposure", "alarms", "spectra")

_ROAD_COLUMNS = ("front_m", "rear_m", "road_m", "speed_m_s")


def _f64(name: str, values: Any) -> np.ndarray:
    """A contiguous float64 view of ``values`` (no copy when it already is one)."""
    if isinstance(values, pl.Series):
        if values.null_count():
            row = int(values.is_null().arg_max()) + 1
            raise ValueError(f"{name}: row {row} is empty (null): every sample needs a value")
        values = values.cast(pl.Float64).to_numpy()
    try:
        arr = np.ascontiguousarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: not numbers ({e})") from None
    if arr.ndim != 1:
        raise ValueError(f"{name}: a column is one-dimensional, this has shape {arr.shape}")
    return arr


def _columns(data: Any, t_s: Any, road: Mapping[str, Any], accelerations: Mapping[str, Any] | None):
    """``t_s`` and the canonical excitation columns from a DataFrame or from arrays."""
    cols: dict[str, Any] = {}
    if data is not None:
        if isinstance(data, Mapping):
            frame = dict(data)
        elif isinstance(data, pl.DataFrame):
            frame = {c: data.get_column(c) for c in data.columns}
        elif hasattr(data, "columns") and hasattr(data, "__getitem__"):  # pandas and friends
            frame = {str(c): np.asarray(data[c]) for c in data.columns}
        else:
            raise ValueError(
                "data: a polars DataFrame or a mapping of column name to array "
                f"(got {type(data).__name__})"
            )
        if "t_s" not in frame:
            raise ValueError(f"data: no t_s column (columns: {list(frame)})")
        t_s = frame.pop("t_s")
        for name, values in frame.items():
            if name in _ROAD_COLUMNS or name.endswith("_acc_m_s2"):
                cols[name] = values
            elif name.endswith("_acc_g"):
                cols[name[: -len("_acc_g")] + "_acc_m_s2"] = (
                    _f64(name, values) * STANDARD_GRAVITY_M_S2
                )
            else:
                raise ValueError(
                    f"data: column {name!r} is neither a road column ({', '.join(_ROAD_COLUMNS)}) "
                    "nor an acceleration (<mass>_acc_m_s2 or <mass>_acc_g)"
                )
    for name, values in road.items():
        if values is not None:
            cols[name] = values
    for mass, values in (accelerations or {}).items():
        cols[f"{mass}_acc_m_s2"] = values
    if t_s is None:
        raise ValueError("t_s: the sample times (s) are needed")
    return _f64("t_s", t_s), [(n, _f64(n, v)) for n, v in cols.items()]


def read_tables(out_dir: str | os.PathLike, trial: str, chair: str) -> dict[str, pl.DataFrame]:
    """The tables of one stream under ``out_dir`` (the hive layout ``simulate`` writes:
    ``<table>/trial=<trial>/chair=<chair>/part-*.parquet``), as polars DataFrames."""
    out: dict[str, pl.DataFrame] = {}
    for table in TABLES:
        d = Path(out_dir) / table / f"trial={trial}" / f"chair={chair}"
        parts = sorted(d.glob("part-*.parquet"))
        if parts:
            out[table] = pl.read_parquet(parts)
    return out


def simulate(
    data: Any = None,
    *,
    t_s: Any = None,
    front_m: Any = None,
    rear_m: Any = None,
    road_m: Any = None,
    speed_m_s: Any = None,
    accelerations: Mapping[str, Any] | None = None,
    drive: str | None = None,
    model: Model | None = None,
    params: str | os.PathLike | None = None,
    window_s: float = 1.0,
    at_rest: bool = False,
    locations: Sequence[str] = ("seat", "head", "pelvis"),
    alarm_locations: Sequence[str] = ("seat",),
    alarms: str | os.PathLike | None = None,
    metrics: str | os.PathLike | None = None,
    rest_s: tuple[float, float] | None = None,
    tables: Sequence[str] | None = None,
    trial: str = "python",
    chair: str = "0",
) -> dict[str, pl.DataFrame]:
    """Solves one recording held in memory, as ``wheelvib simulate`` solves a file.

    The recording is either ``data`` (a polars DataFrame, or a mapping of column to array,
    with ``t_s`` and the columns of a recording file: ``front_m``/``rear_m``, ``road_m``
    (+ ``speed_m_s``), or ``<mass>_acc_m_s2`` / ``<mass>_acc_g`` per measured mass), or the
    same as keyword arrays (``t_s=``, ``front_m=``, …, ``accelerations={"seat": a}`` in
    m/s²). Times must be uniform; values finite.

    Accelerations drive the model at ``drive`` (a mass, e.g. ``"seat"``); their offsets
    (gravity, bias) are the record mean, or the mean over ``rest_s=(start, end)``.

    The model is ``model`` (a :class:`Model`, e.g. ``Model().with_cushion("soft_foam")``)
    or the parameter file ``params``; the paper's by default. The other settings are those of
    ``wheelvib simulate``:
    ``window_s``, ``at_rest``, ``locations``, ``alarm_locations``, ``alarms`` (an alarm
    file), ``metrics`` (a metrics file: ``[exposure]`` axes, ``[occupant]``), ``tables``.

    Returns a dict of polars DataFrames, one per table written (``response``, ``windows``,
    ``exposure``, ``alarms``, ``spectra``), with the columns of docs/outputs.md.
    Bad input raises ``ValueError`` naming the column and row, or the setting.
    """
    t, cols = _columns(
        data,
        t_s,
        {"front_m": front_m, "rear_m": rear_m, "road_m": road_m, "speed_m_s": speed_m_s},
        accelerations,
    )
    with tempfile.TemporaryDirectory(prefix="wheelvib-") as tmp:
        _wheelvib.simulate_arrays(
            t,
            cols,
            trial,
            chair,
            model,
            **_settings(
                {
                    "drive": drive,
                    "params": params,
                    "window_s": window_s,
                    "at_rest": at_rest,
                    "locations": locations,
                    "alarm_locations": alarm_locations,
                    "alarms": alarms,
                    "metrics": metrics,
                    "rest_s": rest_s,
                    "tables": tables,
                },
                out_dir=tmp,
            ),
        )
        return read_tables(tmp, trial, chair)


class Solver:
    """The streaming stage of a live pipeline, for a loop of one's own.

    ``Solver(model=None, *, drive=None, offsets=None, rest_s=None, window_s=1.0, …)``
    takes the settings of :func:`simulate`. Push chunks in time order with
    :meth:`push` (a DataFrame or a mapping with ``t_s`` and the recording's columns, or
    ``t_s=`` and keyword arrays); each call returns what the stage emitted:
    ``response`` (a polars DataFrame), ``windows`` and ``alarms`` (lists of dicts).
    :meth:`finish` ends the stream and adds the ``exposure`` rows.

    An acceleration stream's offsets are its record mean unless ``offsets={"seat": 9.81}``
    (m/s²) or ``rest_s=(a, b)`` say otherwise; with the record mean nothing is solved
    before :meth:`finish`.
    """

    def __init__(self, model: Model | None = None, *, offsets: Mapping[str, float] | None = None,
                 params: str | os.PathLike | None = None, **settings: Any) -> None:
        self._solver = _Solver(
            model,
            None if offsets is None else [(str(k), float(v)) for k, v in offsets.items()],
            **_settings({"params": params, **settings}),
        )

    @property
    def columns(self) -> list[str]:
        """The response columns, in order."""
        return self._solver.columns

    @property
    def samples(self) -> int:
        """Samples solved so far."""
        return self._solver.samples

    def _result(self, raw: dict) -> dict[str, Any]:
        raw["response"] = pl.DataFrame(raw["response"])
        return raw

    def push(self, data: Any = None, *, t_s: Any = None, accelerations: Mapping[str, Any] | None = None,
             **road: Any) -> dict[str, Any]:
        """Pushes the next chunk; returns the stage's outputs for it."""
        t, cols = _columns(data, t_s, road, accelerations)
        return self._result(self._solver.push(t, cols))

    def finish(self) -> dict[str, Any]:
        """Ends the stream: the last outputs, with the ``exposure`` rows."""
        return self._result(self._solver.finish())


class ArchiveError(RuntimeError):
    """Some recordings of an archive failed; the others' outputs are complete.

    ``report`` is the per-recording report (a polars DataFrame), ``failed`` its failed rows.
    """

    def __init__(self, message: str, report: pl.DataFrame) -> None:
        super().__init__(message)
        self.report = report
        self.failed = report.filter(pl.col("status") == "FAILED")


def read_manifest(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The recordings a manifest CSV (``file,trial,chair[,start_utc][,map]``) names, checked
    as ``wheelvib simulate --manifest`` checks them."""
    return _wheelvib.read_manifest(os.fspath(path))


_REPORT_SCHEMA = {
    "status": pl.Utf8,
    "trial": pl.Utf8,
    "chair": pl.Utf8,
    "file": pl.Utf8,
    "samples": pl.Int64,
    "windows": pl.Int64,
    "alarms": pl.Int64,
    "seconds": pl.Float64,
    "reason": pl.Utf8,
    "error": pl.Utf8,
    "start_utc": pl.Utf8,
    "map": pl.Utf8,
}


def _report(rows: list[dict[str, Any]]) -> pl.DataFrame:
    clean = [
        {k: (str(v) if k in ("file", "map") and v is not None else v) for k, v in r.items()
         if k in _REPORT_SCHEMA}
        for r in rows
    ]
    return pl.DataFrame(clean, schema=_REPORT_SCHEMA)


def _settings(settings: Mapping[str, Any], out_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """Keyword settings as the compiled module takes them: paths as strings, sequences as
    lists, and ``out_dir`` when given."""
    s = dict(settings)
    for key in ("params", "alarms", "metrics", "map"):
        if s.get(key) is not None:
            s[key] = os.fspath(s[key])
    if "locations" in s:
        s["locations"] = list(s["locations"])
    if "alarm_locations" in s:
        s["alarm_locations"] = list(s["alarm_locations"])
    if s.get("tables") is not None:
        s["tables"] = list(s["tables"])
    if out_dir is not None:
        s["out_dir"] = os.fspath(out_dir)
    return s


def _one(rec: Mapping[str, Any], settings: Mapping[str, Any]) -> dict[str, Any]:
    """One recording of an archive (a manifest row) with settings from :func:`_settings`:
    its report. What a Dask task runs."""
    return _wheelvib.simulate_recording(
        os.fspath(rec["file"]),
        rec["trial"],
        rec["chair"],
        rec.get("start_utc"),
        None if rec.get("map") is None else os.fspath(rec["map"]),
        **settings,
    )


def _recordings(manifest: Any) -> list[dict[str, Any]]:
    if isinstance(manifest, (str, os.PathLike)):
        return read_manifest(manifest)
    return [dict(r) for r in manifest]


def _summarize(report: pl.DataFrame, raise_on_failure: bool) -> pl.DataFrame:
    failed = report.filter(pl.col("status") == "FAILED")
    if raise_on_failure and failed.height:
        causes = "; ".join(f"{f}: {e}" for f, e in zip(failed["file"], failed["error"]))
        raise ArchiveError(
            f"{failed.height} of {report.height} recording(s) failed: {causes}; "
            "the other outputs are complete",
            report,
        )
    return report


def simulate_files(
    manifest: Any,
    out_dir: str | os.PathLike,
    *,
    raise_on_failure: bool = True,
    **settings: Any,
) -> pl.DataFrame:
    """Runs the recordings of ``manifest`` one after another into ``out_dir``, as
    ``wheelvib simulate --manifest MANIFEST --out OUT_DIR`` does: the same hive layout, a
    recording whose outputs are complete and current is skipped (``force=True`` runs it),
    one that fails leaves nothing and does not stop the others.

    ``manifest`` is a manifest CSV's path or a list of dicts with ``file``, ``trial``,
    ``chair`` (and ``start_utc``, ``map``). The settings are :func:`simulate`'s plus
    ``drive``, ``resample_hz``, ``map`` and ``force``.

    Returns the report (one row per recording: ``status`` ``done``/``up to date``/
    ``FAILED``, counts, seconds, ``error``). With failures it raises :class:`ArchiveError`
    (carrying the report) unless ``raise_on_failure=False``.
    """
    s = _settings(settings, out_dir)
    rows = [_one(r, s) for r in _recordings(manifest)]
    return _summarize(_report(rows), raise_on_failure)
