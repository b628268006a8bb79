"""Crazyflie bridge: robot/<id>/cmd in, robot/<id>/state out, for one or
several Crazyflies over one radio.

    python3 clients/python/crazyflie_bridge.py \\
        --robot uav1=radio://0/80/2M/E7E7E7E701 --robot uav2=radio://0/80/2M/E7E7E7E702 \\
        --connect tls/localhost:7447 --tls-ca ca.pem \\
        --tls-cert bridge.pem --tls-key bridge.key [--fleet lab] [--mocap]
    python3 clients/python/crazyflie_bridge.py --id uav1 --uri radio://0/80/2M/E7E7E7E7E7 ...
    python3 clients/python/crazyflie_bridge.py --sim 10 --connect tcp/127.0.0.1:7447
    python3 clients/python/crazyflie_bridge.py --sim-ids uav1,uav2 --sim-start uav2=1,0,0 ...

The session follows flockmesh_session's rule: mutual TLS with the robot's
bridge certificate, or a loopback endpoint, or --lab for a plain endpoint
off loopback. The fleet's access control lets only `<id>.bridge` publish
robot/<id>/state, so for several robots give `{id}` in the certificate
paths (`--tls-cert certs/{id}.bridge.pem --tls-key certs/{id}.bridge.key`):
each robot then gets a Zenoh session of its own with its own certificate,
over the one radio.

Per robot, at 50 Hz:

* Commands. Only robot/<id>/cmd whose header sender is <id> (its agent) is
  obeyed, in sequence. Track becomes a hover setpoint: body-frame vx, vy,
  yaw rate, and a height integrated from the world-frame vz, the velocity
  scaled down to --max-speed. Hold keeps the current height at zero
  velocity.
* Take-off and landing. The agent flies both as Track setpoints with a
  vertical velocity. On the floor (the motors off) a Stop, a Hold, or a
  Track that does not climb keeps the motors off; a Track that climbs
  starts integrating the height from the current one and spins up. In the
  air, a Stop command, or no command for --stale-s (default 0.5 s), lands
  (the height ramps down at 0.3 m/s) and then stops the motors; a fresh
  Track before touch-down takes over again. Before the first command the
  bridge sends nothing.
* State. robot/<id>/state (sender <id>) carries the estimate (position,
  velocity, yaw, yaw rate), the battery (a fraction from pm.vbat through
  the LiPo curve below), the link quality (cflib's link quality / 100) and
  `settled`: the Kalman position variances (kalman.varPX/PY/PZ) are all
  below --settled-var, and, with --mocap, a mocap sample came in the last
  --mocap-lost-s.
* Motion capture (--mocap). mocap/<id> (RobotState, sender `mocap`, from
  mocap_bridge.py) is fed to the Crazyflie as its external position
  (cflib extpos.send_extpos, or send_extpose with the yaw-only quaternion
  under --mocap-pose) and is the published position. With no sample for
  --mocap-lost-s (default 0.2 s) the bridge stops feeding it and publishes
  settled=False, which the agent's failsafe acts on (see mocap_bridge.py).

Battery: pm.vbat is a single LiPo cell's voltage; BATTERY_CURVE maps it to a
fraction (linear between the points, 3.0 V empty, 4.2 V full). It is a
resting-voltage curve: under thrust the cell sags by 0.2-0.3 V, so the
fraction reads low in flight.

`--sim N` (or `--sim-ids`, or `--sim` with --id) replaces the radio with a
stand-in: one SimRadio holding several SimCrazyflies, each a point that
follows its hover setpoints with a first-order lag of 0.1 s, starts where
--sim-start says (default a grid on the floor, 0.5 m apart) with the motors
off on the floor and on in the air, drains its battery (--sim-battery, 1.0
by default) over --sim-endurance-s of motor time, has a perfect link, and
takes an external position as its estimate. The cflib path needs `pip
install cflib` and a Crazyradio; nothing else changes between the two.

At the end (--seconds, or --until-landed once every robot has landed) one
JSON summary goes to stdout: per robot the final position, the events
(takeoff, landing, resumed, landed, mocap lost/found) and the commands
refused; with one robot also `final_q`, `events` and `rejected` at the top.
"""

import argparse
import json
import math
import sys
import threading
import time

import zenoh

import flockmesh_session
import flockmesh_wire as wire

