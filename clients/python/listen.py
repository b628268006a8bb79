"""Listen to a running Flockmesh fleet and summarise what decodes.

    python3 clients/python/listen.py ENDPOINT FLEET SECONDS \\
        [--tls-ca ca.pem --tls-cert observer.pem --tls-key observer.key] [--lab]

Connects as a Zenoh client (package eclipse-zenoh) to ENDPOINT, subscribes
to every pose and to the coordinator's assignments for SECONDS, decodes
them with flockmesh_wire, and prints one JSON object: poses per sender,
the assignments seen (term, leader, clusters), and the samples that did
not decode. The session follows flockmesh_session's rule: mutual TLS, a
loopback endpoint, or --lab for a plain endpoint off loopback.
"""

import argparse
import json
import sys
import threading
import time

import zenoh

import flockmesh_session
import flockmesh_wire as wire


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("endpoint", help="Zenoh endpoint of a router or agent")
    ap.add_argument("fleet")
    ap.add_argument("seconds", type=float)
    flockmesh_session.add_arguments(ap)
    args = ap.parse_args()
    try:
        session = flockmesh_session.open_client(zenoh, args.endpoint, args)
    except flockmesh_session.Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    prefix = f"flockmesh/{wire.WIRE_VERSION}/{args.fleet}"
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

    subs = [
        session.declare_subscriber(f"{prefix}/pose/**", on_pose),  # both pose layouts
        session.declare_subscriber(f"{prefix}/coord/assignment", on_assignment),
    ]
    time.sleep(args.seconds)
    with lock:
        summary = {"poses": poses, "assignments": assignments[-5:], "assignment_count": len(assignments), "errors": errors}
    for s in subs:
        s.undeclare()
    session.close()
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
