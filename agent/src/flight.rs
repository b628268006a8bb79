//! Flight phases (DESIGN §10): on the ground → taking off → flying (the
//! law) → landing → landed, plus holding, and the low-battery rendezvous
//! with a UGV.
//!
//! Why a pure core of its own: the same decision ("does this robot run the
//! law now, or climb, hold, descend, or sit still?") must be taken by the
//! pure runner, by the lockstep and realtime mesh agents and on a robot,
//! from the same inputs, so a lockstep run stays byte-identical to the pure
//! one and a field run does what the simulation showed. [`Flight::order`]
//! takes the mission station's orders, [`Flight::step`] is called once per
//! control step before the law and returns the [`Guidance`] for the step.
//!
//! Take-off and landing are vertical: the robot is held on the vertical
//! line through where it was told (a proportional pull back onto it), and
//! every guided velocity still goes through the safety filter, so robots
//! 0.3–0.4 m apart on the floor stay apart. A UAV that is not `flying`
//! does not count in the others' lattice (the pose carries its phase);
//! the safety filter counts every robot whatever its phase.
//!
//! Low battery: a `flying` or `taking_off` UAV whose battery falls below
//! `low_battery` leaves the formation (phase `rendezvous`): it goes down to
//! the transit height (under the formation), flies over the nearest UGV it
//! hears and lands on its deck. The nearest UGV is the one every runner can
//! name from what it has at that step (the poses of the step), so lockstep
//! and pure agree; in a clustered fleet it is the UGV that follows the
//! UAV's cluster. With no UGV heard it lands where it is. A UGV holds still
//! while a UAV is in rendezvous near it or sits on its deck.
//!
//! A UGV has no vertical phases: it is `flying` (driving, its law runs) or
//! `holding`; take-off and land are not for it.

use flockmesh_schemas::{FlightOrder, FlightPhase, NotReady};
use serde::{Deserialize, Serialize};

use crate::law::Vec3;
use crate::robot::RobotKind;

/// The numbers of the flight phases. Every field has a default
/// ([`FlightParams::default`]); `[flight]` in an agent file or a scenario
/// overrides them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightParams {
    /// A UAV that starts at or below this height (m) starts on the ground.
    pub ground_z_m: f64,
    /// The floor's height (m): where a landing ends.
    pub floor_z_m: f64,
    /// Take-off climb rate (m/s).
    pub climb_m_s: f64,
    /// Landing descent rate (m/s).
    pub descend_m_s: f64,
    /// Proportional gain (1/s) of the pull onto the vertical line and onto
    /// a target height.
    pub gain: f64,
    /// A take-off ends within this of its height (m).
    pub arrive_m: f64,
    /// A landing ends within this above its floor or deck (m).
    pub touchdown_m: f64,
    /// Below this battery fraction a UAV will not take off, and a flying
    /// one leaves for a UGV's deck.
    pub low_battery: f64,
    /// Below this link quality a UAV will not take off.
    pub min_link: f64,
    /// A UGV's deck, above the UGV's own position (m).
    pub deck_z_m: f64,
    /// Rendezvous: the height (m) a UAV crosses to its UGV at, under the
    /// formation (it climbs no higher than it is).
    pub transit_z_m: f64,
    /// Rendezvous: the horizontal error (m) within which a UAV descends
    /// onto the deck.
    pub align_m: f64,
    /// A UGV holds still while a UAV in rendezvous is within this
    /// horizontal distance (m), or one has landed on its deck.
    pub hold_radius_m: f64,
}

impl Default for FlightParams {
    fn default() -> Self {
        FlightParams {
            ground_z_m: 0.05,
            floor_z_m: 0.0,
            climb_m_s: 0.5,
            descend_m_s: 0.3,
            gain: 1.5,
            arrive_m: 0.05,
            touchdown_m: 0.03,
            low_battery: 0.2,
            min_link: 0.5,
            deck_z_m: 0.15,
            transit_z_m: 0.5,
            align_m: 0.05,
            hold_radius_m: 1.0,
        }
    }
}