RATE_HZ = 50.0
LAND_SPEED_M_S = 0.3
FLOOR_M = 0.05
MOCAP_SENDER = "mocap"

# A single LiPo cell at rest: (volts, fraction of charge), linear between.
BATTERY_CURVE = (
    (3.00, 0.00), (3.30, 0.05), (3.50, 0.10), (3.60, 0.20), (3.70, 0.40), (3.75, 0.50),
    (3.80, 0.60), (3.90, 0.75), (4.00, 0.85), (4.10, 0.95), (4.20, 1.00),
)


def battery_fraction(vbat):
    """The charge fraction of a single LiPo cell at `vbat` volts (clamped
    to [0, 1] outside 3.0-4.2 V)."""
    if vbat <= BATTERY_CURVE[0][0]:
        return 0.0
    for (v0, f0), (v1, f1) in zip(BATTERY_CURVE, BATTERY_CURVE[1:]):
        if vbat <= v1:
            return min(1.0, max(0.0, f0 + (f1 - f0) * (vbat - v0) / (v1 - v0)))
    return 1.0


def battery_volts(fraction):
    """The inverse of battery_fraction: the stand-in's pm.vbat."""
    fraction = min(1.0, max(0.0, fraction))
    for (v0, f0), (v1, f1) in zip(BATTERY_CURVE, BATTERY_CURVE[1:]):
        if fraction <= f1:
            return v0 + (v1 - v0) * (fraction - f0) / (f1 - f0)
    return BATTERY_CURVE[-1][0]


