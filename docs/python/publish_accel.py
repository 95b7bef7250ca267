#!/usr/bin/env python3
"""Publish an accelerometer stream to wheelvib over Zenoh, as a phone or logger bridge would.

A phone app or a data logger delivers samples with jittered time stamps. wheelvib's live
input must be on a uniform grid, so the bridge:

1. takes the device's samples (`--input FILE`: a CSV with `t_s` and `<mass>_acc_g` or
   `<mass>_acc_m_s2` columns, e.g. datasets/field_seat_pad_class_c.csv; or, without
   --input, a simulated 400 Hz phone on a seat pad with ~5 % clock jitter);
2. resamples them onto a uniform grid at the median sampling period (rounded to 1 ns) by
   linear interpolation between the samples around each grid point: the same first-order
   hold the solver assumes, and what wheelvib's own file reader does at the same rate
   (docs/inputs.md). It does not go down in rate, so it needs no anti-aliasing filter. A
   step over 3 periods would be a gap: this bridge stops there (a real one would start a
   new grid after it; wheelvib reports the jump as `input_gap`);
3. publishes chunks of `--chunk-s` seconds as Arrow IPC record batches with the columns
   `t_s`, `<mass>_acc_g`... (Float64; g as the device reports them, gravity included:
   wheelvib multiplies by 9.80665 and removes the offset itself) on
   `wheelvib/<trial>/<chair>/excitation`, with blocking congestion control (nothing is
   dropped);
4. sends the end-of-stream marker (a batch with the same columns and zero rows) and waits
   until the subscriber confirms it with the liveliness token
   `wheelvib/<trial>/<chair>/ended` before closing the session.

    pip install eclipse-zenoh==1.10.2 pyarrow
    wheelvib run pipelines/live.toml --exit-on-eos          # a subscriber on tcp/127.0.0.1:7447
    python3 docs/python/publish_accel.py --input datasets/field_seat_pad_class_c.csv --trial t1
    python3 docs/python/publish_accel.py --dump DIR          # payloads as files, no Zenoh

See docs/wire-format.md for the format.
"""

import argparse
import csv
import json
import math
import os
import random
import sys
import time

import pyarrow as pa

ACC_SUFFIXES = ("_acc_g", "_acc_m_s2")
GAP_FACTOR = 3.0
SNAP_REL_TOL = 1e-6