impl FlightParams {
    /// Checks every field; the error names it (`<prefix>.<field>`) and the
    /// value.
    pub fn validate(&self, prefix: &str) -> Result<(), FlightParamError> {
        let bad = |name: &str, value: f64, requirement: &str| FlightParamError {
            field: format!("{prefix}.{name}"),
            value,
            requirement: requirement.to_owned(),
        };
        let positive = [
            ("climb_m_s", self.climb_m_s),
            ("descend_m_s", self.descend_m_s),
            ("gain", self.gain),
            ("arrive_m", self.arrive_m),
            ("touchdown_m", self.touchdown_m),
            ("align_m", self.align_m),
            ("hold_radius_m", self.hold_radius_m),
            ("transit_z_m", self.transit_z_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0 && v <= 1e4) {
                return Err(bad(name, v, "must be > 0 and at most 1e4"));
            }
        }
        for (name, v) in [
            ("ground_z_m", self.ground_z_m),
            ("floor_z_m", self.floor_z_m),
            ("deck_z_m", self.deck_z_m),
        ] {
            if !(v.is_finite() && v.abs() <= 1e4) {
                return Err(bad(name, v, "must be finite and within ±1e4 m"));
            }
        }
        for (name, v) in [
            ("low_battery", self.low_battery),
            ("min_link", self.min_link),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(name, v, "must be a fraction in [0, 1]"));
            }
        }
        if self.ground_z_m < self.floor_z_m {
            return Err(bad(
                "ground_z_m",
                self.ground_z_m,
                &format!("must not be below {prefix}.floor_z_m ({})", self.floor_z_m),
            ));
        }
        Ok(())
    }
}

/// A `[flight]` value out of its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {requirement}")]
pub struct FlightParamError {
    /// The field, e.g. `flight.climb_m_s`.
    pub field: String,
    /// Its value.
    pub value: f64,
    /// What it must satisfy.
    pub requirement: String,
}

/// What the control step does this period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Guidance {
    /// Run the law.
    Law,
    /// Fly this world velocity (m/s), through the safety filter and the
    /// limits, instead of the law.
    Velocity(Vec3),
    /// The same, descending to land: the geofence's floor does not stop
    /// it (the fence keeps a flying robot in its box; a landing robot is
    /// going below it, to the floor or a deck).
    Land(Vec3),
    /// Motors off, no motion (on the floor or a deck).
    Idle,
}

/// Why the phase changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Why {
    /// A flight order.
    Order,
    /// A take-off reached its height, a landing its floor or deck.
    Reached,
    /// The battery fell below the low fraction.
    BatteryLow,
}

/// One phase change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Change {
    /// The phase before.
    pub from: FlightPhase,
    /// The phase now.
    pub to: FlightPhase,
    /// Why.
    pub why: Why,
}

/// What an order did.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The phase changed.
    Changed(Change),
    /// The order does not apply in this phase (landing a landed robot,
    /// a take-off for a UGV): nothing changed.
    Ignored,
    /// A take-off refused: the robot is not ready (and the order is not
    /// forced), or the height is outside the geofence.
    Refused(Refusal),
}

/// Why a take-off was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// Not ready, for these reasons.
    NotReady(Vec<NotReady>),
    /// `height_m` is outside the geofence's z range.
    Height {
        /// The asked height (m).
        height_m: f64,
        /// The fence's z range (m).
        min: f64,
        /// The fence's z range (m).
        max: f64,
    },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::NotReady(r) => {
                let names: Vec<&str> = r.iter().map(|r| r.as_str()).collect();
                write!(f, "not ready: {}", names.join(", "))
            }
            Refusal::Height { height_m, min, max } => write!(
                f,
                "Flight.order.Takeoff.height_m {height_m} is outside the geofence's z range [{min}, {max}]"
            ),
        }
    }
}

/// What a step sees of the fleet, for the phases that need it.
#[derive(Clone, Copy, Debug)]
pub struct Surroundings<'a> {
    /// Own measured position (m).
    pub q: Vec3,
    /// Own battery fraction, if the robot reports one.
    pub battery: Option<f64>,
    /// The UGVs heard: id and position, sorted by id.
    pub ugvs: &'a [(&'a str, Vec3)],
    /// The UAVs heard with their phase (a UGV's hold for a rendezvous).
    pub uavs: &'a [(Vec3, FlightPhase)],
}

