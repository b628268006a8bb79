"""Motion-capture bridge: rigid bodies in, mocap/<id> out.

    python3 clients/python/mocap_bridge.py --type vicon --hostname 192.168.1.10 \\
        --map bodies.toml --fleet lab \\
        --connect tls/localhost:7447 --tls-ca ca.pem --tls-cert mocap.pem --tls-key mocap.key
    python3 clients/python/mocap_bridge.py --replay examples/mocap_replay.jsonl \\
        --map examples/mocap_map.toml --connect tcp/127.0.0.1:7447

Runs on the ground station next to the motion-capture system. The source
is the `motioncapture` package (libmotioncapture's Python binding: Vicon,
Qualisys, OptiTrack, VRPN, ..., and `mock`, a fixed set of bodies), or
`--replay FILE`, a recorded stream of JSON lines

    {"t": 0.01, "bodies": {"cf1": {"pos": [x, y, z], "quat": [w, x, y, z]}}}

played at its recorded pace (a body missing from a line is not seen in that
frame, which is how a test scripts losing one).

The map (`--map`, TOML or JSON) names the robot behind each rigid body:
`cf1 = "uav1"`, or `cf1 = {id = "uav1", kind = "Uav"}` (kind Uav or Ugv,
default Uav). Bodies not in the map are ignored; each is logged once.

For every tracked body in the map the bridge publishes `mocap/<id>`: a
RobotState with header sender `mocap`, the body's position, its velocity
by finite difference over the capture timestamps (low-passed with
--velocity-tau-s), yaw from the quaternion (and its low-passed rate),
battery and link unknown, settled=True. `--state-for IDS` also publishes
`robot/<id>/state` (sender `<id>`) for robots without a bridge of their own
(a UGV that only carries markers); the fleet's access control lets only
`<id>.bridge` put that key, so this session then needs that certificate.
Under mutual TLS the certificate must also be let put `mocap/*`, which the
access control coordinator/src/acl.rs generates does not grant yet.

Lost bodies and the failsafe chain. A body not seen for --lost-after-s
(default 0.2 s) is reported lost once (a JSON line on stderr) and its
`mocap/<id>` stops; when it is seen again it is reported found. The
robot's bridge (crazyflie_bridge.py --mocap) stops feeding the Crazyflie
external positions when no mocap/<id> has come for 0.2 s and publishes its
robot/<id>/state with settled=False. The agent does not take off on an
unsettled estimate, and, when the estimate stays unsettled, its failsafe
holds and then lands / stops the robot. Between the loss and the failsafe
the Crazyflie flies on its own estimator (IMU dead reckoning, which drifts
within seconds), so keep --lost-after-s short.

Once a second a status line goes to stderr: the capture rate (frames per
second overall and per body) and the bodies tracked and lost. At the end
(--seconds, or the replay's end) one JSON summary goes to stdout.
"""

import argparse
import json
import math
import sys
import threading
import time
import tomllib

import zenoh

import flockmesh_session
import flockmesh_wire as wire

MOCAP_SENDER = "mocap"
KINDS = ("Uav", "Ugv")
MOCAP_TYPES = ("mock", "vicon", "qualisys", "optitrack", "optitrack_closed_source",
               "vrpn", "nokov", "motionanalysis", "fzmotion")


def log(obj):
    """One JSON line on stderr (the bridge's log)."""
    print(json.dumps(obj, sort_keys=True), file=sys.stderr, flush=True)


