"""Listen to a running Flockmesh fleet and summarise what decodes.

    python3 clients/python/listen.py ENDPOINT FLEET SECONDS

Connects as a Zenoh client (package eclipse-zenoh) to ENDPOINT, subscribes
to every pose and to the coordinator's assignments for SECONDS, decodes
them with flockmesh_wire, and prints one JSON object: poses per sender,
the assignments seen (term, leader, clusters), and the samples that did
not decode.
"""

import json
import sys
import threading
import time

import zenoh

import flockmesh_wire as wire


def main() -> int:
    endpoint, fleet, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    conf = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": [endpoint]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    prefix = f"flockmesh/{wire.WIRE_VERSION}/{fleet}"
    lock = threading.Lock()
    poses, assignments, errors = {}, [], []

    def on_pose(sample):
        try:
            p = wire.decode_pose(sample.payload.to_bytes())
            with lock:
                poses[p["header"]["sender"]] = poses.get(p["header"]["sender"], 0) + 1
        except ValueError as e:
            with lock:
                errors.append(f"{sample.key_expr}: {e}")

    def on_assignment(sample):
        try:
            a = wire.decode_assignment(sample.payload.to_bytes())
            with lock:
                assignments.append({"term": a["term"], "leader": a["leader"], "clusters": a["clusters"]})
        except ValueError as e:
            with lock:
                errors.append(f"{sample.key_expr}: {e}")

    session = zenoh.open(conf)
    subs = [
        session.declare_subscriber(f"{prefix}/pose/**", on_pose),  # both pose layouts
        session.declare_subscriber(f"{prefix}/coord/assignment", on_assignment),
    ]
    time.sleep(seconds)
    with lock:
        summary = {"poses": poses, "assignments": assignments[-5:], "assignment_count": len(assignments), "errors": errors}
    for s in subs:
        s.undeclare()
    session.close()
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
