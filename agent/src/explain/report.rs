//! The report of one replayed step: every term, the neighbours and
//! obstacles behind it, and the command ([`explain`]).

use super::*;

/// A vector with its norm, for display.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VecView {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// Euclidean norm.
    pub norm: f64,
}

impl From<Vec3> for VecView {
    /// Adding 0.0 turns a negative zero into 0 so reports do not show `-0`.
    fn from(v: Vec3) -> Self {
        VecView {
            x: v.x + 0.0,
            y: v.y + 0.0,
            z: v.z + 0.0,
            norm: v.norm(),
        }
    }
}

/// Each term, the total, and the limited command `u`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TermsView {
    /// Formation gradient.
    pub grad: VecView,
    /// Velocity consensus.
    pub cons: VecView,
    /// Integral.
    pub int: VecView,
    /// Obstacles.
    pub beta: VecView,
    /// Navigation.
    pub gamma: VecView,
    /// Orientation.
    pub delta: VecView,
    /// Sum before limits.
    pub total: VecView,
    /// After limits (UAV: acceleration; UGV: velocity).
    pub u: VecView,
}

/// The gains that shape this step, resolved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DerivedView {
    /// `r_α = ‖r‖σ`.
    pub r_alpha: f64,
    /// `d_β = ‖d_obs‖σ`.
    pub d_beta: f64,
    /// Gradient gain used (eq. 7.1 when adaptive).
    pub c1_alpha_effective: f64,
}

/// One obstacle in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObstacleView {
    /// Index in the snapshot.
    pub index: usize,
    /// `"sphere"` or `"wall"`.
    pub kind: &'static str,
    /// β-agent position.
    pub q_hat: Triple,
    /// β-agent velocity.
    pub p_hat: Triple,
    /// The agent is inside (or on) a sphere.
    pub inside: bool,
    /// `‖q̂ − q_i‖` (m).
    pub distance: f64,
    /// Within `r_obs`.
    pub in_range: bool,
    /// `φ_β`.
    pub phi_beta: f64,
    /// `b_ik`.
    pub b_ik: f64,
}

/// The command in both frames.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CommandView {
    /// World frame (m/s).
    pub world_velocity: VecView,
    /// Body frame (m/s).
    pub body_velocity: VecView,
    /// The safety filter's correction of the world setpoint (m/s): zero
    /// when it did not act (docs/safety.md).
    pub safe: VecView,
    /// The filter found no safe command and braked.
    pub safety_infeasible: bool,
}

/// Everything `explain` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Explanation {
    /// Agent id.
    pub id: String,
    /// Agent kind.
    pub kind: RobotKind,
    /// Step length (s).
    pub dt: f64,
    /// Resolved gains.
    pub gains: Gains,
    /// Derived values.
    pub derived: DerivedView,
    /// The terms.
    pub terms: TermsView,
    /// Neighbours, sorted by id.
    pub neighbours: Vec<NeighbourReport>,
    /// Ids used, in summation order.
    pub neighbours_used: Vec<String>,
    /// Obstacles, in snapshot order.
    pub obstacles: Vec<ObstacleView>,
    /// Orientation term inputs, when a reference is given.
    pub orientation: Option<OrientationReport>,
    /// The product law: the sphere navigation was routed around.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub route: Option<crate::law::route::Route>,
    /// The command.
    pub command: CommandView,
    /// Controller state before the step.
    pub state_before: ControllerState,
    /// Controller state after the step.
    pub state_after: ControllerState,
}

pub(super) fn triple(v: &Vec3) -> Triple {
    [v.x, v.y, v.z]
}

/// Runs one `Controller::step` on the snapshot and gathers the report.
pub fn explain(snapshot: &Snapshot) -> Result<Explanation, ExplainError> {
    let prepared = prepare(snapshot)?;
    let state_before = prepared.controller.state().clone();
    // The step needs the controller mutably while the input borrows the
    // rest of `prepared`, so it runs on a copy.
    let mut controller = prepared.controller.clone();
    let (out, report): (StepOutput, LawReport) = controller
        .step_with_report(&prepared.input(snapshot), snapshot.dt)
        .map_err(|e| ExplainError::Law(snapshot_field(e)))?;
    let t = out.terms;
    let Command {
        world_velocity,
        body_velocity,
    } = out.command;
    let obstacles = report
        .obstacles
        .iter()
        .map(|o| ObstacleView {
            index: o.index,
            kind: match prepared.obstacles[o.index] {
                Obstacle::Sphere { .. } => "sphere",
                Obstacle::Wall { .. } => "wall",
            },
            q_hat: triple(&o.beta_agent.q_hat),
            p_hat: triple(&o.beta_agent.p_hat),
            inside: o.beta_agent.inside,
            distance: o.distance,
            in_range: o.in_range,
            phi_beta: o.phi_beta,
            b_ik: o.b_ik,
        })
        .collect();
    Ok(Explanation {
        id: snapshot.agent.id.clone(),
        kind: snapshot.agent.kind,
        dt: snapshot.dt,
        gains: controller.gains().clone(),
        derived: DerivedView {
            r_alpha: report.r_alpha,
            d_beta: report.d_beta,
            c1_alpha_effective: report.c1_alpha_effective,
        },
        terms: TermsView {
            grad: t.grad.into(),
            cons: t.cons.into(),
            int: t.int.into(),
            beta: t.beta.into(),
            gamma: t.gamma.into(),
            delta: t.delta.into(),
            total: t.total.into(),
            u: out.u.into(),
        },
        neighbours: report.neighbours,
        neighbours_used: out
            .neighbours_used
            .iter()
            .map(|id| id.to_string())
            .collect(),
        obstacles,
        orientation: report.orientation,
        route: report.route,
        command: CommandView {
            world_velocity: world_velocity.into(),
            body_velocity: body_velocity.into(),
            safe: out.safety.correction.into(),
            safety_infeasible: out.safety.infeasible,
        },
        state_before,
        state_after: controller.state().clone(),
    })
}
