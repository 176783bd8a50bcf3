#!/usr/bin/env python3
"""An independent Foxglove WebSocket client: what a laptop running Foxglove does, without it.

Connects with the `foxglove.sdk.v1` subprotocol, reads the server's channel advertisements,
subscribes to the topics asked for and decodes every message it receives: protobuf messages
with the FileDescriptorSet the server advertised (Google's protobuf runtime, no generated code),
JSON messages as JSON. Prints one JSON line per message:

    {"topic": ..., "schema": ..., "log_time": ns, "message": {...}}

after a line `{"subscribed": [topics]}` each time it subscribes (a test starts publishing after it).
and exits 0 once it has `--count` messages of every topic, 3 if the time runs out first.

`--stall` subscribes to every channel and then reads nothing (a client on a dead link);
`--flood N` sends N subscribe requests (repeats and unknown channels) before its own.
`--malformed N` first sends N malformed client messages (text that is not JSON, JSON with an
unknown op, a subscription to a channel that does not exist, a binary frame of garbage), to show
the server refuses them and keeps serving.
"""

import argparse
import asyncio
import base64
import json
import os
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01


def protobuf_class(schema_name, schema_b64):
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    # A file can be added only after the files it imports.
    while pending:
        added = [f for f in pending if all(pool_has(pool, d) for d in f.dependency)]
        if not added:
            raise ValueError(f"unresolvable imports in the schema of {schema_name}")
        for f in added:
            pool.Add(f)
            pending.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def pool_has(pool, name):
    try:
        pool.FindFileByName(name)
        return True
    except KeyError:
        return False


async def malformed(ws, n):
    bad = [
        "this is not json",
        json.dumps({"op": "noSuchOperation"}),
        json.dumps({"op": "subscribe", "subscriptions": [{"id": 9999, "channelId": 424242}]}),
        b"\xff\x00garbage",
    ]
    for i in range(n):
        await ws.send(bad[i % len(bad)])


async def flood(ws, n, channel_ids):
    """n subscribe requests: every channel again and again under new ids, and ids of channels
    that do not exist."""
    for i in range(n):
        channel = channel_ids[i % len(channel_ids)] if i % 2 else 1_000_000 + i
        await ws.send(json.dumps({"op": "subscribe",
                                  "subscriptions": [{"id": 100_000 + i, "channelId": channel}]}))


async def stall(ws, seconds):
    """Subscribe to every channel advertised, then never read again: a client on a dead link."""
    while True:
        m = json.loads(await ws.recv())
        if m.get("op") == "advertise":
            subs = [{"id": i + 1, "channelId": ch["id"]} for i, ch in enumerate(m["channels"])]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            print(json.dumps({"subscribed": sorted(ch["topic"] for ch in m["channels"])}), flush=True)
            break
    await asyncio.sleep(seconds)


async def run(args):
    wanted = set(args.topic or [])
    got = {t: 0 for t in wanted}
    channels = {}
    subscriptions = {}
    statuses = []
    # A small receive queue: a client that stops reading stops the TCP window soon after.
    async with websockets.connect(args.url, subprotocols=[SUBPROTOCOL], max_size=None,
                                  max_queue=4) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            print(f"server chose subprotocol {ws.subprotocol!r}", file=sys.stderr)
            return 2
        if args.stall:
            await stall(ws, args.timeout_s)
            return 0
        await malformed(ws, args.malformed)
        next_id = 1
        while not got or any(n < args.count for n in got.values()):
            msg = await ws.recv()
            if isinstance(msg, str):
                m = json.loads(msg)
                if args.verbose:
                    print(f"op {m.get('op')}: {msg[:300]}", file=sys.stderr)
                if m.get("op") == "advertise":
                    subscribe = []
                    for ch in m["channels"]:
                        channels[ch["id"]] = ch
                        if args.all:
                            wanted.add(ch["topic"])
                            got.setdefault(ch["topic"], 0)
                        if ch["topic"] in wanted and ch["id"] not in subscriptions.values():
                            subscriptions[next_id] = ch["id"]
                            subscribe.append({"id": next_id, "channelId": ch["id"]})
                            next_id += 1
                    if args.flood:
                        await flood(ws, args.flood, [ch["id"] for ch in m["channels"]])
                        args.flood = 0
                    if subscribe:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscribe}))
                        topics = sorted(channels[c]["topic"] for c in subscriptions.values())
                        print(json.dumps({"subscribed": topics}), flush=True)
                elif m.get("op") == "status":
                    statuses.append(m)
                    print(json.dumps({"status": m}), flush=True)
                continue
            if msg[0] != OP_MESSAGE_DATA:
                continue
            sub_id, log_time = struct.unpack_from("<IQ", msg, 1)
            ch = channels[subscriptions[sub_id]]
            payload = msg[13:]
            if ch["encoding"] == "protobuf":
                cls = ch.setdefault("_class", protobuf_class(ch["schemaName"], ch["schema"]))
                message = MessageToDict(cls.FromString(payload), preserving_proto_field_name=True)
            elif ch["encoding"] == "json":
                message = json.loads(payload)
            else:
                continue
            got[ch["topic"]] += 1
            if args.quiet:
                continue
            print(json.dumps({"topic": ch["topic"], "schema": ch["schemaName"],
                              "log_time": log_time, "message": message}), flush=True)
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url")
    p.add_argument("--topic", action="append")
    p.add_argument("--all", action="store_true", help="subscribe to every channel advertised")
    p.add_argument("--quiet", action="store_true", help="decode, but print nothing (a load)")
    p.add_argument("--core", type=int, help="run on this CPU core only")
    p.add_argument("--stall", action="store_true",
                   help="subscribe to everything, then read nothing until --timeout-s")
    p.add_argument("--flood", type=int, default=0,
                   help="first send this many subscribe requests (repeats, unknown channels)")
    p.add_argument("--count", type=int, default=3)
    p.add_argument("--timeout-s", type=float, default=30.0)
    p.add_argument("--malformed", type=int, default=0)
    p.add_argument("--verbose", action="store_true", help="the server's text messages on stderr")
    args = p.parse_args()
    if not args.topic and not args.all and not args.stall:
        p.error("name a --topic, or --all")
    if args.core is not None:
        os.sched_setaffinity(0, {args.core})
    try:
        return asyncio.run(asyncio.wait_for(run(args), args.timeout_s))
    except asyncio.TimeoutError:
        if args.stall:
            return 0
        print("timed out", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
