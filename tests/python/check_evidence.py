#!/usr/bin/env python3
"""Check the evidence windows of a daf results MCAP with the reference Python MCAP reader.

Usage: check_evidence.py FILE

Every event on ``/bridge/{id}/daf/events`` has exactly one message on
``/bridge/{id}/daf/evidence`` (schema ``daf.Evidence``, docs/interfaces.md section 4) with its
``event_id``, ``peak_time_ns`` and ``baseline_ue``, logged at the peak; its strain and
acceleration series are uniform grids (``rate_hz = 1e9 / period_ns``) that lie inside the
event's span, the strain one covering the peak instant. Prints ``OK ...`` or ``FAIL`` with the problems; exit 1 on failure.
"""

import json
import sys

from mcap.reader import make_reader


def main():
    path = sys.argv[1]
    events, evidence, problems = {}, {}, []
    schema_names = set()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            v = json.loads(message.data)
            if channel.topic.endswith("/daf/events"):
                events[v["event_id"]] = v
            elif channel.topic.endswith("/daf/evidence"):
                schema_names.add(schema.name)
                if message.log_time != v["peak_time_ns"]:
                    problems.append(f"evidence {v['event_id']}: log_time is not the peak")
                if v["event_id"] in evidence:
                    problems.append(f"evidence {v['event_id']} twice")
                evidence[v["event_id"]] = v
    if schema_names != {"daf.Evidence"}:
        problems.append(f"evidence schema names {sorted(schema_names)}")
    if not events:
        problems.append("no events")
    if sorted(events) != sorted(evidence):
        problems.append(f"events {sorted(events)} vs evidence {sorted(evidence)}")
    samples = 0
    for i, w in evidence.items():
        e = events.get(i)
        if e is None:
            continue
        for k in ("peak_time_ns", "baseline_ue", "bridge"):
            if w[k] != e[k]:
                problems.append(f"evidence {i}: {k} {w[k]} != the event's {e[k]}")
        for name in ("strain", "accel"):
            s = w[name]
            n = len(s["samples"])
            samples += n
            if n == 0:
                problems.append(f"evidence {i}: no {name} samples")
                continue
            if abs(s["rate_hz"] - 1e9 / s["period_ns"]) > 1e-9 * s["rate_hz"]:
                problems.append(f"evidence {i}: {name} rate_hz {s['rate_hz']} vs period {s['period_ns']}")
            end = s["t0_ns"] + (n - 1) * s["period_ns"]
            if s["t0_ns"] < e["start_time_ns"] or end > e["end_time_ns"]:
                problems.append(f"evidence {i}: {name} [{s['t0_ns']}, {end}] outside the event")
        s = w["strain"]
        if s["samples"]:
            end = s["t0_ns"] + (len(s["samples"]) - 1) * s["period_ns"]
            if not s["t0_ns"] <= e["peak_time_ns"] <= end:
                problems.append(f"evidence {i}: the peak is outside the strain samples")
    if problems:
        print("FAIL " + path)
        for p in problems[:20]:
            print("  " + p)
        return 1
    print(f"OK {path}: {len(evidence)} evidence windows, {samples} samples, every event has one")
    return 0


if __name__ == "__main__":
    sys.exit(main())
