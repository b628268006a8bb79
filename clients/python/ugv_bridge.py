"""Reference omni-wheel UGV bridge: robot/<id>/cmd in, robot/<id>/state out.

    python3 clients/python/ugv_bridge.py --id ugv1 --serial /dev/ttyUSB0 \\
        --connect tls/router.lab:7447 --tls-ca ca.pem \\
        --tls-cert ugv1.bridge.pem --tls-key ugv1.bridge.key [--fleet lab] [--mocap]
    python3 clients/python/ugv_bridge.py --id ugv1 --sim ...   (in-process base)

Runs on the UGV's Raspberry Pi, between the agent (over Zenoh) and the
motor controller (over a serial line). The session follows
flockmesh_session's rule: mutual TLS with the robot's bridge certificate,
a loopback endpoint, or --lab for a plain endpoint off loopback.

Commands. Only robot/<id>/cmd, and only commands whose header names <id>
(its own agent) in its live sequence, are taken. A Velocity setpoint uses
its body-frame part (v_f, v_n) and yaw rate; the body speed is clamped to
--max-speed (m/s) and the wheel speeds, by inverse kinematics, scaled all
together down to --max-wheel-speed (rad/s), so the direction is kept. A
WheelSpeeds setpoint goes to the wheels as given (scaled the same way).
Hold and Stop, and no command for --stale-s (0.5 s), give zero wheels.

Kinematics: the geometry and wheel order of agent/src/kinematics.rs
(thesis eq. 4.23-4.27). Body frame x forward (v_f), y left (v_n), yaw rate
w; base radius R (centre to wheel contact, --base-radius, 0.10 m), wheel
radius r (--wheel-radius, 0.029 m). Wheel i sits at angle theta_i on the
base circle and rolls positively along the counter-clockwise tangent:

    wheel 1, theta 180 deg (rear):         r w1 = -v_n + R w
    wheel 2, theta -60 deg (front right):  r w2 =  v_f cos30 + v_n cos60 + R w
    wheel 3, theta +60 deg (front left):   r w3 = -v_f cos30 + v_n cos60 + R w

and its exact inverse, eq. 4.27 (forward kinematics, used for odometry):

    [v_f, v_n, w] = r/3 [0 sqrt3 -sqrt3; -2 1 1; 1/R 1/R 1/R] [w1 w2 w3]

Odometry: the encoder angles' change over the controller's own clock
(t_ms) gives the wheel speeds, eq. 4.27 the body velocity; it is rotated
into the world frame with the yaw at the middle of the step and
integrated (x, y, yaw).

Fusion with motion capture (--mocap, on by default when samples come):
mocap/<id> carries a RobotState from the mocap bridge. A complementary
filter: odometry predicts every step (smooth, drifts); each mocap sample
pulls the estimate towards the measurement by k = 1 - exp(-dt/tau), dt the
time since the previous mocap sample (at most 0.1 s), tau --mocap-tau-s
(0.2 s), on x, y, z and yaw (yaw through the wrapped difference). With
steady mocap the estimate follows it with time constant tau; with mocap
gone (none for 0.5 s) odometry carries on alone. The state is settled once
odometry runs (an encoder report came) or mocap is tracked.

Published at 50 Hz: RobotState kind Ugv, q, world velocity p, yaw, yaw rate,
battery from the controller (its B field) or None, link 1.0 (a wired
serial line), settled.

Serial protocol (motor controller <-> Pi), ASCII lines ending in "\\n",
115200 baud 8N1 (a pty ignores the rate):

    Pi -> controller
      W <w1> <w2> <w3>*<cs>     wheel speed setpoints, rad/s, decimal
      S*<cs>                    stop now: zero setpoints
    controller -> Pi
      E <a1> <a2> <a3> <t_ms>[ B<frac>]*<cs>
                                one reply to every W or S: the wheels'
                                accumulated encoder angles (rad, decimal),
                                the controller's clock (ms, wraps at 2^32),
                                optionally the battery as a fraction [0, 1]
      X <reason>*<cs>           a refused line (checksum, syntax) or
                                "X watchdog" when the watchdog stopped it

<cs> is two uppercase hex digits: the XOR of every byte of the line before
the "*" (NMEA style): "W 0.0000 0.0000 0.0000*69",
"E 0.0000 0.0000 0.0000 1200 B0.87*2B". A line with a bad checksum is refused (X) and
not applied. Heartbeat: the Pi sends W every control step (50 Hz), zeros
included; the controller zeroes its motors when no valid W has come for
250 ms (the watchdog), so a Pi that goes silent stops the robot. The Pi, in
turn, stops publishing a settled state when no E has come for 0.5 s.

`--sim` replaces the serial line and controller with an in-process base
(wheels follow their setpoints with a 50 ms lag); the stand-in
clients/python/ugv_motor_standin.py speaks the protocol over a pty, so the
serial path can be exercised without hardware. The serial port uses
pyserial when installed, else plain file IO on the tty (set raw).
"""

