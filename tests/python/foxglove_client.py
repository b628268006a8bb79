#!/usr/bin/env python3
"""A Foxglove WebSocket client (`foxglove.websocket.v1`), as a viewer is:
connects to URL, takes serverInfo and advertise, subscribes to every
channel, decodes each binary message frame with the protobuf schema the
channel advertised, and after SECONDS prints one JSON object: the server
info, the channels, per topic the messages received, and each robot's last
position from `/robot/<id>/pose`.

    foxglove_client.py URL SECONDS [--min-per-topic N]

With --min-per-topic it stops early once every advertised channel of
`/robot/*/pose`, `/scene` and `/tf` has N messages and `/scene/world` one
(the test's event bound; SECONDS is then the timeout).
"""

import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def message_class(schema_name, schema_b64):
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


async def run(url, seconds, min_per_topic):
    out = {"server": None, "channels": {}, "counts": {}, "last_pose": {}, "subprotocol": None}
    async with websockets.connect(url, subprotocols=["foxglove.websocket.v1"],
                                  max_size=None, open_timeout=seconds) as ws:
        out["subprotocol"] = ws.subprotocol
        subs = {}  # subscription id -> (topic, class)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + seconds
        while loop.time() < deadline:
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=max(0.05, deadline - loop.time()))
            except asyncio.TimeoutError:
                break
            if isinstance(msg, str):
                m = json.loads(msg)
                if m["op"] == "serverInfo":
                    out["server"] = m
                elif m["op"] == "advertise":
                    new = []
                    for c in m["channels"]:
                        out["channels"][c["topic"]] = {k: c[k] for k in ("id", "encoding", "schemaName")}
                        sid = len(subs) + 100
                        subs[sid] = (c["topic"], message_class(c["schemaName"], c["schema"]))
                        new.append({"id": sid, "channelId": c["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            op, sid, t_ns = struct.unpack_from("<BIQ", msg, 0)
            if op != 1 or sid not in subs:
                raise SystemExit(f"unexpected frame op={op} sub={sid}")
            topic, cls = subs[sid]
            decoded = cls.FromString(msg[13:])
            out["counts"][topic] = out["counts"].get(topic, 0) + 1
            if topic.startswith("/robot/") and topic.endswith("/pose"):
                p = decoded.pose.position
                out["last_pose"][topic.split("/")[2]] = [t_ns, p.x, p.y, p.z]
            if min_per_topic and out["channels"]:
                wanted = [t for t in out["channels"]
                          if t in ("/scene", "/tf") or (t.startswith("/robot/") and t.endswith("/pose"))]
                # The obstacles and goal come once a second: one is enough.
                if all(out["counts"].get(t, 0) >= min_per_topic for t in wanted) \
                        and out["counts"].get("/scene/world", 0) >= 1:
                    break
    json.dump(out, sys.stdout)


def main():
    args = sys.argv[1:]
    min_per_topic = 0
    if "--min-per-topic" in args:
        i = args.index("--min-per-topic")
        min_per_topic = int(args[i + 1])
        del args[i:i + 2]
    if len(args) != 2:
        raise SystemExit(__doc__)
    asyncio.run(run(args[0], float(args[1]), min_per_topic))


if __name__ == "__main__":
    main()
