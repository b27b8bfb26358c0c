#!/usr/bin/env python3
"""The peer of `daf replay` in issue 18's replay figure: a NumPy script doing the same job on
the same MCAP file — every strain batch and acceleration batch decoded (Python `mcap`, JSON),
concatenated, the peak strain of each passage found (threshold 10 µε above a running
baseline, as the agent's default trigger), the acceleration interpolated at that instant,
and Eq. 8.6, 8.4 and 8.7 applied (DAF = M / (M − DLS)). It prints one JSON line per event
and the samples per second it reached. Without the agent's checks (rejections, alignment,
modal tracking, daf_best): a lower bound of what a script costs.

    target/venv-bench/bin/python3 scripts/bench/numpy_peer.py FILE.mcap

Needs `mcap` and `numpy` (`python3 -m venv target/venv-bench &&
target/venv-bench/bin/pip install mcap numpy`).
"""

import json
import sys
import time

import numpy as np
from mcap.reader import make_reader


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    parts = {"strain": ([], []), "accel": ([], [])}
    bridge = None
    with open(sys.argv[1], "rb") as f:
        r = make_reader(f)
        for m in r.iter_metadata():
            if m.name == "bridge":
                bridge = dict(m.metadata)
        for _schema, channel, message in r.iter_messages():
            kind = channel.topic.rsplit("/", 1)[-1]
            if kind not in parts or "/midspan/" not in channel.topic:
                continue
            b = json.loads(message.data)
            v = np.asarray(b["values"], dtype=np.float64)
            parts[kind][0].append(b["t0_ns"] + b["period_ns"] * np.arange(v.size, dtype=np.int64))
            parts[kind][1].append(v)
    if bridge is None:
        print("no bridge metadata", file=sys.stderr)
        return 1
    ei = float(bridge["ei_nm2"])
    c = float(bridge["gauge_c_m"])
    fn = float(bridge["fn_hz"])
    a, b = 1.81e7, -0.0171
    ts, s = (np.concatenate(x) for x in parts["strain"])
    ta, acc = (np.concatenate(x) for x in parts["accel"])
    order = np.argsort(ts, kind="stable")
    ts, s = ts[order], s[order]
    order = np.argsort(ta, kind="stable")
    ta, acc = ta[order], acc[order]
    n_samples = s.size + acc.size
    # Baseline: the running median of 2 s windows' minima (a drift-tolerant floor).
    period = np.median(np.diff(ts[:1000]))
    w = max(1, int(2e9 / period))
    nb = s.size // w
    floor = np.repeat(s[: nb * w].reshape(nb, w).min(axis=1), w)
    floor = np.concatenate([floor, np.full(s.size - floor.size, floor[-1] if floor.size else 0.0)])
    excess = s - floor
    above = excess > 10.0
    edges = np.flatnonzero(np.diff(above.astype(np.int8)))
    starts = edges[::2] + 1 if above.size and not above[0] else np.r_[0, edges[1::2] + 1]
    ends = edges[1::2] + 1 if above.size and not above[0] else edges[::2] + 1
    events = 0
    for i0, i1 in zip(starts, ends):
        k = i0 + int(np.argmax(excess[i0:i1]))
        t_peak = ts[k]
        acc_peak = float(np.interp(t_peak, ta, acc))
        m_total = ei * excess[k] * 1e-6 / c
        m_dyn = a * (acc_peak - b) / fn**2
        daf = m_total / (m_total - m_dyn) if m_total > m_dyn else None
        print(json.dumps({"peak_time_ns": int(t_peak), "strain_peak_ue": float(excess[k]),
                          "accel_at_peak_mps2": acc_peak, "total_moment_nm": m_total, "daf": daf}))
        events += 1
    wall = time.perf_counter() - t_start
    print(f"numpy peer: {events} events, {n_samples} samples in {wall:.2f} s: "
          f"{n_samples / wall / 1e6:.2f} M samples/s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
