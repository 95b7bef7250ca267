"""Archives on a Dask cluster: one task per recording.

Each task runs one recording exactly as ``wheelvib simulate`` runs each recording of an
archive (:func:`wheelvib.simulate_files`): the same hive layout under ``out_dir``, the
same rule that skips a recording whose outputs are complete and current, nothing left of
one that fails. Every worker must see the recordings and ``out_dir`` at the same paths (a
shared file system); the scheduler only moves the small per-recording reports.

>>> from dask.distributed import Client
>>> client = Client("tcp://scheduler:8786")           # or LocalCluster() for one machine
>>> report = simulate_archive("trial/manifest.csv", "/shared/out", client, drive="seat")
"""

from __future__ import annotations

import os
from typing import Any

import polars as pl

from . import _one, _recordings, _report, _settings, _summarize, _wheelvib

__all__ = ["simulate_archive"]


def simulate_archive(
    manifest: Any,
    out_dir: str | os.PathLike,
    client: Any,
    *,
    raise_on_failure: bool = True,
    **settings: Any,
) -> pl.DataFrame:
    """Runs every recording of ``manifest`` as its own task on the ``dask.distributed``
    ``client``, into ``out_dir``; returns the report, in manifest order.

    ``manifest`` is a manifest CSV's path (``file,trial,chair[,start_utc][,map]``, checked
    as ``wheelvib simulate --manifest`` checks it) or a list of dicts with those keys. The
    settings are :func:`wheelvib.simulate_files`'s (``drive``, ``params``, ``window_s``,
    ``tables``, ``force``, …); a bad one raises ``ValueError`` before any task is sent.

    The report has one row per recording (``status`` ``done``/``up to date``/``FAILED``,
    counts, seconds, ``error``). With failures it raises
    :class:`wheelvib.ArchiveError` (carrying the report) unless ``raise_on_failure=False``;
    the other recordings' outputs are complete either way.
    """
    recs = _recordings(manifest)
    s = _settings(settings, out_dir)
    # The shared settings are checked here, once: a bad model, drive or table name fails
    # before any task is sent.
    _wheelvib.check_settings(**s)
    futures = [
        client.submit(_one, rec, s, key=f"wheelvib-{rec['trial']}-{rec['chair']}-{i}", pure=False)
        for i, rec in enumerate(recs)
    ]
    rows = client.gather(futures)
    return _summarize(_report(rows), raise_on_failure)
