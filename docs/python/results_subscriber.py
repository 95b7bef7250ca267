#!/usr/bin/env python3
"""Record wheelvib's published results in Python, recovering what a dropped link missed
(eclipse-zenoh + pyarrow).

Subscribes to `<prefix>/response` (Arrow IPC, docs/wire-format.md), as published by
`wheelvib run` with `[sinks] zenoh_results = true`, and writes each stream's rows to
`<out>/<trial>_<chair>.parquet` once its zero-row end-of-stream batch arrives.

A solver node's results publishers number their chunks, send a heartbeat every second and
keep their recent chunks in a cache (`[sinks] zenoh_results_cache_s`, default 300 s). This
subscriber is zenoh.ext's AdvancedSubscriber with recovery on: chunks missed while the link
was down are fetched from that cache and handed on in order. What the cache no longer held
is reported by zenoh.ext's miss listener: it is printed, counted per stream, and makes the
exit status 1. Nothing is silently missing. (zenoh.ext asks a cache once per hole; on a
heavily loaded network `wheelvib record`, which keeps asking for the recovery window, is
the more patient recorder: docs/live-streams.md.)

    pip install eclipse-zenoh==1.10.2 pyarrow
    python3 docs/python/results_subscriber.py --connect tcp/127.0.0.1:7447 --out results --exit-on-eos
"""

import argparse
import json
import os
import queue
import sys

import pyarrow as pa
import pyarrow.parquet as pq


def decode(payload: bytes) -> pa.Table:
    """One Arrow IPC stream (one record batch) into a table."""
    return pa.ipc.open_stream(pa.BufferReader(payload)).read_all()


def publisher_of(sample) -> str:
    """The publisher a sample came from (its source id), or "" when it does not say."""
    info = getattr(sample, "source_info", None)
    return str(info.source_id) if info is not None else ""


def stream_of(key: str):
    """(trial, chair) of a key `wheelvib/<trial>/<chair>/response`."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != "wheelvib" or parts[3] != "response":
        return None
    return parts[1], parts[2]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint (repeatable)")
    p.add_argument("--mode", default="client", help="Zenoh mode: client (through a router) or peer")
    p.add_argument("--prefix", default="wheelvib/*/*", help="key prefix of the streams")
    p.add_argument("--out", required=True, help="folder for <trial>_<chair>.parquet")
    p.add_argument("--exit-on-eos", action="store_true", help="exit once every stream seen has ended")
    p.add_argument("--ready-file", help="write this file once subscribed (for scripts and tests)")
    args = p.parse_args()

    import zenoh
    import zenoh.ext

    os.makedirs(args.out, exist_ok=True)
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(args.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps(args.connect or ["tcp/127.0.0.1:7447"]))
    events: "queue.Queue" = queue.Queue()
    with zenoh.open(conf) as session:
        sub = zenoh.ext.declare_advanced_subscriber(
            session,
            f"{args.prefix}/response",
            lambda s: events.put(("sample", str(s.key_expr), (publisher_of(s), s.payload.to_bytes()))),
            recovery=zenoh.ext.RecoveryConfig(heartbeat=True),
            subscriber_detection=True,
        )
        misses = sub.sample_miss_listener(lambda m: events.put(("miss", str(m.source), m.nb)))
        if args.ready_file:
            with open(args.ready_file, "w") as f:
                f.write("ready\n")
        print(f"ready: recording {args.prefix}/response", file=sys.stderr)

        tables: dict = {}
        ended: set = set()
        # Each written stream's confirmation to the solver node, which keeps the stream's
        # caches until it sees one (docs/wire-format.md, "Results end confirmation").
        confirmations = []
        lost: dict = {}
        streams_of: dict = {}
        while True:
            if args.exit_on_eos and tables and set(tables) <= ended:
                break
            kind, key, value = events.get()
            if kind == "miss":
                # The miss names the publisher: the stream it publishes.
                stream = streams_of.get(key)
                name = f"{stream[0]}/{stream[1]}" if stream else f"publisher {key}"
                lost[name] = lost.get(name, 0) + value
                print(f"LOST: {value} result chunk(s) of {name} (publisher {key}): its cache no longer held them", file=sys.stderr)
                continue
            stream = stream_of(key)
            if stream is None or stream in ended:
                continue
            publisher, payload = value
            if publisher:
                streams_of[publisher] = stream
            table = decode(payload)
            if table.num_rows == 0:
                ended.add(stream)
                parts = tables.get(stream, [])
                whole = pa.concat_tables(parts) if parts else table
                path = os.path.join(args.out, f"{stream[0]}_{stream[1]}.parquet")
                tmp = path + ".inprogress"
                pq.write_table(whole, tmp)
                os.replace(tmp, path)
                print(f"stream {stream[0]}/{stream[1]}: {whole.num_rows} rows in {path}", file=sys.stderr)
                confirmations.append(
                    session.liveliness().declare_token(f"wheelvib/{stream[0]}/{stream[1]}/recorded")
                )
                continue
            tables.setdefault(stream, []).append(table)
        misses.undeclare()
        sub.undeclare()
        for token in confirmations:
            token.undeclare()
    for name, n in lost.items():
        print(f"incomplete: {name} lost {n} result chunk(s)", file=sys.stderr)
    return 1 if lost else 0


if __name__ == "__main__":
    sys.exit(main())
