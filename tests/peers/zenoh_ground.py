#!/usr/bin/env python3
"""An independent ground station for the tests: Eclipse Zenoh's own Python binding (PyPI
`eclipse-zenoh`), a peer that connects to a robot's link, subscribes to `stair/<robot>/**`, and
sends operator commands as queries.

Prints one JSON object per line on stdout:
  {"t": s, "key": k, "json": payload}       every status, events and link sample (others counted)
  {"t": s, "reply": k, "ok": b, "json": p}  the reply to a command or a query
  {"t": s, "no_reply": k}                   a query that got no reply within the timeout
  {"done": true, "counts": {suffix: n}, "bytes": {suffix: n}, "seconds": s}
                                            at the end: samples and payload bytes per key suffix
"""
import argparse
import collections
import json
import sys
import threading
import time

import zenoh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--credentials", help="file whose first line is user:password")
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--command", action="append", default=[],
                    help="NAME@SECONDS: query stair/<robot>/command/NAME at that time")
    ap.add_argument("--get", action="append", default=[],
                    help="SUFFIX@SECONDS: query stair/<robot>/SUFFIX at that time")
    ap.add_argument("--flood", help="N@SECONDS: at that time, N queries of an unknown command and "
                    "N of the status, as fast as they go, replies ignored")
    args = ap.parse_args()

    conf = {
        "mode": "peer",
        "connect": {"endpoints": [args.connect],
                    "retry": {"period_init_ms": 200, "period_max_ms": 1000, "period_increase_factor": 2}},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }
    if args.credentials:
        user, password = open(args.credentials).read().strip().split(":", 1)
        conf["transport"] = {"auth": {"usrpwd": {"user": user, "password": password}}}
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    start = time.monotonic()
    lock = threading.Lock()
    counts = collections.Counter()
    sizes = collections.Counter()
    base = f"stair/{args.robot}/"

    def emit(obj):
        with lock:
            print(json.dumps(obj), flush=True)

    def on_sample(sample):
        key = str(sample.key_expr)
        suffix = key[len(base):] if key.startswith(base) else key
        with lock:
            counts[suffix.split("/")[0]] += 1
            sizes[suffix.split("/")[0]] += len(sample.payload.to_bytes())
        if suffix in ("status", "events", "link"):
            emit({"t": time.monotonic() - start, "key": suffix,
                  "json": json.loads(sample.payload.to_bytes())})

    sub = session.declare_subscriber(base + "**", on_sample)

    if args.flood:
        n, at = args.flood.split("@")
        time.sleep(max(0.0, float(at) - (time.monotonic() - start)))
        for _ in range(int(n)):
            session.get(base + "command/jump", handler=lambda reply: None, timeout=1.0)
            session.get(base + "status", handler=lambda reply: None, timeout=1.0)
        emit({"t": time.monotonic() - start, "flooded": 2 * int(n)})

    plan = [(float(t), "command/" + name) for name, t in (c.split("@") for c in args.command)]
    plan += [(float(t), suffix) for suffix, t in (g.split("@") for g in args.get)]
    for at, suffix in sorted(plan):
        time.sleep(max(0.0, at - (time.monotonic() - start)))
        key = base + suffix
        got = False
        for reply in session.get(key, timeout=3.0):
            got = True
            if reply.ok is not None:
                emit({"t": time.monotonic() - start, "reply": suffix, "ok": True,
                      "json": json.loads(reply.ok.payload.to_bytes())})
            else:
                emit({"t": time.monotonic() - start, "reply": suffix, "ok": False,
                      "json": json.loads(reply.err.payload.to_bytes())})
        if not got:
            emit({"t": time.monotonic() - start, "no_reply": suffix})

    time.sleep(max(0.0, args.seconds - (time.monotonic() - start)))
    sub.undeclare()
    session.close()
    with lock:
        print(json.dumps({"done": True, "counts": counts, "bytes": sizes,
                          "seconds": time.monotonic() - start}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
