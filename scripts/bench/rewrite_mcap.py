#!/usr/bin/env python3
"""Rewrite a `daf` recording with the Python `mcap` library, as another tool would write it
(issue 18, item 3): strain and acceleration re-batched to N samples a message (JSON, the
schema of docs/interfaces.md), zstd, lz4 or no chunk compression, or no chunks at all; the
`bridge` metadata and every other channel copied as they are.

    target/venv/bin/python3 scripts/bench/rewrite_mcap.py IN.mcap OUT.mcap \
        [--batch 100] [--compression zstd|lz4|none] [--unchunked] [--samples-only]

Needs only `mcap` (tests/python/requirements.txt). Prints what it wrote.
"""

import argparse
import json
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--batch", type=int, default=100, help="samples per message")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument("--unchunked", action="store_true", help="no chunks (and no compression)")
    p.add_argument("--samples-only", action="store_true", help="only strain and acceleration")
    a = p.parse_args()
    if a.batch < 1:
        print("--batch must be >= 1", file=sys.stderr)
        return 2
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    with open(a.input, "rb") as f:
        reader = make_reader(f)
        metadata = list(reader.iter_metadata())
        msgs = list(reader.iter_messages())
    with open(a.output, "wb") as out:
        w = Writer(
            out,
            compression=CompressionType.NONE if a.unchunked else comp[a.compression],
            use_chunking=not a.unchunked,
        )
        w.start(profile="", library="scripts/bench/rewrite_mcap.py (python mcap)")
        for m in metadata:
            w.add_metadata(m.name, dict(m.metadata))
        schemas, channels = {}, {}
        # Samples of the sample channels, re-batched: topic -> (t0_ns, period_ns, values).
        pending = {}
        counts = {"messages": 0, "samples": 0}

        def channel_id(schema, channel):
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], dict(channel.metadata)
                )
            return channels[channel.id]

        def flush(cid, topic, t0, period, values):
            data = json.dumps({"t0_ns": t0, "period_ns": period, "values": values}).encode()
            w.add_message(cid, log_time=t0, data=data, publish_time=t0)
            counts["messages"] += 1
            counts["samples"] += len(values)

        for schema, channel, message in msgs:
            is_samples = channel.topic.endswith("/midspan/strain") or channel.topic.endswith("/midspan/accel")
            if not is_samples and a.samples_only:
                continue
            cid = channel_id(schema, channel)
            if not is_samples and a.samples_only:
                continue
            if not is_samples:
                w.add_message(cid, log_time=message.log_time, data=message.data, publish_time=message.publish_time)
                counts["messages"] += 1
                continue
            b = json.loads(message.data)
            t0, period, values = b["t0_ns"], b["period_ns"], b["values"]
            st = pending.get(cid)
            if st is not None and st[0] + st[1] * len(st[2]) != t0:
                flush(cid, channel.topic, *st)  # a gap: the batch before it ends there
                st = None
            if st is None:
                st = pending[cid] = [t0, period, []]
            for v in values:
                st[2].append(v)
                if len(st[2]) == a.batch:
                    flush(cid, channel.topic, st[0], st[1], st[2])
                    st[0], st[2] = st[0] + st[1] * a.batch, []
        for cid, st in pending.items():
            if st[2]:
                flush(cid, "", *st)
        w.finish()
    mode = "unchunked" if a.unchunked else f"{a.compression} chunks"
    print(f"wrote {a.output}: {counts['messages']} messages, {counts['samples']} samples, {mode}, {a.batch}-sample batches")
    return 0


if __name__ == "__main__":
    sys.exit(main())
