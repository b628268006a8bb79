"""A stand-in motor controller for ugv_bridge.py, over a pseudo-terminal.

    python3 clients/python/ugv_motor_standin.py --link /tmp/ugv1.tty [--battery 0.9]
    python3 clients/python/ugv_bridge.py --id ugv1 --serial /tmp/ugv1.tty ...

Opens a pty (os.openpty), points --link (a symbolic link) at its terminal
side, and speaks the serial protocol of ugv_bridge.py on its controller
side, so the bridge's real serial path runs without hardware:

  * `W <w1> <w2> <w3>*<cs>` sets the wheel setpoints (rad/s); `S*<cs>`
    zeroes them; each is answered by one `E <a1> <a2> <a3> <t_ms>[ B<b>]*<cs>`
    with the accumulated encoder angles (rad) and its clock (ms);
  * a line with a bad checksum or syntax is answered `X checksum` /
    `X syntax` and not applied;
  * the watchdog: no valid line for --watchdog-ms (250 ms) zeroes the
    setpoints (reported once as `X watchdog`).

The wheels follow their setpoints with a first-order lag (--lag-s, 50 ms).
Stops after --seconds (0: never) or on SIGTERM/SIGINT, and prints a JSON
summary (lines taken, refused, watchdog trips) on stdout.
"""

import argparse
import json
import os
import select
import signal
import sys
import termios
import time
import tty

import ugv_bridge as proto


class Motors:
    """Three wheels with a first-order lag and their encoders."""

    def __init__(self, lag_s):
        self.lag_s = lag_s
        self.target = [0.0, 0.0, 0.0]
        self.speeds = [0.0, 0.0, 0.0]
        self.angles = [0.0, 0.0, 0.0]

    def advance(self, dt):
        a = 1.0 if self.lag_s <= 0.0 else min(1.0, dt / self.lag_s)
        self.speeds = [s + a * (t - s) for s, t in zip(self.speeds, self.target)]
        self.angles = [x + s * dt for x, s in zip(self.angles, self.speeds)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--link", required=True, help="where to put a symbolic link to the pty")
    ap.add_argument("--battery", type=float, help="report this battery fraction (B field)")
    ap.add_argument("--watchdog-ms", type=float, default=250.0)
    ap.add_argument("--lag-s", type=float, default=0.05)
    ap.add_argument("--seconds", type=float, default=0.0)
    args = ap.parse_args()

    master, slave = os.openpty()
    tty.setraw(slave, termios.TCSANOW)  # no echo, no line editing: bytes as sent
    tmp = args.link + ".tmp"
    if os.path.lexists(tmp):
        os.unlink(tmp)
    os.symlink(os.ttyname(slave), tmp)
    os.replace(tmp, args.link)  # the link appears complete or not at all

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    motors = Motors(args.lag_s)
    t0 = last = last_valid = time.monotonic()
    tripped = False
    counts = {"taken": 0, "refused": 0, "watchdog": 0}
    buf = b""

    def reply(body):
        os.write(master, proto.frame(body))

    while not stop and (args.seconds <= 0 or time.monotonic() - t0 < args.seconds):
        ready, _, _ = select.select([master], [], [], 0.01)
        now = time.monotonic()
        motors.advance(now - last)
        last = now
        if ready:
            try:
                buf += os.read(master, 4096)
            except OSError:
                buf = b""  # the other side is not open (yet)
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            body = proto.unframe(line)
            if body is None:
                counts["refused"] += 1
                reply("X checksum")
                continue
            parts = body.split()
            try:
                if parts == ["S"]:
                    motors.target = [0.0, 0.0, 0.0]
                elif len(parts) == 4 and parts[0] == "W":
                    wheels = [float(x) for x in parts[1:]]
                    if not all(abs(w) < 1e6 for w in wheels):
                        raise ValueError
                    motors.target = wheels
                else:
                    raise ValueError
            except ValueError:
                counts["refused"] += 1
                reply("X syntax")
                continue
            counts["taken"] += 1
            last_valid, tripped = now, False
            t_ms = int((now - t0) * 1000.0) % (1 << 32)
            angles = " ".join(f"{a:.6f}" for a in motors.angles)
            battery = "" if args.battery is None else f" B{args.battery:.3f}"
            reply(f"E {angles} {t_ms}{battery}")
        if not tripped and (now - last_valid) * 1000.0 > args.watchdog_ms:
            motors.target = [0.0, 0.0, 0.0]
            tripped = True
            counts["watchdog"] += 1
            try:
                reply("X watchdog")
            except OSError:
                pass
    os.close(master)
    os.close(slave)
    if os.path.islink(args.link):
        os.unlink(args.link)
    print(json.dumps({**counts, "angles": motors.angles}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