/// One robot's flight: its phase and what it is flying to.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    kind: RobotKind,
    params: FlightParams,
    phase: FlightPhase,
    /// The phase `resume` returns to.
    resume_to: FlightPhase,
    /// Take-off: the point to climb to; holding: where to stay; landing:
    /// the point on the floor below.
    anchor: Vec3,
    /// Rendezvous: the UGV, its last known position, and the transit
    /// height.
    rendezvous: Option<(String, Vec3, f64)>,
    /// Holding from a take-off or a landing: its anchor on resume.
    resume_anchor: Option<Vec3>,
}

impl Flight {
    /// A robot starting at `q`: a UAV at or below `ground_z_m` starts on
    /// the ground, any other robot flying.
    pub fn new(kind: RobotKind, params: FlightParams, q: Vec3) -> Self {
        let phase = match kind {
            RobotKind::Uav if q.z <= params.ground_z_m => FlightPhase::Ground,
            _ => FlightPhase::Flying,
        };
        Flight {
            kind,
            params,
            phase,
            resume_to: phase,
            anchor: q,
            rendezvous: None,
            resume_anchor: None,
        }
    }

    /// The phase.
    pub fn phase(&self) -> FlightPhase {
        self.phase
    }

    /// The parameters.
    pub fn params(&self) -> &FlightParams {
        &self.params
    }

    /// Why this robot could not take off now: `has_state` (a fresh own
    /// state), the robot's `settled`, battery and link.
    pub fn not_ready(
        &self,
        has_state: bool,
        settled: bool,
        battery: Option<f64>,
        link: Option<f64>,
    ) -> Vec<NotReady> {
        let mut out = Vec::new();
        if !has_state {
            out.push(NotReady::NoState);
        }
        if has_state && !settled {
            out.push(NotReady::NotSettled);
        }
        if battery.is_some_and(|b| b < self.params.low_battery) {
            out.push(NotReady::BatteryLow);
        }
        if link.is_some_and(|l| l < self.params.min_link) {
            out.push(NotReady::LinkPoor);
        }
        out
    }

    fn change(&mut self, to: FlightPhase, why: Why) -> Outcome {
        let from = self.phase;
        self.phase = to;
        Outcome::Changed(Change { from, to, why })
    }

    /// An order at own position `q`. `not_ready` is what
    /// [`Flight::not_ready`] says now; `z_range` the geofence's z range.
    pub fn order(
        &mut self,
        order: &FlightOrder,
        force: bool,
        q: Vec3,
        not_ready: &[NotReady],
        z_range: Option<(f64, f64)>,
    ) -> Outcome {
        use FlightPhase as P;
        match (self.kind, order, self.phase) {
            (RobotKind::Ugv, FlightOrder::Hold, P::Flying) => {
                self.resume_to = P::Flying;
                self.anchor = q;
                self.change(P::Holding, Why::Order)
            }
            (RobotKind::Ugv, FlightOrder::Resume, P::Holding) => self.change(P::Flying, Why::Order),
            (RobotKind::Ugv, _, _) => Outcome::Ignored,
            (RobotKind::Uav, FlightOrder::Takeoff { height_m }, P::Ground | P::Landed) => {
                let h = *height_m;
                if let Some((min, max)) = z_range {
                    if !(min..=max).contains(&h) {
                        return Outcome::Refused(Refusal::Height {
                            height_m: h,
                            min,
                            max,
                        });
                    }
                }
                if !force && !not_ready.is_empty() {
                    return Outcome::Refused(Refusal::NotReady(not_ready.to_vec()));
                }
                self.anchor = Vec3::new(q.x, q.y, h);
                self.change(P::TakingOff, Why::Order)
            }
            (RobotKind::Uav, FlightOrder::Land, P::TakingOff | P::Flying) => {
                self.anchor = Vec3::new(q.x, q.y, self.params.floor_z_m);
                self.change(P::Landing, Why::Order)
            }
            (RobotKind::Uav, FlightOrder::Land, P::Holding) => {
                // Land from a hold: the hold is over.
                self.rendezvous = None;
                self.anchor = Vec3::new(q.x, q.y, self.params.floor_z_m);
                self.change(P::Landing, Why::Order)
            }
            (
                RobotKind::Uav,
                FlightOrder::Hold,
                p @ (P::TakingOff | P::Flying | P::Landing | P::Rendezvous),
            ) => {
                self.resume_to = p;
                // Take-off and landing resume on the vertical line where
                // the hold caught them, to the same height or floor.
                self.resume_anchor = match p {
                    P::TakingOff | P::Landing => Some(Vec3::new(q.x, q.y, self.anchor.z)),
                    _ => None,
                };
                self.anchor = q;
                self.change(P::Holding, Why::Order)
            }
            (RobotKind::Uav, FlightOrder::Resume, P::Holding) => {
                let to = self.resume_to;
                if let Some(a) = self.resume_anchor.take() {
                    self.anchor = a;
                }
                self.change(to, Why::Order)
            }
            (RobotKind::Uav, _, _) => Outcome::Ignored,
        }
    }