import argparse
import json
import math
import os
import signal
import sys
import threading
import time

import flockmesh_session
import flockmesh_wire as wire

RATE_HZ = 50.0
MOCAP_STALE_S = 0.5
ENCODER_STALE_S = 0.5
COS_30 = math.sqrt(3.0) / 2.0
SQRT_3 = math.sqrt(3.0)


# --- kinematics (agent/src/kinematics.rs) ----------------------------------

def omni_inverse(r, big_r, vf, vn, w):
    """Body velocity (v_f, v_n, w) -> wheel speeds [w1, w2, w3] (rad/s)."""
    rw = big_r * w
    return [(-vn + rw) / r, (vf * COS_30 + vn * 0.5 + rw) / r, (-vf * COS_30 + vn * 0.5 + rw) / r]


def omni_forward(r, big_r, wheels):
    """Eq. 4.27: wheel speeds -> body velocity (v_f, v_n, w)."""
    w1, w2, w3 = wheels
    return (r / 3.0 * (SQRT_3 * w2 - SQRT_3 * w3),
            r / 3.0 * (-2.0 * w1 + w2 + w3),
            r / (3.0 * big_r) * (w1 + w2 + w3))


def clamp_wheels(wheels, max_wheel):
    """All three scaled by one factor so none exceeds max_wheel."""
    top = max(abs(x) for x in wheels)
    if top <= max_wheel or top == 0.0:
        return list(wheels)
    k = max_wheel / top
    return [x * k for x in wheels]