def read_device_csv(path):
    """t_s and the acceleration columns of a recording, as the device wrote them."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = [h.strip() for h in next(rows)]
        if "t_s" not in header:
            raise SystemExit(f"{path}: no t_s column")
        acc = [i for i, h in enumerate(header) if h.endswith(ACC_SUFFIXES) and h != "t_s"]
        if not acc:
            raise SystemExit(f"{path}: no <mass>_acc_g or <mass>_acc_m_s2 column")
        ti = header.index("t_s")
        t, cols = [], [[] for _ in acc]
        for line, row in enumerate(rows, start=2):
            try:
                t.append(float(row[ti]))
                for c, i in zip(cols, acc):
                    c.append(float(row[i]))
            except (ValueError, IndexError) as e:
                raise SystemExit(f"{path}: line {line}: {e}")
    return t, {header[i]: c for i, c in zip(acc, cols)}


def simulated_phone(seconds=20.0, hz=400.0, seed=1):
    """A phone on a seat pad: 1 g plus a 2.5 Hz sway and 9 Hz vibration, jittered clock."""
    rng = random.Random(seed)
    t, seat = [], []
    for i in range(int(seconds * hz)):
        ti = i / hz + rng.uniform(0.0, 0.05 / hz)
        t.append(round(ti, 6))
        a = 0.08 * math.sin(2 * math.pi * 2.5 * ti) + 0.03 * math.sin(2 * math.pi * 9.0 * ti)
        seat.append(1.0 + a + rng.gauss(0.0, 0.002))
    return t, {"seat_acc_g": seat}


def uniform_grid(t, cols):
    """Resamples onto t[0] + k * h, h the median period rounded to 1 ns (linear, snapping a
    sample within 1e-6 of a period of its grid point). Stops at a gap over 3 periods."""
    periods = sorted(b - a for a, b in zip(t, t[1:]))
    if not periods or periods[0] <= 0:
        raise SystemExit("time stamps must be strictly increasing, at least two")
    h = round(periods[(len(periods) - 1) // 2] * 1e9) / 1e9
    tol = SNAP_REL_TOL * h
    names = list(cols)
    grid_t, grid = [], {n: [] for n in names}
    j, k = 0, 0
    while True:
        u = t[0] + k * h
        if u > t[-1] + tol:
            break
        while j + 1 < len(t) and t[j + 1] < u - tol:
            j += 1
        if j + 1 < len(t) and t[j + 1] - t[j] > GAP_FACTOR * h:
            print(f"gap after t = {t[j]} s: stopping there", file=sys.stderr)
            break
        for n in names:
            v = cols[n]
            if u - t[j] <= tol or j + 1 == len(t):
                x = v[j]
            elif t[j + 1] - u <= tol:
                x = v[j + 1]
            else:
                w = (u - t[j]) / (t[j + 1] - t[j])
                x = v[j] + (v[j + 1] - v[j]) * w
            grid[n].append(x)
        grid_t.append(u)
        k += 1
    return h, grid_t, grid


def batch(t, grid, lo, hi):
    names = ["t_s"] + list(grid)
    arrays = [pa.array(t[lo:hi], pa.float64())] + [pa.array(grid[n][lo:hi], pa.float64()) for n in grid]
    return pa.RecordBatch.from_arrays(arrays, names=names)


def ipc_bytes(b: pa.RecordBatch) -> bytes:
    """One Arrow IPC stream holding exactly one record batch (what wheelvib expects)."""
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, b.schema) as writer:
        writer.write_batch(b)
    return sink.getvalue().to_pybytes()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--input", metavar="FILE", help="device CSV (t_s, <mass>_acc_g...) [default: a simulated phone]")
    p.add_argument("--trial", default="py")
    p.add_argument("--chair", default="0")
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint (repeatable)")
    p.add_argument("--chunk-s", type=float, default=0.1, help="seconds of data per published batch")
    p.add_argument("--wait-s", type=float, default=30.0, help="wait this long for a subscriber and its confirmation")
    p.add_argument("--dump", metavar="DIR", help="write every payload to DIR/NNNNN.arrow (the last is the end marker) and exit")
    args = p.parse_args()

    t, cols = read_device_csv(args.input) if args.input else simulated_phone()
    h, grid_t, grid = uniform_grid(t, cols)
    rows = max(2, round(args.chunk_s / h))
    payloads = [ipc_bytes(batch(grid_t, grid, lo, lo + rows)) for lo in range(0, len(grid_t), rows)]
    payloads.append(ipc_bytes(batch(grid_t, grid, 0, 0)))  # end of stream: zero rows
    print(
        f"{len(t)} device samples -> {len(grid_t)} on a {1 / h:.3f} Hz grid "
        f"({', '.join(cols)}), {len(payloads) - 1} chunks",
        file=sys.stderr,
    )
    if args.dump:
        os.makedirs(args.dump, exist_ok=True)
        for i, payload in enumerate(payloads):
            with open(os.path.join(args.dump, f"{i:05d}.arrow"), "wb") as f:
                f.write(payload)
        return 0

    import zenoh  # only needed when publishing

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps(args.connect or ["tcp/127.0.0.1:7447"]))
    key = f"wheelvib/{args.trial}/{args.chair}/excitation"
    ended = f"wheelvib/{args.trial}/{args.chair}/ended"
    with zenoh.open(conf) as session:
        # The subscriber's end-of-stream confirmation (history: one declared before we look).
        confirm = session.liveliness().declare_subscriber(ended, history=True)
        pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + args.wait_s
        while not pub.matching_status.matching:
            if time.monotonic() > deadline:
                print(f"no subscriber on {key} within {args.wait_s} s", file=sys.stderr)
                return 1
            time.sleep(0.01)
        for payload in payloads:
            pub.put(payload)
        deadline = time.monotonic() + args.wait_s
        while True:
            sample = confirm.try_recv()
            if sample is not None and sample.kind == zenoh.SampleKind.PUT:
                break
            if time.monotonic() > deadline:
                print(f"no confirmation on {ended}: data may not all have arrived", file=sys.stderr)
                return 1
            time.sleep(0.01)
    print(f"published {len(grid_t)} samples on {key}, end of stream confirmed", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