    /// The step's guidance at `now` (see the module docs); the phase may
    /// change on the way (a take-off reaching its height, a landing its
    /// floor, a low battery).
    pub fn step(&mut self, at: &Surroundings<'_>) -> (Guidance, Option<Change>) {
        use FlightPhase as P;
        let q = at.q;
        let low = at.battery.is_some_and(|b| b < self.params.low_battery);
        let mut change = None;
        if self.kind == RobotKind::Uav && low && matches!(self.phase, P::TakingOff | P::Flying) {
            change = Some(self.begin_rendezvous(at));
        }
        let g = self.params.gain;
        let guidance = match (self.kind, self.phase) {
            (_, P::Ground | P::Landed) => Guidance::Idle,
            (RobotKind::Ugv, P::Holding) => Guidance::Velocity(Vec3::zeros()),
            (RobotKind::Ugv, _) => match self.ugv_must_wait(at) {
                true => Guidance::Velocity(Vec3::zeros()),
                false => Guidance::Law,
            },
            (RobotKind::Uav, P::Flying) => Guidance::Law,
            (RobotKind::Uav, P::Holding) => Guidance::Velocity((self.anchor - q) * g),
            (RobotKind::Uav, P::TakingOff) => {
                let mut v = (self.anchor - q) * g;
                v.z = v.z.clamp(-self.params.descend_m_s, self.params.climb_m_s);
                if (self.anchor.z - q.z).abs() < self.params.arrive_m {
                    change = change.or(Some(Change {
                        from: P::TakingOff,
                        to: P::Flying,
                        why: Why::Reached,
                    }));
                    self.phase = P::Flying;
                    Guidance::Law
                } else {
                    Guidance::Velocity(v)
                }
            }
            (RobotKind::Uav, P::Landing) => self.descend(q, self.anchor, &mut change),
            (RobotKind::Uav, P::Rendezvous) => self.rendezvous_step(at, &mut change),
        };
        // Two changes in one step (a low battery on the floor: landing,
        // then landed) report as one, from the first phase to the last.
        let change = change.map(|c| Change {
            to: self.phase,
            ..c
        });
        (guidance, change)
    }

    /// Down onto `target` (its z is the floor or the deck): the pull onto
    /// the vertical line and a capped descent; landed within
    /// `touchdown_m`.
    fn descend(&mut self, q: Vec3, target: Vec3, change: &mut Option<Change>) -> Guidance {
        let g = self.params.gain;
        if q.z - target.z < self.params.touchdown_m {
            *change = change.or(Some(Change {
                from: self.phase,
                to: FlightPhase::Landed,
                why: Why::Reached,
            }));
            self.phase = FlightPhase::Landed;
            self.rendezvous = None;
            return Guidance::Idle;
        }
        let mut v = (target - q) * g;
        v.z = v.z.clamp(-self.params.descend_m_s, self.params.climb_m_s);
        Guidance::Land(v)
    }

    /// Leaves the formation for the nearest UGV heard (ties: the smaller
    /// id), or lands where it is without one.
    fn begin_rendezvous(&mut self, at: &Surroundings<'_>) -> Change {
        let from = self.phase;
        let q = at.q;
        let horizontal = |p: Vec3| ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt();
        let nearest = at.ugvs.iter().min_by(|a, b| {
            horizontal(a.1)
                .total_cmp(&horizontal(b.1))
                .then(a.0.cmp(b.0))
        });
        match nearest {
            Some((id, p)) => {
                let transit =
                    q.z.min(self.params.transit_z_m.max(p.z + self.params.deck_z_m));
                self.rendezvous = Some(((*id).to_owned(), *p, transit));
                self.phase = FlightPhase::Rendezvous;
            }
            None => {
                self.anchor = Vec3::new(q.x, q.y, self.params.floor_z_m);
                self.phase = FlightPhase::Landing;
            }
        }
        Change {
            from,
            to: self.phase,
            why: Why::BatteryLow,
        }
    }