def wrap(a):
    """An angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


# --- the serial protocol ---------------------------------------------------

def checksum(body: str) -> str:
    cs = 0
    for b in body.encode("ascii"):
        cs ^= b
    return f"{cs:02X}"


def frame(body: str) -> bytes:
    """A protocol line: body, '*', checksum, newline."""
    return f"{body}*{checksum(body)}\n".encode("ascii")


def unframe(line: bytes):
    """The body of a line whose checksum holds, else None."""
    try:
        text = line.decode("ascii").strip()
    except UnicodeDecodeError:
        return None
    body, star, cs = text.rpartition("*")
    if not star or cs.upper() != checksum(body):
        return None
    return body


def parse_report(body: str):
    """An `E a1 a2 a3 t_ms [Bfrac]` body -> (angles, t_ms, battery), or None."""
    parts = body.split()
    if len(parts) not in (5, 6) or parts[0] != "E":
        return None
    try:
        angles = [float(x) for x in parts[1:4]]
        t_ms = int(parts[4])
        battery = None
        if len(parts) == 6:
            if not parts[5].startswith("B"):
                return None
            battery = float(parts[5][1:])
            if not (math.isfinite(battery) and 0.0 <= battery <= 1.0):
                battery = None
    except ValueError:
        return None
    if not all(math.isfinite(a) for a in angles) or t_ms < 0:
        return None
    return angles, t_ms, battery


class SerialLink:
    """The motor controller over a serial line (pyserial, else raw tty IO)."""

    def __init__(self, port, baud=115200):
        self.buf = b""
        try:
            import serial  # noqa: PLC0415  (optional dependency)
            self.port = serial.Serial(port, baud, timeout=0)
            self._read = lambda: self.port.read(4096)
            self._write = self.port.write
            self._close = self.port.close
        except ImportError:
            import termios  # noqa: PLC0415
            import tty  # noqa: PLC0415
            fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(fd, termios.TCSANOW)

            def read():
                try:
                    return os.read(fd, 4096)
                except BlockingIOError:
                    return b""
            self._read = read
            self._write = lambda b: os.write(fd, b)
            self._close = lambda: os.close(fd)

    def send(self, wheels):
        if wheels is None:
            self._write(frame("S"))
        else:
            self._write(frame("W " + " ".join(f"{w:.4f}" for w in wheels)))

    def reports(self):
        """Every complete, valid E report received since the last call."""
        self.buf += self._read() or b""
        out = []
        while b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            body = unframe(line)
            if body is None:
                continue
            if body.startswith("X"):
                print(f"motor controller: {body}", file=sys.stderr)
                continue
            report = parse_report(body)
            if report is not None:
                out.append(report)
        return out

    def close(self):
        try:
            self.send(None)
        finally:
            self._close()


class SimBase:
    """An in-process stand-in for the controller and the base: wheels follow
    their setpoints with a 50 ms lag; the encoders integrate them."""

    def __init__(self, battery=None):
        self.angles = [0.0, 0.0, 0.0]
        self.speeds = [0.0, 0.0, 0.0]
        self.target = [0.0, 0.0, 0.0]
        self.battery = battery
        self.t0 = time.monotonic()
        self.last = self.t0
        self.pending = []

    def _advance(self):
        now = time.monotonic()
        dt, self.last = now - self.last, now
        a = min(1.0, dt / 0.05)
        self.speeds = [s + a * (t - s) for s, t in zip(self.speeds, self.target)]
        self.angles = [x + s * dt for x, s in zip(self.angles, self.speeds)]
        return int((now - self.t0) * 1000.0)

    def send(self, wheels):
        t_ms = self._advance()
        self.target = [0.0, 0.0, 0.0] if wheels is None else list(wheels)
        self.pending.append((list(self.angles), t_ms, self.battery))

    def reports(self):
        out, self.pending = self.pending, []
        return out

    def close(self):
        self.target = [0.0, 0.0, 0.0]


# --- the decisions ---------------------------------------------------------

class Bridge:
    """Commands in, wheel speeds out; encoder reports and mocap in, the
    state estimate out. No IO and no clock: times are handed in."""

    def __init__(self, own_id, stale_s=0.5, max_speed=0.5, max_wheel=8.0,
                 wheel_radius=0.029, base_radius=0.10, mocap_tau_s=0.2, start=(0.0, 0.0, 0.0),
                 yaw0=0.0):
        self.own_id = own_id
        self.stale_s = stale_s
        self.max_speed = max_speed
        self.max_wheel = max_wheel
        self.r, self.big_r = wheel_radius, base_radius
        self.tau = mocap_tau_s
        self.q = list(start)
        self.yaw = yaw0
        self.v_world = [0.0, 0.0, 0.0]
        self.yaw_rate = 0.0
        self.battery = None
        self.last_cmd = None
        self.last_cmd_at = None
        self.last_report = None  # (angles, t_ms)
        self.last_report_at = None
        self.last_mocap_at = None
        self.refused = {}
        self.mocap_samples = 0

    # commands
    def on_cmd(self, cmd, now):
        """Takes a decoded RobotCmd unless another sender's (not this robot's
        agent) or a replay within the live sequence; returns the refusal."""
        reason = None
        if cmd["header"]["sender"] != self.own_id:
            reason = "not from this robot's agent"
        elif (self.last_cmd is not None and now - self.last_cmd_at <= self.stale_s
              and cmd["header"]["seq"] <= self.last_cmd["header"]["seq"]):
            reason = "out of sequence"
        if reason is not None:
            self.refused[reason] = self.refused.get(reason, 0) + 1
            return reason
        self.last_cmd, self.last_cmd_at = cmd, now
        return None

    def wheels(self, now):
        """The wheel speeds to send now (rad/s), zeros when stopped."""
        cmd = self.last_cmd
        if cmd is None or now - self.last_cmd_at > self.stale_s or cmd["mode"] != "Track":
            return [0.0, 0.0, 0.0]
        sp = cmd["setpoint"]
        if sp["kind"] == "WheelSpeeds":
            return clamp_wheels(sp["rad_s"], self.max_wheel)
        vf, vn = sp["body"][0], sp["body"][1]
        speed = math.hypot(vf, vn)
        if speed > self.max_speed:
            vf, vn = vf * self.max_speed / speed, vn * self.max_speed / speed
        return clamp_wheels(omni_inverse(self.r, self.big_r, vf, vn, sp["yaw_rate_rad_s"]),
                            self.max_wheel)

    # odometry
    def on_report(self, angles, t_ms, battery, now):
        """Integrates one encoder report (eq. 4.27 in the world frame)."""
        if battery is not None:
            self.battery = battery
        prev, self.last_report = self.last_report, (angles, t_ms)
        self.last_report_at = now
        if prev is None:
            return
        dt = ((t_ms - prev[1]) % (1 << 32)) / 1000.0
        if dt <= 0.0 or dt > 1.0:
            return  # a gap: restart from this report
        speeds = [(a - b) / dt for a, b in zip(angles, prev[0])]
        vf, vn, w = omni_forward(self.r, self.big_r, speeds)
        mid = self.yaw + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        self.v_world = [c * vf - s * vn, s * vf + c * vn, 0.0]
        self.yaw_rate = w
        self.q[0] += self.v_world[0] * dt
        self.q[1] += self.v_world[1] * dt
        self.yaw = wrap(self.yaw + w * dt)

    # fusion
    def on_mocap(self, state, now):
        """Pulls the estimate towards a motion-capture sample."""
        dt = 0.1 if self.last_mocap_at is None else min(0.1, max(0.0, now - self.last_mocap_at))
        self.last_mocap_at = now
        self.mocap_samples += 1
        if self.mocap_samples == 1:
            k = 1.0  # the first fix replaces the dead-reckoned start
        else:
            k = 1.0 - math.exp(-dt / self.tau)
        for i in range(3):
            self.q[i] += k * (state["q"][i] - self.q[i])
        self.yaw = wrap(self.yaw + k * wrap(state["yaw_rad"] - self.yaw))

    def settled(self, now):
        odometry = self.last_report_at is not None and now - self.last_report_at <= ENCODER_STALE_S
        mocap = self.last_mocap_at is not None and now - self.last_mocap_at <= MOCAP_STALE_S
        return odometry or mocap


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="The serial protocol and the fusion are documented in "
                                        "clients/python/README-ugv.md.")
    ap.add_argument("--id", required=True, help="the robot's id (its agent's)")
    ap.add_argument("--fleet", default="default")
    ap.add_argument("--connect", required=True,
                    help="Zenoh endpoint of the agent or router, e.g. tls/localhost:7447")
    ap.add_argument("--serial", metavar="PORT", help="the motor controller's serial port")
    ap.add_argument("--baud", type=int, default=115200)
    ap.add_argument("--sim", action="store_true", help="in-process base instead of a controller")
    ap.add_argument("--start", default="0,0,0", help="initial position x,y,z (m) until mocap")
    ap.add_argument("--stale-s", type=float, default=0.5,
                    help="zero the wheels after this long without a command (s)")
    ap.add_argument("--max-speed", type=float, default=0.5, help="body speed limit (m/s)")
    ap.add_argument("--max-wheel-speed", type=float, default=8.0, help="wheel speed limit (rad/s)")
    ap.add_argument("--wheel-radius", type=float, default=0.029, help="r (m)")
    ap.add_argument("--base-radius", type=float, default=0.10, help="R, centre to wheel (m)")
    ap.add_argument("--no-mocap", action="store_true", help="ignore mocap/<id>")
    ap.add_argument("--mocap-tau-s", type=float, default=0.2,
                    help="the fusion's time constant towards mocap (s)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: never)")
    flockmesh_session.add_arguments(ap)
    args = ap.parse_args()
    if not wire.ID.fullmatch(args.id):
        print(f"--id {args.id!r}: not a Flockmesh id", file=sys.stderr)
        return 2
    for flag in ("stale_s", "max_speed", "max_wheel_speed", "wheel_radius", "base_radius",
                 "mocap_tau_s"):
        v = getattr(args, flag)
        if not (math.isfinite(v) and v > 0.0):
            print(f"--{flag.replace('_', '-')} {v}: must be finite and > 0", file=sys.stderr)
            return 2
    try:
        start = [float(x) for x in args.start.split(",")]
        if len(start) != 3 or not all(math.isfinite(x) for x in start):
            raise ValueError
    except ValueError:
        print(f"--start {args.start!r}: expected x,y,z", file=sys.stderr)
        return 2
    try:
        conf, _kind = flockmesh_session.client_config(args.connect, args)
    except flockmesh_session.Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.sim:
        base = SimBase()
    elif args.serial:
        base = SerialLink(args.serial, args.baud)
    else:
        print("give --serial PORT (a motor controller) or --sim", file=sys.stderr)
        return 2

    import zenoh  # noqa: PLC0415  (after the argument checks: --help needs no zenoh)

    bridge = Bridge(args.id, args.stale_s, args.max_speed, args.max_wheel_speed,
                    args.wheel_radius, args.base_radius, args.mocap_tau_s, start)
    lock = threading.Lock()
    rejected = [0]

    def on_cmd(sample):
        try:
            cmd = wire.decode_robot_cmd(sample.payload.to_bytes())
        except ValueError:
            rejected[0] += 1
            return
        with lock:
            bridge.on_cmd(cmd, time.monotonic())

    def on_mocap(sample):
        try:
            state = wire.decode_robot_state(sample.payload.to_bytes())
        except ValueError:
            rejected[0] += 1
            return
        with lock:
            bridge.on_mocap(state, time.monotonic())

    prefix = f"flockmesh/{wire.WIRE_VERSION}/{args.fleet}"
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    subs = [session.declare_subscriber(f"{prefix}/robot/{args.id}/cmd", on_cmd)]
    if not args.no_mocap:
        subs.append(session.declare_subscriber(f"{prefix}/mocap/{args.id}", on_mocap))
    pub = session.declare_publisher(f"{prefix}/robot/{args.id}/state")
    period = 1.0 / RATE_HZ
    begin = time.monotonic()
    seq = 0
    def terminate(_signum, _frame):
        raise KeyboardInterrupt  # systemd's stop: zero the wheels on the way out

    signal.signal(signal.SIGTERM, terminate)
    try:
        while args.seconds <= 0 or time.monotonic() - begin < args.seconds:
            now = time.monotonic()
            with lock:
                wheels = bridge.wheels(now)
            base.send(wheels)  # every step: the controller's heartbeat
            reports = base.reports()
            with lock:
                for angles, t_ms, battery in reports:
                    bridge.on_report(angles, t_ms, battery, now)
                msg = wire.encode_robot_state(
                    args.id, seq + 1, time.time_ns(), "Ugv", bridge.q, bridge.v_world,
                    bridge.yaw, bridge.yaw_rate, battery=bridge.battery, link=1.0,
                    settled=bridge.settled(now))
            seq += 1
            pub.put(msg)
            time.sleep(max(0.0, period - (time.monotonic() - now)))
    except KeyboardInterrupt:
        pass
    finally:
        base.close()
        for s in subs:
            s.undeclare()
        pub.undeclare()
        session.close()
    print(json.dumps({"final_q": bridge.q, "final_yaw": bridge.yaw, "refused": bridge.refused,
                      "rejected": rejected[0], "mocap_samples": bridge.mocap_samples}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
