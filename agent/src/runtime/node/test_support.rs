//! Inputs, times and a one-line view of outputs, shared by the node's
//! tests.

use std::time::Duration;

use flockmesh_schemas::{
    encode, AgentId, Estop, Header, Keys, Message, Pose, RobotKind as WireKind, RobotState,
    Setpoint, SimClock, Stamp,
};

use super::*;

pub(super) const UNIX0: u64 = 1_700_000_000_000_000_000;

pub(super) fn at(ms: u64) -> Now {
    Now {
        mono: Duration::from_millis(ms),
        unix_nanos: UNIX0 + ms * 1_000_000,
    }
}

pub(super) fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

pub(super) fn keys() -> Keys {
    Keys::new(&"t".parse().unwrap())
}

pub(super) fn realtime(extra: &str) -> Node {
    let toml = format!(
        "id = \"uav1\"\nkind = \"uav\"\nfleet = \"t\"\nrate_hz = 50.0\n\
         hold_after_s = 0.5\nstop_after_s = 2.0\n{extra}\n[limits]\nmax_speed = 1.0\n"
    );
    Node::new(AgentConfig::from_toml(&toml).unwrap(), at(0)).unwrap()
}

pub(super) fn lockstep(extra: &str) -> Node {
    let toml = format!(
        "id = \"uav1\"\nkind = \"uav\"\nfleet = \"t\"\ntiming = \"lockstep\"\n\
         lockstep_timeout_s = 5.0\n{extra}\n[limits]\nmax_speed = 1.0\n"
    );
    Node::new(AgentConfig::from_toml(&toml).unwrap(), at(0)).unwrap()
}

pub(super) fn input<M: Message>(source: Source, key: String, msg: &M) -> Input {
    Input::Sample {
        source,
        key,
        bytes: encode(msg).unwrap(),
    }
}

pub(super) fn state(seq: u64, stamp: Stamp, q: [f64; 3]) -> Input {
    let s = RobotState {
        header: Header::new(id("uav1"), seq, stamp),
        kind: WireKind::Uav,
        q,
        p: [0.0; 3],
        yaw_rad: 0.0,
        yaw_rate_rad_s: 0.0,
        battery: None,
        link: None,
        settled: true,
    };
    input(Source::State, keys().robot_state(&id("uav1")), &s)
}

pub(super) fn pose_msg(who: &str, seq: u64, stamp: Stamp, q: [f64; 3]) -> Pose {
    Pose {
        header: Header::new(id(who), seq, stamp),
        kind: WireKind::Uav,
        q,
        p: [0.0; 3],
        yaw_rad: 0.0,
        phase: flockmesh_schemas::FlightPhase::Flying,
    }
}

pub(super) fn pose(who: &str, seq: u64, stamp: Stamp, q: [f64; 3]) -> Input {
    input(
        Source::Pose,
        keys().pose(&id(who)),
        &pose_msg(who, seq, stamp, q),
    )
}

pub(super) fn clock(tick: u64, roster: &[&str]) -> Input {
    let c = SimClock {
        header: Header::new(id("simbridge"), tick + 1, Stamp::Tick(tick)),
        tick,
        dt_s: 0.02,
        t_s: tick as f64 * 0.02,
        roster: roster.iter().map(|r| id(r)).collect(),
        cells: Vec::new(),
    };
    input(Source::Clock, keys().sim_clock(), &c)
}

pub(super) fn estop(engaged: bool, seq: u64) -> Input {
    let e = Estop {
        header: Header::new(id("station"), seq, Stamp::UnixNanos(seq)),
        engaged,
        reason: "test".into(),
    };
    input(Source::Estop, keys().estop(), &e)
}

/// One line per output: what a reader of the log would want to see.
pub(super) fn brief(outs: &[Output]) -> Vec<String> {
    outs.iter()
        .map(|o| match o {
            Output::Pose(p) => format!("pose #{} {:?}", p.header.seq, p.header.stamp),
            Output::Telemetry(t) => format!(
                "telemetry #{} {:?} neighbours {:?}",
                t.header.seq,
                t.mode,
                t.neighbours.iter().map(AgentId::as_str).collect::<Vec<_>>()
            ),
            Output::Assignment(a) => format!("assignment {:?} by {}", a.header.stamp, a.leader),
            Output::Command(c) => format!("cmd #{} {:?} tick {}", c.header.seq, c.mode, c.tick),
            Output::Event(Event::ModeChange(t)) => format!("mode {:?} -> {:?}", t.from, t.to),
            Output::Event(e) => format!("{e:?}"),
        })
        .collect()
}

pub(super) fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| (*s).to_owned()).collect()
}

pub(super) fn world_velocity(outs: &[Output]) -> [f64; 3] {
    outs.iter()
        .find_map(|o| match o {
            Output::Command(c) => match c.setpoint {
                Setpoint::Velocity { world, .. } => Some(world),
                _ => None,
            },
            _ => None,
        })
        .expect("a velocity command")
}