def yaw_quaternion(yaw):
    """(qx, qy, qz, qw) of a rotation by `yaw` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


class SimCrazyflie:
    """A stand-in Crazyflie: integrates hover setpoints with a 0.1 s lag."""

    def __init__(self, q0, battery=1.0, endurance_s=420.0):
        # `q` is where the stand-in truly is; `estimate` what its estimator
        # says (the truth, until an external position replaces it).
        self.q = list(q0)
        self.estimate = None
        self.v = [0.0, 0.0, 0.0]
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.motors = self.q[2] > FLOOR_M
        self.charge = battery
        self.endurance_s = endurance_s
        self.extpos_count = 0

    def hover(self, vx_body, vy_body, yaw_rate, z, dt):
        self.motors = True
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        target = [c * vx_body - s * vy_body, s * vx_body + c * vy_body, (z - self.q[2]) / 0.2]
        a = min(1.0, dt / 0.1)
        self.v = [v + a * (t - v) for v, t in zip(self.v, target)]
        self.q = [q + v * dt for q, v in zip(self.q, self.v)]
        self.q[2] = max(0.0, self.q[2])
        self.yaw += yaw_rate * dt
        self.yaw_rate = yaw_rate
        self.charge = max(0.0, self.charge - dt / self.endurance_s)

    def stop_motors(self):
        self.motors = False
        self.v = [0.0, 0.0, 0.0]
        self.yaw_rate = 0.0

    def send_extpos(self, q, yaw=None):
        # The stand-in's estimator trusts the external position fully; the
        # stand-in itself flies on (a camera frame is a little behind it).
        self.estimate = list(q)
        if yaw is not None:
            self.yaw = yaw
        self.extpos_count += 1

    def state(self):
        q = self.estimate if self.estimate is not None else self.q
        return q, self.v, self.yaw, self.yaw_rate

    def vbat(self):
        return battery_volts(self.charge)

    def link(self):
        return 1.0

    def position_variance(self):
        return 0.0

    def close(self):
        pass


class SimRadio:
    """A stand-in radio with several stand-in Crazyflies. With
    `truth_out`, every step also writes where each stand-in truly is, as
    a motion-capture frame (the mocap bridge's --replay FILE --follow
    format, body `<prefix><id>`): a stand-in flying room for the motion
    capture path."""

    def __init__(self, starts, batteries=None, endurance_s=420.0, truth_out=None,
                 prefix="cf-"):
        batteries = batteries or {}
        self.crazyflies = {rid: SimCrazyflie(q0, batteries.get(rid, 1.0), endurance_s)
                           for rid, q0 in starts.items()}
        self.prefix = prefix
        self.truth = open(truth_out, "w", encoding="utf-8") if truth_out else None  # noqa: SIM115

    def crazyflie(self, rid):
        return self.crazyflies[rid]

    def write_truth(self, now):
        if self.truth is None:
            return
        bodies = {f"{self.prefix}{rid}": {"pos": cf.q,
                                          "quat": [math.cos(cf.yaw / 2), 0.0, 0.0,
                                                   math.sin(cf.yaw / 2)]}
                  for rid, cf in self.crazyflies.items()}
        try:
            self.truth.write(json.dumps({"t": now, "bodies": bodies}) + "\n")
            self.truth.flush()
        except BrokenPipeError:
            self.truth = None

    def close(self):
        if self.truth is not None:
            try:
                self.truth.close()
            except BrokenPipeError:
                pass


class CflibCrazyflie:
    """One real Crazyflie over cflib. The log blocks stay within a CRTP
    packet (26 bytes): the position and yaw, the velocity and battery, and
    the Kalman variances go out as three blocks."""

    def __init__(self, uri, cache="./cache"):
        from cflib.crazyflie import Crazyflie  # noqa: PLC0415  (only when flying for real)
        from cflib.crazyflie.log import LogConfig  # noqa: PLC0415
        from cflib.crazyflie.syncCrazyflie import SyncCrazyflie  # noqa: PLC0415

        self.uri = uri
        self.lock = threading.Lock()
        self._values = {}
        self._link = None
        self.scf = SyncCrazyflie(uri, cf=Crazyflie(rw_cache=cache))
        self.cf = self.scf.cf
        stats = getattr(self.cf, "link_statistics", None)  # cflib >= 0.1.27
        (stats or self.cf).link_quality_updated.add_callback(self._on_link)
        self.scf.open_link()
        blocks = (
            ("pose", 20, ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z",
                          "stateEstimate.yaw")),
            ("rates", 20, ("stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz",
                           "pm.vbat")),
            ("kalman", 100, ("kalman.varPX", "kalman.varPY", "kalman.varPZ")),
        )
        self.logs = []
        for name, period_ms, variables in blocks:
            conf = LogConfig(name=f"flockmesh-{name}", period_in_ms=period_ms)
            for v in variables:
                conf.add_variable(v, "float")
            conf.data_received_cb.add_callback(self._on_log)
            self.cf.log.add_config(conf)
            conf.start()
            self.logs.append(conf)
        self._yaw_prev = None

    def _on_log(self, _ts, data, _conf):
        with self.lock:
            self._values.update(data)

    def _on_link(self, percent):
        with self.lock:
            self._link = min(1.0, max(0.0, percent / 100.0))

    def hover(self, vx_body, vy_body, yaw_rate, z, _dt):
        self.cf.commander.send_hover_setpoint(vx_body, vy_body, math.degrees(yaw_rate), z)

    def stop_motors(self):
        self.cf.commander.send_stop_setpoint()
        # Hand the commander back so a later hover setpoint is obeyed.
        self.cf.commander.send_notify_setpoint_stop()

    def send_extpos(self, q, yaw=None):
        if yaw is None:
            self.cf.extpos.send_extpos(*q)
        else:
            self.cf.extpos.send_extpose(*q, *yaw_quaternion(yaw))

    def state(self):
        with self.lock:
            e = self._values.get
            q = [e("stateEstimate.x", 0.0), e("stateEstimate.y", 0.0), e("stateEstimate.z", 0.0)]
            v = [e("stateEstimate.vx", 0.0), e("stateEstimate.vy", 0.0), e("stateEstimate.vz", 0.0)]
            yaw = math.radians(e("stateEstimate.yaw", 0.0))
        # The firmware logs no yaw rate in stateEstimate: differentiate.
        now = time.monotonic()
        rate = 0.0
        if self._yaw_prev is not None and now > self._yaw_prev[0]:
            rate = math.atan2(math.sin(yaw - self._yaw_prev[1]),
                              math.cos(yaw - self._yaw_prev[1])) / (now - self._yaw_prev[0])
        self._yaw_prev = (now, yaw)
        return q, v, yaw, rate

    def vbat(self):
        with self.lock:
            return self._values.get("pm.vbat")

    def link(self):
        with self.lock:
            return self._link

    def position_variance(self):
        with self.lock:
            var = [self._values.get(f"kalman.varP{a}") for a in "XYZ"]
        return None if None in var else max(var)

    def close(self):
        for conf in self.logs:
            conf.stop()
        self.scf.close_link()


class CflibRadio:
    """Several Crazyflies over one Crazyradio (cflib shares the dongle
    between links on the same radio://N)."""

    def __init__(self, uris):
        import cflib.crtp  # noqa: PLC0415  (only when flying for real)

        cflib.crtp.init_drivers()
        self.crazyflies = {}
        try:
            for rid, uri in uris.items():
                self.crazyflies[rid] = CflibCrazyflie(uri)
        except Exception:
            self.close()
            raise

    def crazyflie(self, rid):
        return self.crazyflies[rid]

    def close(self):
        for cf in self.crazyflies.values():
            cf.close()


IDLE = "idle"


class Bridge:
    """One robot's decisions, separate from the IO so they can be read in
    one place (and tested without a session or a radio)."""

    def __init__(self, stale_s, own_id=None, max_speed=None):
        self.stale_s = stale_s
        self.own_id = own_id
        self.max_speed = max_speed
        self.refused = {}
        self.last_cmd = None
        self.last_cmd_at = None
        self.z_ref = None
        self.airborne = None
        self.landing = False
        self.landed = False
        self.events = []

    def on_cmd(self, cmd, now):
        """Takes a decoded command unless it is not from this robot's agent
        (another sender in its header) or out of the agent's sequence while
        that sequence is live (a replay; a restarted agent's new sequence is
        taken once the old one has gone stale). Returns the reason it was
        refused, or None; refusals are counted in `self.refused`."""
        reason = None
        if self.own_id is not None and cmd["header"]["sender"] != self.own_id:
            reason = "not from this robot's agent"
        elif (self.last_cmd is not None and self.last_cmd_at is not None
              and now - self.last_cmd_at <= self.stale_s
              and cmd["header"]["seq"] <= self.last_cmd["header"]["seq"]):
            reason = "out of sequence"
        if reason is not None:
            self.refused[reason] = self.refused.get(reason, 0) + 1
            return reason
        self.last_cmd, self.last_cmd_at = cmd, now
        return None

    def limited(self, vx, vy, vz):
        """The velocity scaled down to --max-speed (the robot's own limit):
        a command never makes the Crazyflie fly faster than it may."""
        if self.max_speed is None:
            return vx, vy, vz
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        if norm <= self.max_speed:
            return vx, vy, vz
        k = self.max_speed / norm
        return vx * k, vy * k, vz * k

    def setpoint(self, z_now, now, dt):
        """(vx_body, vy_body, yaw_rate, z) to send, None to keep (or turn)
        the motors off, or IDLE before the first command (send nothing)."""
        if self.z_ref is None:
            self.z_ref = z_now
            self.airborne = z_now > FLOOR_M
        if self.last_cmd_at is None:
            return IDLE
        stale = now - self.last_cmd_at > self.stale_s
        cmd = self.last_cmd
        stop = stale or cmd["mode"] == "Stop"
        sp = cmd["setpoint"]
        track = cmd["mode"] == "Track" and sp["kind"] == "Velocity"
        if not self.airborne:
            vz = self.limited(sp["body"][0], sp["body"][1], sp["world"][2])[2] if track else 0.0
            if stop or not track or vz <= 0.0:
                return None  # on the floor: the motors stay off
            self.airborne, self.landing, self.landed = True, False, False
            self.z_ref = max(0.0, z_now)
            self.events.append({"event": "takeoff"})
        if stop:
            if not self.landing:
                self.landing = True
                self.events.append({"event": "landing",
                                    "reason": "stale commands" if stale else "Stop command"})
            self.z_ref = max(0.0, self.z_ref - LAND_SPEED_M_S * dt)
            if self.z_ref <= 0.0 and z_now < FLOOR_M:
                self.landed, self.landing, self.airborne = True, False, False
                self.events.append({"event": "landed"})
                return None
            return (0.0, 0.0, 0.0, self.z_ref)
        if self.landing:
            self.landing = False
            self.events.append({"event": "resumed"})
        if not track:
            return (0.0, 0.0, 0.0, self.z_ref)
        vx, vy, vz = self.limited(sp["body"][0], sp["body"][1], sp["world"][2])
        self.z_ref = max(0.0, self.z_ref + vz * dt)
        return (vx, vy, sp["yaw_rate_rad_s"], self.z_ref)


class MocapFeed:
    """The latest mocap/<id> measurement of one robot, and whether it is
    recent enough to trust."""

    def __init__(self, lost_s):
        self.lost_s = lost_s
        self.latest = None
        self.at = None
        self.refused = 0
        self.tracked = False
        self.fed = None  # the latest sample already sent to the Crazyflie

    def on_sample(self, state, now):
        if state["header"]["sender"] != MOCAP_SENDER:
            self.refused += 1
            return
        self.latest, self.at = state, now

    def fresh(self, now):
        return self.at is not None and now - self.at <= self.lost_s


class Robot:
    """One Crazyflie's bridge: its decisions, its radio handle, its keys."""

    def __init__(self, rid, cf, args):
        self.id = rid
        self.cf = cf
        self.bridge = Bridge(args.stale_s, own_id=rid, max_speed=args.max_speed)
        self.mocap = MocapFeed(args.mocap_lost_s) if args.mocap else None
        self.mocap_pose = args.mocap_pose
        self.settled_var = args.settled_var
        self.rejected = 0
        self.seq = 0
        self.motors_off_sent = False

    def on_cmd(self, payload, now):
        try:
            cmd = wire.decode_robot_cmd(payload)
        except ValueError:
            self.rejected += 1
            return
        self.bridge.on_cmd(cmd, now)

    def on_mocap(self, payload, now):
        try:
            state = wire.decode_robot_state(payload)
        except ValueError:
            self.rejected += 1
            return
        self.mocap.on_sample(state, now)

    def step(self, now, dt):
        """One control period: feeds the external position, sends the
        setpoint; returns the RobotState to publish."""
        fresh = False
        if self.mocap is not None:
            fresh = self.mocap.fresh(now)
            if fresh != self.mocap.tracked:
                self.mocap.tracked = fresh
                self.bridge.events.append({"event": "mocap found" if fresh else "mocap lost"})
            m = self.mocap.latest
            if fresh and m is not self.mocap.fed:
                self.cf.send_extpos(m["q"], m["yaw_rad"] if self.mocap_pose else None)
                self.mocap.fed = m
        q, _, _, _ = self.cf.state()
        sp = self.bridge.setpoint(q[2], now, dt)
        if sp is None:
            if not self.motors_off_sent:
                self.cf.stop_motors()
                self.motors_off_sent = True
        elif sp != IDLE:
            self.cf.hover(*sp, dt)
            self.motors_off_sent = False
        q, v, yaw, yaw_rate = self.cf.state()
        if fresh:
            q = self.mocap.latest["q"]
        var = self.cf.position_variance()
        settled = var is not None and var < self.settled_var
        if self.mocap is not None:
            settled = settled and fresh
        vbat = self.cf.vbat()
        battery = None if vbat is None else battery_fraction(vbat)
        self.seq += 1
        return wire.encode_robot_state(self.id, self.seq, time.time_ns(), "Uav", q, v, yaw,
                                       yaw_rate, battery=battery, link=self.cf.link(),
                                       settled=settled)

    def summary(self):
        q = self.cf.state()[0]
        out = {"final_q": list(q), "events": self.bridge.events, "rejected": self.rejected,
               "refused": self.bridge.refused}
        if self.mocap is not None:
            out["mocap_refused"] = self.mocap.refused
        return out


def parse_pairs(items, flag, parse_value):
    """`ID=VALUE` items into {id: value}; raises ValueError naming the flag."""
    out = {}
    for item in items:
        rid, sep, value = item.partition("=")
        if not sep or not wire.ID.fullmatch(rid):
            raise ValueError(f"{flag} {item!r}: give ID=VALUE with a Flockmesh id")
        if rid in out:
            raise ValueError(f"{flag}: {rid} given twice")
        try:
            out[rid] = parse_value(value)
        except ValueError as e:
            raise ValueError(f"{flag} {item!r}: {e}") from e
    return out


def parse_vec3(text):
    v = [float(x) for x in text.split(",")]
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError("give x,y,z")
    return v


def parse_fraction(text):
    f = float(text)
    if not 0.0 <= f <= 1.0:
        raise ValueError("a fraction in [0, 1]")
    return f


def grid_start(index, spacing=0.5, columns=5):
    """The default stand-in start of the index-th robot: a grid on the floor."""
    return [spacing * (index % columns), spacing * (index // columns), 0.0]


def robots_from(args):
    """(ids -> URI for the radio or None for the stand-in, sim starts,
    sim batteries); raises ValueError naming the flag."""
    uris = parse_pairs(args.robot, "--robot", str)
    if args.id is not None:
        if not wire.ID.fullmatch(args.id):
            raise ValueError(f"--id {args.id!r}: not a Flockmesh id")
        if args.id in uris:
            raise ValueError(f"--id {args.id}: also given with --robot")
        if args.uri:
            uris[args.id] = args.uri
    sim = args.sim is not None or args.sim_ids
    if not sim:
        if not uris:
            raise ValueError("give --robot ID=URI (or --id and --uri) for Crazyflies, "
                             "or --sim for the stand-in radio")
        return uris, None, None
    if uris:
        raise ValueError("--sim and radio URIs (--robot/--uri) do not mix")
    ids = [i for i in args.sim_ids.split(",") if i] if args.sim_ids else []
    ids += [i for i in ([args.id] if args.id else []) if i not in ids]
    if not ids:
        n = args.sim or 1
        ids = [f"uav{k}" for k in range(1, n + 1)]
    elif args.sim and args.sim != len(ids):
        raise ValueError(f"--sim {args.sim} but {len(ids)} ids given")
    for rid in ids:
        if not wire.ID.fullmatch(rid):
            raise ValueError(f"--sim-ids: {rid!r} is not a Flockmesh id")
    if len(set(ids)) != len(ids):
        raise ValueError("--sim-ids: an id given twice")
    starts = parse_pairs(args.sim_start, "--sim-start", parse_vec3)
    if args.start is not None:
        if len(ids) != 1:
            raise ValueError("--start is for one robot; use --sim-start ID=x,y,z")
        starts.setdefault(ids[0], parse_vec3(args.start))
    batteries = parse_pairs(args.sim_battery, "--sim-battery", parse_fraction)
    unknown = sorted((set(starts) | set(batteries)) - set(ids))
    if unknown:
        raise ValueError(f"--sim-start/--sim-battery for unknown ids: {', '.join(unknown)}")
    starts = {rid: starts.get(rid, grid_start(i)) for i, rid in enumerate(ids)}
    return {rid: None for rid in ids}, starts, batteries


def session_configs(ids, args):
    """Each robot's Zenoh configuration. With `{id}` in --tls-cert and
    --tls-key (e.g. certs/{id}.bridge.pem) every robot gets a session of
    its own with its own bridge certificate, the only one the fleet's
    access control lets put its robot/<id>/state; otherwise they share
    one. Raises Refused or ValueError naming the option."""
    cert, key = args.tls_cert or "", args.tls_key or ""
    if ("{id}" in cert) != ("{id}" in key):
        raise ValueError("--tls-cert and --tls-key: give {id} in both or in neither")
    out = {}
    for rid in ids:
        per = argparse.Namespace(**vars(args))
        per.tls_cert = cert.replace("{id}", rid) or None
        per.tls_key = key.replace("{id}", rid) or None
        out[rid] = flockmesh_session.session_config(args.connect, args.listen, per)[0]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="See the module doc and clients/python/README.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--robot", action="append", default=[], metavar="ID=URI",
                    help="a Crazyflie and its radio URI, e.g. uav1=radio://0/80/2M/E7E7E7E701 "
                         "(repeatable; all on one radio)")
    ap.add_argument("--id", help="one robot's id (with --uri, or with --sim)")
    ap.add_argument("--uri", help="--id's Crazyflie radio URI (cflib)")
    ap.add_argument("--fleet", default="default")
    sim = ap.add_argument_group("stand-in radio")
    sim.add_argument("--sim", type=int, nargs="?", const=0, metavar="N",
                     help="stand-in Crazyflies instead of a radio: N of them (uav1..uavN), "
                          "or the ids of --sim-ids / --id")
    sim.add_argument("--sim-ids", default="", metavar="IDS", help="comma-separated stand-in ids")
    sim.add_argument("--sim-start", action="append", default=[], metavar="ID=X,Y,Z",
                     help="a stand-in's start (default: a 0.5 m grid on the floor; on the floor "
                          "the motors are off)")
    sim.add_argument("--start", metavar="X,Y,Z", help="the start of a single stand-in")
    sim.add_argument("--sim-battery", action="append", default=[], metavar="ID=FRACTION",
                     help="a stand-in's starting charge (default 1.0)")
    sim.add_argument("--sim-endurance-s", type=float, default=420.0,
                     help="motor time that drains a stand-in's battery from full to empty")
    sim.add_argument("--sim-truth-out", metavar="PATH",
                     help="write the stand-ins' true poses every step as motion-capture "
                          "frames (JSON lines; a named pipe for mocap_bridge.py --replay "
                          "PATH --follow)")
    ap.add_argument("--mocap", action="store_true",
                    help="take mocap/<id> as each Crazyflie's external position and as the "
                         "published one")
    ap.add_argument("--mocap-pose", action="store_true",
                    help="with --mocap: send the yaw too (extpose, roll and pitch zero)")
    ap.add_argument("--mocap-lost-s", type=float, default=0.2,
                    help="no mocap sample for this long: stop feeding it, settled=False")
    ap.add_argument("--settled-var", type=float, default=1e-3,
                    help="settled when every Kalman position variance is below this (m^2)")
    ap.add_argument("--stale-s", type=float, default=0.5,
                    help="no command for this long: land, then stop the motors")
    ap.add_argument("--max-speed", type=float, default=1.0,
                    help="the robot's own speed limit (m/s): faster commands are scaled down "
                         "to it (deploy/agents/uav.toml's)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: never)")
    ap.add_argument("--until-landed", action="store_true",
                    help="stop once every robot has landed (bounded by --seconds)")
    flockmesh_session.add_endpoint_arguments(ap)
    flockmesh_session.add_arguments(ap)
    args = ap.parse_args()
    if not (args.max_speed > 0.0 and math.isfinite(args.max_speed)):
        print(f"--max-speed {args.max_speed}: must be finite and > 0", file=sys.stderr)
        return 2
    if not args.sim_endurance_s > 0.0:
        print("--sim-endurance-s: must be > 0", file=sys.stderr)
        return 2
    try:
        uris, starts, batteries = robots_from(args)
        confs = session_configs(sorted(uris), args)
    except (ValueError, flockmesh_session.Refused) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if starts is not None:
        radio = SimRadio(starts, batteries, args.sim_endurance_s, args.sim_truth_out)
    else:
        radio = CflibRadio(uris)
    robots = [Robot(rid, radio.crazyflie(rid), args) for rid in sorted(uris)]

    prefix = f"flockmesh/{wire.WIRE_VERSION}/{args.fleet}"
    lock = threading.Lock()
    sessions = {}  # one per distinct configuration
    session_of = {}
    for rid in sorted(uris):
        key = json.dumps(confs[rid], sort_keys=True)
        if key not in sessions:
            sessions[key] = zenoh.open(zenoh.Config.from_json5(key))
        session_of[rid] = sessions[key]
    declared = []

    def subscribe(session, key, handler):
        def callback(sample):
            payload = sample.payload.to_bytes()
            with lock:
                handler(payload, time.monotonic())
        declared.append(session.declare_subscriber(key, callback))

    pubs = {}
    for robot in robots:
        session = session_of[robot.id]
        subscribe(session, f"{prefix}/robot/{robot.id}/cmd", robot.on_cmd)
        if robot.mocap is not None:
            subscribe(session, f"{prefix}/mocap/{robot.id}", robot.on_mocap)
        pubs[robot.id] = session.declare_publisher(f"{prefix}/robot/{robot.id}/state")
        declared.append(pubs[robot.id])

    period = 1.0 / RATE_HZ
    start = time.monotonic()
    next_at = start
    try:
        while args.seconds <= 0 or time.monotonic() - start < args.seconds:
            now = time.monotonic()
            with lock:
                states = [(robot.id, robot.step(now, period)) for robot in robots]
                all_landed = all(r.bridge.landed for r in robots)
                if isinstance(radio, SimRadio):
                    radio.write_truth(now)
            for rid, payload in states:
                pubs[rid].put(payload)
            if args.until_landed and all_landed:
                break
            # A fixed schedule, so many robots do not stretch the period.
            next_at += period
            delay = next_at - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_at = time.monotonic()
    except KeyboardInterrupt:
        pass
    finally:
        for robot in robots:
            robot.cf.stop_motors()
        for d in declared:
            d.undeclare()
        for session in sessions.values():
            session.close()
        radio.close()
    summary = {"robots": {r.id: r.summary() for r in robots}}
    if len(robots) == 1:
        only = summary["robots"][robots[0].id]
        summary.update(final_q=only["final_q"], events=only["events"], rejected=only["rejected"])
    print(json.dumps(summary, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
