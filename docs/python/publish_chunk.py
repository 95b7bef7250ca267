#!/usr/bin/env python3
"""Publish one road-excitation chunk to wheelvib over Zenoh (eclipse-zenoh + pyarrow).

Builds a 100-row excitation record batch (a 5 mm, 2 Hz sine on both tyres at 1 kHz),
serialises it as an Arrow IPC stream and puts it on `wheelvib/<trial>/<chair>/excitation`;
with --eos it then sends the zero-row end-of-stream batch.

    pip install eclipse-zenoh==1.10.2 pyarrow
    python3 docs/python/publish_chunk.py --connect tcp/127.0.0.1:7447 --trial py --chair 0 --eos
    python3 docs/python/publish_chunk.py --dump chunk.arrow   # bytes only, no Zenoh needed

See docs/wire-format.md for the format.
"""

import argparse
import json
import math
import sys

import pyarrow as pa


def excitation_batch(t0_s: float = 0.0, rows: int = 100, dt_s: float = 1e-3) -> pa.RecordBatch:
    t_s = [t0_s + i * dt_s for i in range(rows)]
    y = [0.005 * math.sin(2 * math.pi * 2.0 * t) for t in t_s]
    return pa.RecordBatch.from_arrays(
        [pa.array(t_s, pa.float64()), pa.array(y, pa.float64()), pa.array(y, pa.float64())],
        names=["t_s", "front_m", "rear_m"],
    )


def ipc_bytes(batch: pa.RecordBatch) -> bytes:
    """One Arrow IPC stream holding exactly one record batch (what wheelvib expects)."""
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, batch.schema) as writer:
        writer.write_batch(batch)
    return sink.getvalue().to_pybytes()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trial", default="py")
    p.add_argument("--chair", default="0")
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint (repeatable)")
    p.add_argument("--eos", action="store_true", help="also send the zero-row end-of-stream batch")
    p.add_argument("--dump", metavar="FILE", help="write the chunk's IPC bytes to FILE and exit")
    args = p.parse_args()

    batch = excitation_batch()
    payload = ipc_bytes(batch)
    if args.dump:
        with open(args.dump, "wb") as f:
            f.write(payload)
        return 0

    import zenoh  # only needed when publishing

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps(args.connect or ["tcp/127.0.0.1:7447"]))
    key = f"wheelvib/{args.trial}/{args.chair}/excitation"
    with zenoh.open(conf) as session:
        pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)
        if args.eos:
            pub.put(ipc_bytes(batch.slice(0, 0)))
    print(f"published {batch.num_rows} rows on {key}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
