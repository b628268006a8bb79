"""Decode Flockmesh wire messages (postcard) in Python.

The layout is documented in schemas/README.md; this module follows it and
is what tests/tests/python_client.rs runs against a live fleet. It covers
the messages an outside tool most often reads: Pose and Assignment.
"""

import math
import re
import struct

ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
WIRE_VERSION = "v6"


class Reader:
    def __init__(self, data: bytes):
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        if n > len(self.data) - self.pos:
            raise ValueError("unexpected end of input")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def varint(self) -> int:  # unsigned LEB128, canonical, <= 64 bits
        value = 0
        for i in range(10):
            b = self.take(1)[0]
            value |= (b & 0x7F) << (7 * i)
            if not b & 0x80:
                if i > 0 and b == 0:
                    raise ValueError("overlong varint")
                if value >= 1 << 64:
                    raise ValueError("varint overflows u64")
                return value
        raise ValueError("varint longer than 10 bytes")

    def f64(self) -> float:
        (v,) = struct.unpack("<d", self.take(8))
        if not math.isfinite(v):
            raise ValueError("non-finite float")
        return v

    def vec3(self) -> list:
        return [self.f64(), self.f64(), self.f64()]

    def string(self) -> str:
        return self.take(self.varint()).decode("utf-8")

    def ident(self) -> str:
        s = self.string()
        if not ID.fullmatch(s):
            raise ValueError(f"bad id {s!r}")
        return s

    def variant(self, names: tuple) -> str:
        tag = self.varint()
        if tag >= len(names):
            raise ValueError(f"unknown variant tag {tag}")
        return names[tag]

    def end(self) -> None:
        if self.pos != len(self.data):
            raise ValueError(f"{len(self.data) - self.pos} trailing bytes")


def header(r: Reader) -> dict:
    sender = r.ident()
    seq = r.varint()
    stamp = (r.variant(("Tick", "UnixNanos")), r.varint())
    return {"sender": sender, "seq": seq, "stamp": stamp}


PHASES = ("Ground", "TakingOff", "Flying", "Holding", "Landing", "Rendezvous", "Landed")
FLIGHT_ORDERS = ("Takeoff", "Land", "Hold", "Resume")


def decode_pose(payload: bytes) -> dict:
    r = Reader(payload)
    pose = {
        "header": header(r),
        "kind": r.variant(("Uav", "Ugv")),
        "q": r.vec3(),
        "p": r.vec3(),
        "yaw_rad": r.f64(),
        "phase": r.variant(PHASES),
    }
    r.end()
    return pose


def _option_f64(r: "Reader"):
    tag = r.varint()
    if tag == 0:
        return None
    if tag != 1:
        raise ValueError(f"bad option tag {tag}")
    return r.f64()


def decode_robot_state(payload: bytes) -> dict:
    r = Reader(payload)
    out = {
        "header": header(r),
        "kind": r.variant(("Uav", "Ugv")),
        "q": r.vec3(),
        "p": r.vec3(),
        "yaw_rad": r.f64(),
        "yaw_rate_rad_s": r.f64(),
        "battery": _option_f64(r),
        "link": _option_f64(r),
    }
    settled = r.varint()
    if settled > 1:
        raise ValueError(f"bad bool {settled}")
    out["settled"] = bool(settled)
    r.end()
    return out


def decode_flight(payload: bytes) -> dict:
    r = Reader(payload)
    out = {"header": header(r), "order": r.variant(FLIGHT_ORDERS)}
    if out["order"] == "Takeoff":
        out["height_m"] = r.f64()
    out["ids"] = [r.ident() for _ in range(r.varint())]
    force = r.varint()
    if force > 1:
        raise ValueError(f"bad bool {force}")
    out["force"] = bool(force)
    r.end()
    return out


CMD_MODES = ("Track", "Hold", "Stop")


def decode_robot_cmd(payload: bytes) -> dict:
    r = Reader(payload)
    out = {"header": header(r), "tick": r.varint(), "mode": r.variant(CMD_MODES)}
    kind = r.variant(("Velocity", "WheelSpeeds"))
    if kind == "Velocity":
        out["setpoint"] = {"kind": kind, "world": r.vec3(), "body": r.vec3(), "yaw_rate_rad_s": r.f64()}
    else:
        out["setpoint"] = {"kind": kind, "rad_s": r.vec3()}
    r.end()
    return out


class Writer:
    """The encoding side of Reader (postcard: LEB128 varints, LE floats)."""

    def __init__(self):
        self.out = bytearray()

    def varint(self, v: int) -> "Writer":
        if not 0 <= v < 1 << 64:
            raise ValueError(f"varint out of range: {v}")
        while True:
            b = v & 0x7F
            v >>= 7
            self.out.append(b | (0x80 if v else 0))
            if not v:
                return self

    def f64(self, v: float) -> "Writer":
        if not math.isfinite(v):
            raise ValueError(f"non-finite float {v}")
        self.out += struct.pack("<d", v)
        return self

    def vec3(self, v) -> "Writer":
        for x in v:
            self.f64(float(x))
        return self

    def ident(self, s: str) -> "Writer":
        if not ID.fullmatch(s):
            raise ValueError(f"bad id {s!r}")
        b = s.encode("utf-8")
        self.varint(len(b))
        self.out += b
        return self


def _fraction(name: str, v):
    if v is not None and not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise ValueError(f"{name} must be a fraction in [0, 1], got {v}")
    return v


def encode_robot_state(sender: str, seq: int, unix_nanos: int, kind: str, q, p, yaw_rad: float,
                       yaw_rate_rad_s: float, battery=None, link=None, settled: bool = True) -> bytes:
    """A RobotState (v5 and later): battery and link are fractions in [0, 1] or None."""
    w = Writer().ident(sender).varint(seq).varint(1).varint(unix_nanos)
    w.varint(("Uav", "Ugv").index(kind)).vec3(q).vec3(p).f64(yaw_rad).f64(yaw_rate_rad_s)
    for name, v in (("battery", battery), ("link", link)):
        v = _fraction(name, v)
        if v is None:
            w.varint(0)
        else:
            w.varint(1).f64(float(v))
    w.varint(1 if settled else 0)
    return bytes(w.out)


def encode_flight(sender: str, seq: int, unix_nanos: int, order: str, height_m=None, ids=(), force=False) -> bytes:
    """A Flight order: order is Takeoff (with height_m), Land, Hold or Resume."""
    w = Writer().ident(sender).varint(seq).varint(1).varint(unix_nanos)
    w.varint(FLIGHT_ORDERS.index(order))
    if order == "Takeoff":
        if height_m is None or not (math.isfinite(height_m) and height_m > 0):
            raise ValueError(f"height_m must be > 0, got {height_m}")
        w.f64(float(height_m))
    ids = sorted(set(ids))
    w.varint(len(ids))
    for i in ids:
        w.ident(i)
    w.varint(1 if force else 0)
    return bytes(w.out)


def decode_assignment(payload: bytes) -> dict:
    r = Reader(payload)
    out = {"header": header(r), "term": r.varint(), "leader": r.ident(), "clusters": []}
    for _ in range(r.varint()):
        ugv = r.ident()
        centre = r.vec3()
        members = [r.ident() for _ in range(r.varint())]
        out["clusters"].append({"ugv": ugv, "centre": centre, "members": members})
    r.end()
    return out