    /// Rendezvous: down to the transit height, across to above the deck,
    /// down onto it.
    fn rendezvous_step(&mut self, at: &Surroundings<'_>, change: &mut Option<Change>) -> Guidance {
        let q = at.q;
        let Some((id, last, transit)) = self.rendezvous.clone() else {
            return self.descend(q, self.anchor, change);
        };
        // Follow the UGV while it is heard; else its last position.
        let ugv = at
            .ugvs
            .iter()
            .find(|(u, _)| *u == id)
            .map_or(last, |(_, p)| *p);
        self.rendezvous = Some((id, ugv, transit));
        let deck = Vec3::new(ugv.x, ugv.y, ugv.z + self.params.deck_z_m);
        let e_xy = Vec3::new(deck.x - q.x, deck.y - q.y, 0.0);
        let g = self.params.gain;
        if e_xy.norm() <= self.params.align_m {
            return self.descend(q, deck, change);
        }
        let mut v = e_xy * g;
        let dz = transit - q.z;
        v.z = (dz * g).clamp(-self.params.descend_m_s, self.params.climb_m_s);
        if dz.abs() > 0.1 {
            // Reach the transit height before crossing.
            v.x = 0.0;
            v.y = 0.0;
        }
        Guidance::Velocity(v)
    }

    /// A UGV waits while a UAV in rendezvous is within `hold_radius_m`
    /// horizontally, or a landed one sits on its deck.
    fn ugv_must_wait(&self, at: &Surroundings<'_>) -> bool {
        let q = at.q;
        let p = &self.params;
        at.uavs.iter().any(|(u, phase)| {
            let d = ((u.x - q.x).powi(2) + (u.y - q.y).powi(2)).sqrt();
            match phase {
                FlightPhase::Rendezvous => d < p.hold_radius_m,
                FlightPhase::Landed => {
                    d < 2.0 * p.align_m.max(0.1) && u.z > q.z + p.deck_z_m - 2.0 * p.touchdown_m
                }
                _ => false,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use FlightPhase as P;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    fn uav_on_floor() -> Flight {
        Flight::new(RobotKind::Uav, FlightParams::default(), v(0.0, 0.0, 0.0))
    }

    fn alone(q: Vec3, battery: Option<f64>) -> Surroundings<'static> {
        Surroundings {
            q,
            battery,
            ugvs: &[],
            uavs: &[],
        }
    }

    fn takeoff(h: f64) -> FlightOrder {
        FlightOrder::Takeoff { height_m: h }
    }

    #[test]
    fn a_uav_on_the_floor_stays_there_until_told_and_a_uav_in_the_air_flies() {
        let mut f = uav_on_floor();
        assert_eq!(f.phase(), P::Ground);
        assert_eq!(f.step(&alone(v(0.0, 0.0, 0.0), None)).0, Guidance::Idle);
        let up = Flight::new(RobotKind::Uav, FlightParams::default(), v(0.0, 0.0, 1.0));
        assert_eq!(up.phase(), P::Flying);
        let ugv = Flight::new(RobotKind::Ugv, FlightParams::default(), v(0.0, 0.0, 0.0));
        assert_eq!(ugv.phase(), P::Flying);
    }

    #[test]
    fn a_take_off_climbs_vertically_then_hands_over_to_the_law() {
        let mut f = uav_on_floor();
        let o = f.order(&takeoff(1.0), false, v(0.3, -0.2, 0.0), &[], None);
        assert!(matches!(
            o,
            Outcome::Changed(Change {
                from: P::Ground,
                to: P::TakingOff,
                why: Why::Order
            })
        ));
        // On the line: straight up at the climb rate.
        let (g, c) = f.step(&alone(v(0.3, -0.2, 0.0), None));
        assert_eq!(c, None);
        assert_eq!(g, Guidance::Velocity(v(0.0, 0.0, 0.5)));
        // Drifted off the line: pulled back, still climbing.
        let Guidance::Velocity(w) = f.step(&alone(v(0.4, -0.2, 0.5), None)).0 else {
            panic!("a take-off is guided");
        };
        assert!(w.x < 0.0 && w.y.abs() < 1e-12 && w.z > 0.0, "{w:?}");
        // Within arrive_m of the height: flying, the law runs.
        let (g, c) = f.step(&alone(v(0.3, -0.2, 0.97), None));
        assert_eq!(g, Guidance::Law);
        assert_eq!(c.map(|c| (c.to, c.why)), Some((P::Flying, Why::Reached)));
    }

    #[test]
    fn a_take_off_is_refused_when_not_ready_unless_forced_and_outside_the_fence() {
        let mut f = uav_on_floor();
        let not_ready = f.not_ready(true, false, Some(0.1), Some(0.3));
        assert_eq!(
            not_ready,
            vec![
                NotReady::NotSettled,
                NotReady::BatteryLow,
                NotReady::LinkPoor
            ]
        );
        assert_eq!(
            f.not_ready(false, false, None, None),
            vec![NotReady::NoState]
        );
        let q = v(0.0, 0.0, 0.0);
        let o = f.order(&takeoff(1.0), false, q, &not_ready, None);
        assert_eq!(o, Outcome::Refused(Refusal::NotReady(not_ready.clone())));
        assert_eq!(f.phase(), P::Ground);
        let o = f.order(&takeoff(3.0), true, q, &not_ready, Some((0.0, 2.5)));
        let Outcome::Refused(r @ Refusal::Height { .. }) = o else {
            panic!("{o:?}");
        };
        assert!(r.to_string().contains("height_m 3"), "{r}");
        assert!(matches!(
            f.order(&takeoff(1.0), true, q, &not_ready, Some((0.0, 2.5))),
            Outcome::Changed(_)
        ));
    }

    #[test]
    fn hold_keeps_the_position_and_resume_returns_to_the_phase_held_from() {
        let mut f = uav_on_floor();
        f.order(&takeoff(1.0), false, v(0.0, 0.0, 0.0), &[], None);
        f.order(&FlightOrder::Hold, false, v(0.0, 0.0, 0.4), &[], None);
        assert_eq!(f.phase(), P::Holding);
        let Guidance::Velocity(w) = f.step(&alone(v(0.1, 0.0, 0.5), None)).0 else {
            panic!("a hold is guided");
        };
        assert!(
            w.x < 0.0 && w.z < 0.0,
            "pulled back to where it held: {w:?}"
        );
        f.order(&FlightOrder::Resume, false, v(0.1, 0.0, 0.5), &[], None);
        assert_eq!(f.phase(), P::TakingOff);
        // The take-off resumes to its height, on the line where it held.
        let Guidance::Velocity(w) = f.step(&alone(v(0.0, 0.0, 0.5), None)).0 else {
            panic!("still taking off");
        };
        assert!(w.z > 0.0 && w.x.abs() < 1e-12, "{w:?}");
        // Orders that do not apply change nothing.
        assert_eq!(
            f.order(&FlightOrder::Resume, false, v(0.0, 0.0, 0.5), &[], None),
            Outcome::Ignored
        );
    }

    #[test]
    fn a_landing_descends_on_its_line_and_stops_the_motors_at_the_floor() {
        let mut f = Flight::new(RobotKind::Uav, FlightParams::default(), v(1.0, 1.0, 1.0));
        f.order(&FlightOrder::Land, false, v(1.0, 1.0, 1.0), &[], None);
        assert_eq!(f.phase(), P::Landing);
        assert_eq!(
            f.step(&alone(v(1.0, 1.0, 1.0), None)).0,
            Guidance::Land(v(0.0, 0.0, -0.3))
        );
        let (g, c) = f.step(&alone(v(1.0, 1.0, 0.02), None));
        assert_eq!(g, Guidance::Idle);
        assert_eq!(c.map(|c| c.to), Some(P::Landed));
        assert_eq!(
            f.order(&FlightOrder::Land, false, v(1.0, 1.0, 0.0), &[], None),
            Outcome::Ignored
        );
    }

    #[test]
    fn low_battery_sends_a_uav_to_the_nearest_ugv_deck() {
        let mut f = Flight::new(RobotKind::Uav, FlightParams::default(), v(0.0, 0.0, 1.0));
        let ugvs = [("ugv1", v(3.0, 0.0, 0.0)), ("ugv2", v(1.0, 1.0, 0.0))];
        let at = |q: Vec3| Surroundings {
            q,
            battery: Some(0.19),
            ugvs: &ugvs,
            uavs: &[],
        };
        let (g, c) = f.step(&at(v(0.0, 0.0, 1.0)));
        assert_eq!(
            c.map(|c| (c.to, c.why)),
            Some((P::Rendezvous, Why::BatteryLow))
        );
        // First down to the transit height, not across.
        let Guidance::Velocity(w) = g else { panic!() };
        assert!(w.x == 0.0 && w.y == 0.0 && w.z < 0.0, "{w:?}");
        // At the transit height: across towards ugv2 (the nearer).
        let Guidance::Velocity(w) = f.step(&at(v(0.0, 0.0, 0.5))).0 else {
            panic!()
        };
        assert!(w.x > 0.0 && w.y > 0.0, "{w:?}");
        // Over its deck: down onto it, and landed there.
        let Guidance::Land(w) = f.step(&at(v(1.0, 1.0, 0.5))).0 else {
            panic!()
        };
        assert!(w.z < 0.0);
        let (g, c) = f.step(&at(v(1.0, 1.0, 0.16)));
        assert_eq!((g, c.map(|c| c.to)), (Guidance::Idle, Some(P::Landed)));
        // A take-off forced on a low battery does not fly: the low-battery
        // rule still holds, and with no UGV it lands where it is (at once,
        // on the floor).
        let mut f = uav_on_floor();
        f.order(
            &takeoff(1.0),
            true,
            v(0.0, 0.0, 0.0),
            &[NotReady::BatteryLow],
            None,
        );
        let (g, c) = f.step(&alone(v(0.0, 0.0, 0.0), Some(0.1)));
        assert_eq!((g, c.map(|c| c.to)), (Guidance::Idle, Some(P::Landed)));
        // With no UGV it lands where it is.
        let mut f = Flight::new(RobotKind::Uav, FlightParams::default(), v(0.0, 0.0, 1.0));
        let (_, c) = f.step(&alone(v(0.0, 0.0, 1.0), Some(0.1)));
        assert_eq!(c.map(|c| c.to), Some(P::Landing));
    }

    #[test]
    fn a_ugv_holds_still_for_a_rendezvous_and_ignores_take_off() {
        let mut f = Flight::new(RobotKind::Ugv, FlightParams::default(), v(0.0, 0.0, 0.0));
        assert_eq!(
            f.order(&takeoff(1.0), false, v(0.0, 0.0, 0.0), &[], None),
            Outcome::Ignored
        );
        let coming = [(v(0.5, 0.0, 0.5), P::Rendezvous)];
        let far = [(v(3.0, 0.0, 0.5), P::Rendezvous)];
        let on_deck = [(v(0.05, 0.0, 0.16), P::Landed)];
        let on_floor = [(v(0.05, 0.0, 0.0), P::Landed)];
        for (uavs, waits) in [
            (&coming, true),
            (&far, false),
            (&on_deck, true),
            (&on_floor, false),
        ] {
            let at = Surroundings {
                q: v(0.0, 0.0, 0.0),
                battery: None,
                ugvs: &[],
                uavs,
            };
            let g = f.step(&at).0;
            assert_eq!(g == Guidance::Velocity(Vec3::zeros()), waits, "{uavs:?}");
        }
        f.order(&FlightOrder::Hold, false, v(0.0, 0.0, 0.0), &[], None);
        assert_eq!(f.phase(), P::Holding);
    }

    #[test]
    fn bad_parameters_name_the_field_and_the_value() {
        let p = FlightParams {
            climb_m_s: -1.0,
            ..FlightParams::default()
        };
        let e = p.validate("flight").unwrap_err();
        assert_eq!(
            e.to_string(),
            "flight.climb_m_s = -1: must be > 0 and at most 1e4"
        );
        let p = FlightParams {
            low_battery: 1.5,
            ..FlightParams::default()
        };
        assert_eq!(
            p.validate("flight").unwrap_err().field,
            "flight.low_battery"
        );
    }
}