def yaw_of(quat):
    """Heading about world z (radians) of a unit quaternion [w, x, y, z]."""
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap(angle):
    """The angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def load_map(path):
    """The map file: rigid body name -> (agent id, kind). TOML (by its
    extension) or JSON; raises ValueError naming the bad entry."""
    with open(path, "rb") as f:
        raw = tomllib.load(f) if path.endswith(".toml") else json.load(f)
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: not a table of body name -> id")
    out = {}
    for name, entry in raw.items():
        if isinstance(entry, str):
            entry = {"id": entry}
        if not isinstance(entry, dict) or set(entry) - {"id", "kind"} or "id" not in entry:
            raise ValueError(f"{path}: body {name!r}: give an id, or {{id = ..., kind = ...}}")
        agent, kind = entry["id"], entry.get("kind", "Uav")
        if not isinstance(agent, str) or not wire.ID.fullmatch(agent):
            raise ValueError(f"{path}: body {name!r}: {agent!r} is not a Flockmesh id")
        kind = kind.capitalize() if isinstance(kind, str) else kind
        if kind not in KINDS:
            raise ValueError(f"{path}: body {name!r}: kind {kind!r} is not Uav or Ugv")
        out[name] = (agent, kind)
    ids = [a for a, _ in out.values()]
    dup = sorted({a for a in ids if ids.count(a) > 1})
    if dup:
        raise ValueError(f"{path}: several bodies map to {', '.join(dup)}")
    return out


class Body:
    """One mapped body's filter: velocity and yaw rate by finite difference
    over capture time, each low-passed with time constant tau_s."""

    def __init__(self, name, agent, kind, tau_s):
        self.name, self.agent, self.kind, self.tau_s = name, agent, kind, tau_s
        self.t = None
        self.q = None
        self.yaw = 0.0
        self.v = [0.0, 0.0, 0.0]
        self.yaw_rate = 0.0
        self.seen_at = None  # wall (monotonic) time of the last frame with it
        self.lost = False
        self.frames = 0
        self.published = 0

    def update(self, t, pos, quat, now):
        yaw = yaw_of(quat)
        if self.t is not None and not self.lost and t > self.t:
            dt = t - self.t
            a = dt / (self.tau_s + dt)
            raw_v = [(p - q) / dt for p, q in zip(pos, self.q)]
            self.v = [v + a * (r - v) for v, r in zip(self.v, raw_v)]
            self.yaw_rate += a * (wrap(yaw - self.yaw) / dt - self.yaw_rate)
        elif self.t is None or self.lost:
            # First sight, or back after a loss: no difference to take.
            self.v, self.yaw_rate = [0.0, 0.0, 0.0], 0.0
        self.t, self.q, self.yaw = t, list(pos), yaw
        self.seen_at = now
        self.frames += 1


class Tracker:
    """The decisions, with no IO and no clock: frames and ticks in (with the
    time handed in), measurements and events out."""

    def __init__(self, body_map, lost_after_s=0.2, tau_s=0.05):
        self.lost_after_s = lost_after_s
        self.bodies = {n: Body(n, a, k, tau_s) for n, (a, k) in body_map.items()}
        self.ignored = {}
        self.frames = 0
        self.events = []

    def on_frame(self, t, seen, now):
        """Takes one capture frame (`seen`: name -> (pos, quat)) at capture
        time `t`; returns the bodies to publish, in name order."""
        self.frames += 1
        out = []
        for name in sorted(seen):
            pos, quat = seen[name]
            body = self.bodies.get(name)
            if body is None:
                if name not in self.ignored:
                    self._event({"event": "ignored", "body": name, "why": "not in the map"})
                self.ignored[name] = self.ignored.get(name, 0) + 1
                continue
            if not all(math.isfinite(x) for x in (*pos, *quat)):
                continue  # an occluded body some systems report as NaN
            body.update(t, pos, quat, now)
            if body.lost:
                body.lost = False
                self._event({"event": "found", "body": name, "id": body.agent})
            out.append(body)
        return out

    def tick(self, now):
        """Marks the bodies not seen for lost_after_s as lost (an event
        each, once); returns the newly lost ones."""
        lost = []
        for name in sorted(self.bodies):
            body = self.bodies[name]
            if body.lost or body.seen_at is None or now - body.seen_at <= self.lost_after_s:
                continue
            body.lost = True
            lost.append(body)
            self._event({"event": "lost", "body": name, "id": body.agent,
                         "unseen_s": round(now - body.seen_at, 3)})
        return lost

    def tracked(self, body):
        return body.seen_at is not None and not body.lost

    def _event(self, event):
        self.events.append(event)
        log(event)


class RateMeter:
    """Frames per second over the last reporting period."""

    def __init__(self, now):
        self.since = now
        self.frames = 0
        self.per_body = {}

    def count(self, names):
        self.frames += 1
        for n in names:
            self.per_body[n] = self.per_body.get(n, 0) + 1

    def report(self, now):
        span = max(now - self.since, 1e-9)
        out = (round(self.frames / span, 1),
               {n: round(c / span, 1) for n, c in sorted(self.per_body.items())})
        self.since, self.frames, self.per_body = now, 0, {}
        return out


def mocap_frames(kind, hostname, params):
    """Frames from a motioncapture system: (capture time, name -> (pos,
    quat [w, x, y, z])). The Python binding gives no capture timestamp, so
    the arrival time stands in for it."""
    import motioncapture  # noqa: PLC0415  (only for a live system)

    args = dict(params)
    if hostname:
        args["hostname"] = hostname
    mc = motioncapture.connect(kind, args)
    while True:
        mc.waitForNextFrame()
        t = time.monotonic()
        seen = {}
        for name, body in mc.rigidBodies.items():
            r = body.rotation
            seen[name] = ([float(x) for x in body.position],
                          [float(r.w), float(r.x), float(r.y), float(r.z)])
        yield t, seen


def replay_frames(path, speed=1.0, follow=False):
    """Frames from a recorded stream (JSON lines, see the module doc),
    paced at the recorded times divided by `speed`; with `follow`, a live
    stream (a named pipe a stand-in world writes, as cameras would see
    it): each frame as it arrives, unpaced."""
    f = open(path, encoding="utf-8")  # noqa: SIM115  (closed below)
    if follow:
        lines = ((i, line) for i, line in enumerate(iter(f.readline, ""), 1) if line.strip())
    else:
        lines = [(i, line) for i, line in enumerate(f, 1) if line.strip()]
        f.close()
    start = time.monotonic()
    t0 = None
    for number, line in lines:
        try:
            rec = json.loads(line)
            t = float(rec["t"])
            seen = {name: ([float(x) for x in b["pos"]], [float(x) for x in b["quat"]])
                    for name, b in rec["bodies"].items()}
        except (ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{path}:{number}: {e!r}") from e
        if any(len(p) != 3 or len(q) != 4 for p, q in seen.values()):
            raise ValueError(f"{path}:{number}: pos needs 3 numbers, quat 4 (w, x, y, z)")
        t0 = t if t0 is None else t0
        delay = start + (t - t0) / speed - time.monotonic()
        if delay > 0 and not follow:
            time.sleep(delay)
        yield t, seen
    f.close()


def parse_params(items):
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--param {item!r}: give KEY=VALUE")
        out[key] = value
    return out


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="See the module doc (and clients/python/README.md) for the map format, the "
               "replay format and what happens when a body is lost.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    src = ap.add_argument_group("source (one of --type or --replay)")
    src.add_argument("--type", choices=MOCAP_TYPES,
                     help="motion-capture system, through the motioncapture package")
    src.add_argument("--hostname", help="address of the motion-capture server")
    src.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                     help="extra motioncapture.connect argument, e.g. "
                          "rigid_bodies='cf1(0,0,1,1,0,0,0)' for --type mock (repeatable)")
    src.add_argument("--replay", metavar="FILE", help="a recorded stream (JSON lines)")
    src.add_argument("--follow", action="store_true",
                     help="--replay FILE is a live stream (a named pipe): take each frame "
                          "as it arrives")
    src.add_argument("--replay-speed", type=float, default=1.0,
                     help="replay faster (>1) or slower (<1) than recorded")
    ap.add_argument("--map", required=True, metavar="FILE",
                    help="TOML or JSON: rigid body name -> agent id (or {id, kind})")
    ap.add_argument("--fleet", default="default")
    ap.add_argument("--state-for", default="", metavar="IDS",
                    help="comma-separated ids that also get robot/<id>/state from here "
                         "(robots without a bridge; needs the <id>.bridge certificate)")
    ap.add_argument("--lost-after-s", type=float, default=0.2,
                    help="a body not seen this long is reported lost and its mocap/<id> stops")
    ap.add_argument("--velocity-tau-s", type=float, default=0.05,
                    help="time constant of the velocity and yaw-rate low-pass")
    ap.add_argument("--status-s", type=float, default=1.0, help="period of the status line")
    ap.add_argument("--seconds", type=float, default=0.0,
                    help="stop after this long (0: never, or at the replay's end)")
    flockmesh_session.add_endpoint_arguments(ap)
    flockmesh_session.add_arguments(ap)
    args = ap.parse_args()

    if (args.type is None) == (args.replay is None):
        print("give one source: --type SYSTEM or --replay FILE", file=sys.stderr)
        return 2
    try:
        body_map = load_map(args.map)
        params = parse_params(args.param)
    except (OSError, ValueError, tomllib.TOMLDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    state_for = {i for i in args.state_for.split(",") if i}
    mapped = {a for a, _ in body_map.values()}
    if state_for - mapped:
        print(f"--state-for {','.join(sorted(state_for - mapped))}: not in the map",
              file=sys.stderr)
        return 2
    try:
        session = flockmesh_session.open_session(zenoh, args)
    except flockmesh_session.Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    prefix = f"flockmesh/{wire.WIRE_VERSION}/{args.fleet}"
    tracker = Tracker(body_map, args.lost_after_s, args.velocity_tau_s)
    mocap_pubs = {b.agent: session.declare_publisher(f"{prefix}/mocap/{b.agent}")
                  for b in tracker.bodies.values()}
    state_pubs = {a: session.declare_publisher(f"{prefix}/robot/{a}/state")
                  for a in sorted(state_for)}
    seqs = {}
    start = time.monotonic()
    meter = RateMeter(start)
    next_status = start + args.status_s

    def publish(body):
        for pub, sender in ((mocap_pubs[body.agent], MOCAP_SENDER),
                            (state_pubs.get(body.agent), body.agent)):
            if pub is None:
                continue
            seq = seqs[pub] = seqs.get(pub, 0) + 1
            pub.put(wire.encode_robot_state(sender, seq, time.time_ns(), body.kind, body.q,
                                            body.v, body.yaw, body.yaw_rate, settled=True))
        body.published += 1

    lock = threading.Lock()
    done = threading.Event()

    def watch():
        """Loss and status on their own clock: a source that stops sending
        frames altogether (waitForNextFrame blocks) still loses its bodies."""
        nonlocal next_status
        while not done.wait(0.02):
            now = time.monotonic()
            with lock:
                tracker.tick(now)
                if now < next_status:
                    continue
                rate_hz, per_body = meter.report(now)
                next_status = now + args.status_s
                bodies = sorted(tracker.bodies.values(), key=lambda b: b.agent)
                log({"status": {
                    "rate_hz": rate_hz,
                    "body_rate_hz": {tracker.bodies[n].agent: r for n, r in per_body.items()},
                    "tracked": [b.agent for b in bodies if tracker.tracked(b)],
                    "lost": [b.agent for b in bodies if b.lost],
                    "ignored": sorted(tracker.ignored),
                }})

    watcher = threading.Thread(target=watch, name="mocap-watch", daemon=True)
    watcher.start()
    frames = (replay_frames(args.replay, args.replay_speed, args.follow) if args.replay
              else mocap_frames(args.type, args.hostname, params))
    code = 0
    try:
        for t, seen in frames:
            now = time.monotonic()
            with lock:
                for body in tracker.on_frame(t, seen, now):
                    publish(body)
                meter.count(n for n in seen if n in tracker.bodies)
            if args.seconds > 0 and now - start >= args.seconds:
                break
    except KeyboardInterrupt:
        pass
    except (ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        code = 1
    finally:
        done.set()
        watcher.join()
        for pub in (*mocap_pubs.values(), *state_pubs.values()):
            pub.undeclare()
        session.close()
    elapsed = max(time.monotonic() - start, 1e-9)
    print(json.dumps({
        "frames": tracker.frames,
        "rate_hz": round(tracker.frames / elapsed, 1),
        "bodies": {b.agent: {"body": b.name, "frames": b.frames, "published": b.published,
                             "rate_hz": round(b.frames / elapsed, 1), "lost": b.lost}
                   for b in sorted(tracker.bodies.values(), key=lambda b: b.agent)},
        "ignored": dict(sorted(tracker.ignored.items())),
        "events": tracker.events,
    }, sort_keys=True))
    return code


if __name__ == "__main__":
    sys.exit(main())
