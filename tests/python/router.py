#!/usr/bin/env python3
"""A Zenoh router from the independent Python client (eclipse-zenoh), for restart tests.

Usage: router.py --listen tcp/127.0.0.1:PORT [--timeout 300]

Opens a session in router mode listening on the endpoint (multicast scouting off), prints
``router up`` once it listens, and runs until TIMEOUT s or a signal.
"""

import argparse
import json
import sys
import time

import zenoh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--timeout", type=float, default=300.0)
    a = ap.parse_args()
    conf = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "router",
                "listen": {"endpoints": [a.listen]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    with zenoh.open(conf):
        print("router up", flush=True)
        time.sleep(a.timeout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
