#!/usr/bin/env python3
"""A Zenoh subscriber of a daf agent's events that can be killed at any moment.

Usage: subscribe_events.py --endpoint tcp/127.0.0.1:PORT --bridge ID --out FILE
                           [--timeout 120] [--mode client|peer]

Opens a Zenoh session (client mode by default, multicast scouting off) to ENDPOINT,
subscribes to ``bridge/{ID}/daf/events`` with a callback that appends every received event to
FILE as one JSON line, flushed and fsync'd at once (so what a ``kill -9`` leaves in FILE is
exactly what was received), writes ``{"ready": true}`` first once the subscriber is declared,
and runs until TIMEOUT s or a signal. Exit 0 at the timeout, 2 on connection errors.
"""

import argparse
import json
import os
import sys
import threading
import time

import zenoh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--endpoint", required=True)
    ap.add_argument("--bridge", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--mode", default="client", choices=["client", "peer"])
    a = ap.parse_args()
    conf = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": a.mode,
                "connect": {"endpoints": [a.endpoint]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    lock = threading.Lock()
    out = open(a.out, "a", encoding="utf-8")

    def line(obj):
        with lock:
            out.write(json.dumps(obj) + "\n")
            out.flush()
            os.fsync(out.fileno())

    def on_event(sample):
        try:
            line({"event": json.loads(sample.payload.to_string())})
        except Exception as e:  # a bad payload is recorded, never fatal
            line({"error": str(e)})

    try:
        session = zenoh.open(conf)
    except Exception as e:
        print(f"cannot open a session to {a.endpoint}: {e}", file=sys.stderr)
        return 2
    with session:
        session.declare_subscriber(f"bridge/{a.bridge}/daf/events", on_event)
        line({"ready": True})
        time.sleep(a.timeout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
