//! One agent's control terms (DESIGN.md §3) and, on request, the numbers
//! behind them (for `flockmesh-agent explain` and telemetry).
//!
//! Choices this module makes, stated once:
//! - **Neighbours.** A candidate is used when `‖q_j − q_i‖ < r` (Euclidean,
//!   strict). A candidate with the agent's own id is skipped. Sums run in
//!   the order given; the caller sorts (the [`crate::step`] controller
//!   sorts by id).
//! - **Integral.** `I ← I + e_i·dt` first, then `int = c3α I` with the
//!   updated `I`, so a step's own error already counts (the same for UAV
//!   and UGV). The state is written only when the whole step succeeds.
//! - **Obstacles.** Used when `‖q̂ − q_i‖ < r_obs`, or always when the
//!   agent is inside a sphere. Inside, the repulsion is the mirror image of
//!   the outside one (it points outwards), with the σ-depth clamped to
//!   `hβ·d_β`, the end of the bump's flat part, so the push never weakens
//!   as the agent goes deeper (see [`super::obstacle`]).
//! - **Adaptive gain (eq. 7.1).** With `adaptive_decay = b`, the gradient
//!   gain is `c1α (1−b)^x` where `x` is the Euclidean distance
//!   `‖q̂_k − q_i‖` from the agent to the nearest β-agent among the
//!   obstacles in range (0 inside a sphere), and `x = r_obs` when none is
//!   in range, so the gain
//!   is continuous as an obstacle enters the range. Only the gradient uses
//!   it; `c2α` stays as resolved.
//! - **Orientation.** `q_c` is the centroid of the agent and its used
//!   neighbours; the orientation agent must be the agent itself or a used
//!   neighbour, else δ = 0 (it cannot be seen). If the orientation agent
//!   sits at `q_c` the angle is undefined and δ = 0. `t̂_i` is
//!   `ẑ × (q_i − q_c) / ‖q_i − q_c‖` (full 3D norm, as written), zero when
//!   the agent is within 1e-12 m of `q_c`.
//! - **Single integrator (UGV).** `u = grad + int + c1β Σ φ_β n̂ − c1γ
//!   (q_i − q_r)` (σ1 of it in the "sigma" form) `+ δ`; `cons` is zero and
//!   `beta`/`gamma` hold only their position parts. Under the product law
//!   `cons` is the neighbours' velocity fed forward (see [`super::lattice`]).

pub use super::report::{
    LawReport, NeighbourReport, NeighbourStatus, ObstacleReport, OrientationReport,
};
use super::sigma::{bump, phi_alpha, phi_beta, sigma1_vec, sigma_norm_of_squared, wrap_angle};
use super::{
    Dynamics, Formation, Gains, Law, LawError, LawInput, LawOutput, LawState, NavigationForm,
    Neighbour, Obstacle, Terms, Vec3,
};

fn check_vec(v: &Vec3, field: impl FnOnce() -> String) -> Result<(), LawError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(LawError::NonFinite { field: field() })
    }
}

/// The inputs shared by [`compute_terms`] and the controller, neighbours by
/// reference so the controller can sort without cloning.
pub(crate) struct CoreInput<'a> {
    pub id: &'a str,
    pub q: Vec3,
    pub p: Vec3,
    pub neighbours: &'a [&'a Neighbour],
    pub obstacles: &'a [Obstacle],
    pub goal: Option<&'a super::Goal>,
    pub orientation: Option<&'a super::OrientationRef>,
}

/// Rejects any NaN/inf input, a bad obstacle or a bad `dt`, naming the field.
pub(crate) fn validate(input: &CoreInput, state: &LawState, dt: f64) -> Result<(), LawError> {
    check_vec(&input.q, || "q".into())?;
    check_vec(&input.p, || "p".into())?;
    for n in input.neighbours {
        check_vec(&n.q, || format!("neighbours[{}].q", n.id))?;
        check_vec(&n.p, || format!("neighbours[{}].p", n.id))?;
    }
    for (k, o) in input.obstacles.iter().enumerate() {
        o.validate(k)?;
    }
    if let Some(g) = input.goal {
        check_vec(&g.q_r, || "goal.q_r".into())?;
        check_vec(&g.p_r, || "goal.p_r".into())?;
    }
    if let Some(o) = input.orientation {
        if !o.reference_rad.is_finite() {
            return Err(LawError::NonFinite {
                field: "orientation.reference_rad".into(),
            });
        }
    }
    check_vec(&state.integral, || "state.integral".into())?;
    if !dt.is_finite() {
        return Err(LawError::NonFinite { field: "dt".into() });
    }
    if dt <= 0.0 {
        return Err(LawError::Invalid {
            field: "dt".into(),
            value: dt,
            requirement: "must be > 0",
        });
    }
    Ok(())
}

/// What a law's α part hands the rest of the step (either law).
pub(crate) struct AlphaSums {
    /// The gradient before `c1α`: the thesis's `e_i = Σ φ_α n_ij`, the
    /// product law's `d·Σ f(s) n̂_ij`.
    pub gradient: Vec3,
    /// The consensus before `c2α`: `Σ a_ij (p_j − p_i)` or `Σ w_ij (p_j − p_i)`.
    pub consensus: Vec3,
    /// The product law, single integrator: the weighted mean of the used
    /// neighbours' velocities `Σ w_ij p_j / Σ w_ij` (zero otherwise).
    pub feedforward: Vec3,
    /// This agent's position plus the used neighbours' (for the centroid).
    pub q_sum: Vec3,
    /// Position of the orientation agent, if it is this agent or was used.
    pub q_oa: Option<Vec3>,
    /// The neighbours used, in input order.
    pub used: Vec<std::sync::Arc<str>>,
}

/// The thesis's α sums.
fn thesis_alpha(
    gains: &Gains,
    formation: &Formation,
    input: &CoreInput,
    orientation_agent: Option<&str>,
    mut report: Option<&mut LawReport>,
) -> Result<AlphaSums, LawError> {
    let eps = gains.epsilon;
    let r_alpha = gains.r_alpha();
    let q = input.q;
    let p = input.p;
    let mut e_i = Vec3::zeros();
    let mut cons_sum = Vec3::zeros();
    let mut q_sum = q;
    let mut used = Vec::with_capacity(input.neighbours.len());
    let mut q_oa = if orientation_agent == Some(input.id) {
        Some(q)
    } else {
        None
    };
    for n in input.neighbours {
        let diff = n.q - q;
        let n2 = diff.norm_squared();
        let distance = n2.sqrt();
        let sigma_distance = sigma_norm_of_squared(n2, eps);
        let is_self = *n.id == *input.id;
        let in_range = distance < gains.r;
        if is_self || !in_range {
            if let Some(rep) = report.as_deref_mut() {
                rep.neighbours.push(NeighbourReport::unused(
                    &n.id,
                    distance,
                    sigma_distance,
                    formation.try_desired_distance(gains, input.id, &n.id).ok(),
                    is_self,
                ));
            }
            continue;
        }
        let d_ij = formation.try_desired_distance(gains, input.id, &n.id)?;
        let d_alpha = super::sigma::sigma_norm_scalar(d_ij, eps);
        let phi_a = phi_alpha(
            sigma_distance,
            r_alpha,
            d_alpha,
            gains.h_alpha,
            gains.a,
            gains.b,
        );
        // n_ij = σ_ε(q_j − q_i), sharing the square root with the σ-norm.
        let n_ij = diff / (1.0 + eps * n2).sqrt();
        let a_ij = bump(sigma_distance / r_alpha, gains.h_alpha);
        e_i += phi_a * n_ij;
        cons_sum += a_ij * (n.p - p);
        q_sum += n.q;
        if orientation_agent == Some(&*n.id) {
            q_oa = Some(n.q);
        }
        used.push(n.id.clone());
        if let Some(rep) = report.as_deref_mut() {
            rep.neighbours.push(NeighbourReport {
                id: n.id.to_string(),
                distance,
                sigma_distance,
                desired_distance: Some(d_ij),
                phi_alpha: phi_a,
                a_ij,
                status: NeighbourStatus::Used,
                skeleton_edge: None,
            });
        }
    }

    Ok(AlphaSums {
        gradient: e_i,
        consensus: cons_sum,
        feedforward: Vec3::zeros(),
        q_sum,
        q_oa,
        used,
    })
}

/// The law proper. Inputs must have passed [`validate`]. Returns the terms,
/// the updated integral and the ids used; fills `report` when given.
pub(crate) fn evaluate(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    input: &CoreInput,
    integral: Vec3,
    dt: f64,
    mut report: Option<&mut LawReport>,
) -> Result<(Terms, Vec3, Vec<std::sync::Arc<str>>), LawError> {
    let eps = gains.epsilon;
    let r_alpha = gains.r_alpha();
    let d_beta = gains.d_beta();
    let q = input.q;
    let p = input.p;

    // α: formation gradient, consensus, integral error.
    let orientation_agent = input.orientation.map(|o| o.agent.as_str());
    let AlphaSums {
        gradient: e_i,
        consensus: cons_sum,
        feedforward,
        q_sum,
        q_oa,
        used,
    } = match gains.law {
        Law::Thesis => thesis_alpha(
            gains,
            formation,
            input,
            orientation_agent,
            report.as_deref_mut(),
        )?,
        Law::Flockmesh => super::lattice::alpha(
            gains,
            formation,
            dynamics,
            input,
            orientation_agent,
            report.as_deref_mut().map(|r| &mut r.neighbours),
        )?,
    };

    // β: obstacles.
    let mut beta_grad = Vec3::zeros();
    let mut beta_damp = Vec3::zeros();
    let mut nearest_obstacle: Option<f64> = None;
    for (k, obstacle) in input.obstacles.iter().enumerate() {
        let ba = obstacle.beta_agent(&q, &p);
        let diff = ba.q_hat - q;
        let n2 = diff.norm_squared();
        let distance = n2.sqrt();
        let sigma_distance = sigma_norm_of_squared(n2, eps);
        // An agent inside a sphere is always in range of it.
        let in_range = ba.inside || distance < gains.r_obs;
        let (mut phi_b, mut b_ik) = (0.0, 0.0);
        if in_range {
            // Outside: n̂ = σ_ε(q̂ − q_i) points at the obstacle and φ_β < 0
            // pushes away. Inside: the mirror image, a separation pointing
            // inwards whose σ-length is the depth clamped to hβ·d_β.
            let (separation, z) = if ba.inside {
                let depth = sigma_distance.min(gains.h_beta * d_beta);
                // Inverse σ-norm: s = √(z(εz + 2)).
                let length = (depth * (eps * depth + 2.0)).sqrt();
                let dir = if distance > 0.0 {
                    -diff / distance
                } else {
                    Vec3::zeros()
                };
                (dir * length, depth)
            } else {
                (diff, sigma_distance)
            };
            let n_hat = super::sigma::sigma_grad(&separation, eps);
            phi_b = phi_beta(z, d_beta, gains.h_beta);
            b_ik = bump(z / d_beta, gains.h_beta);
            beta_grad += phi_b * n_hat;
            beta_damp += b_ik * (ba.p_hat - p);
            let gap = if ba.inside { 0.0 } else { distance };
            nearest_obstacle = Some(nearest_obstacle.map_or(gap, |m: f64| m.min(gap)));
        }
        if let Some(rep) = report.as_deref_mut() {
            rep.obstacles.push(ObstacleReport {
                index: k,
                beta_agent: ba,
                distance,
                sigma_distance,
                in_range,
                phi_beta: phi_b,
                b_ik,
            });
        }
    }

    let c1_alpha = match gains.adaptive_decay {
        None => gains.c1_alpha,
        Some(b) => {
            let x = nearest_obstacle.unwrap_or(gains.r_obs).min(gains.r_obs);
            gains.c1_alpha * (1.0 - b).powf(x)
        }
    };

    // The product law integrates nothing (its c3α is 0 by default too).
    let integral_after = match gains.law {
        Law::Thesis => integral + e_i * dt,
        Law::Flockmesh => integral,
    };
    let double = dynamics == Dynamics::DoubleIntegrator;

    let grad = c1_alpha * e_i;
    // A UGV under the product law: its neighbours' (its cluster's) velocity
    // fed forward, so it follows a moving cluster without lagging.
    let cons = match (double, gains.law) {
        (true, _) => gains.c2_alpha * cons_sum,
        (false, Law::Thesis) => Vec3::zeros(),
        (false, Law::Flockmesh) => feedforward,
    };
    let int = gains.c3_alpha * integral_after;
    let beta = if double {
        gains.c1_beta * beta_grad + gains.c2_beta * beta_damp
    } else {
        gains.c1_beta * beta_grad
    };

    // γ: navigation.
    let gamma = match input.goal {
        None => Vec3::zeros(),
        Some(goal) => {
            // The product law steers the centre of what this robot sees
            // (itself and its used neighbours), not the robot: robots that
            // see the same neighbourhood get the same pull, so the goal
            // moves the flock instead of squeezing it.
            let dq = match gains.law {
                Law::Thesis => q - goal.q_r,
                Law::Flockmesh => {
                    let centre = q_sum / (used.len() as f64 + 1.0);
                    // Around a sphere on the path (super::route).
                    let route = super::route::for_flock(gains, input, &centre, &goal.q_r);
                    if let Some(rep) = report.as_deref_mut() {
                        rep.route = route;
                    }
                    let target = route.map_or(goal.q_r, |r| r.waypoint);
                    centre - target
                }
            };
            let position = match gains.navigation {
                NavigationForm::Linear => -gains.c1_gamma * dq,
                NavigationForm::Sigma => -gains.c1_gamma * sigma1_vec(&dq),
            };
            if double {
                position - gains.c2_gamma * (p - goal.p_r)
            } else {
                position
            }
        }
    };

    // δ: orientation.
    let mut delta = Vec3::zeros();
    if let Some(orientation) = input.orientation {
        let centroid = q_sum / (used.len() as f64 + 1.0);
        let from_centre = q - centroid;
        let radius = from_centre.norm();
        let tangent = if radius > 1e-12 {
            Vec3::new(-from_centre.y, from_centre.x, 0.0) / radius
        } else {
            Vec3::zeros()
        };
        let mut delta_c = None;
        let mut error = None;
        if let Some(q_oa) = q_oa {
            let f = q_oa - centroid;
            if f.x.hypot(f.y) > 1e-12 {
                let dc = f.y.atan2(f.x);
                let alpha = wrap_angle(orientation.reference_rad - dc);
                delta = gains.c1_delta * alpha * tangent;
                delta_c = Some(dc);
                error = Some(alpha);
            }
        }
        if let Some(rep) = report.as_deref_mut() {
            rep.orientation = Some(OrientationReport {
                centroid,
                agent_visible: q_oa.is_some(),
                delta_c_rad: delta_c,
                error_rad: error,
                tangent,
            });
        }
    }

    let total = grad + cons + int + beta + gamma + delta;
    if !total.iter().all(|c| c.is_finite()) || !integral_after.iter().all(|c| c.is_finite()) {
        // Only reachable with hand-made, unvalidated gains or formations.
        return Err(LawError::NonFinite {
            field: "terms.total".into(),
        });
    }
    if let Some(rep) = report {
        rep.r_alpha = r_alpha;
        rep.d_beta = d_beta;
        rep.c1_alpha_effective = c1_alpha;
        rep.e_i = e_i;
        rep.integral_before = integral;
        rep.integral_after = integral_after;
    }
    let terms = Terms {
        grad,
        cons,
        int,
        beta,
        gamma,
        delta,
        total,
    };
    Ok((terms, integral_after, used))
}

/// Pure: every term of DESIGN §3 for one agent, integral state advanced by
/// `dt`. Neighbours and obstacles are summed in the order given.
///
/// Any NaN or infinite input, an invalid obstacle or `dt ≤ 0` gives
/// [`LawError`] naming the field, and `state` is left untouched.
pub fn compute_terms(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    input: &LawInput,
    state: &mut LawState,
    dt: f64,
) -> Result<LawOutput, LawError> {
    run(gains, formation, dynamics, input, state, dt, None)
}

/// [`compute_terms`], also returning the numbers behind each term
/// (distances, φ_α, a_ij, β-agents, the orientation angle). It allocates a
/// report per call, so the control loop uses [`compute_terms`].
pub fn compute_terms_with_report(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    input: &LawInput,
    state: &mut LawState,
    dt: f64,
) -> Result<(LawOutput, LawReport), LawError> {
    let mut report = LawReport::default();
    let out = run(
        gains,
        formation,
        dynamics,
        input,
        state,
        dt,
        Some(&mut report),
    )?;
    Ok((out, report))
}

fn run(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    input: &LawInput,
    state: &mut LawState,
    dt: f64,
    report: Option<&mut LawReport>,
) -> Result<LawOutput, LawError> {
    let refs: Vec<&Neighbour> = input.neighbours.iter().collect();
    let core = CoreInput {
        id: input.id,
        q: input.q,
        p: input.p,
        neighbours: &refs,
        obstacles: input.obstacles,
        goal: input.goal,
        orientation: input.orientation,
    };
    validate(&core, state, dt)?;
    let (terms, integral, neighbours_used) = evaluate(
        gains,
        formation,
        dynamics,
        &core,
        state.integral,
        dt,
        report,
    )?;
    state.integral = integral;
    Ok(LawOutput {
        terms,
        neighbours_used,
    })
}

#[cfg(test)]
mod tests {
    use super::super::sigma::{phi, sigma_norm_scalar};
    use super::*;
    use approx::assert_relative_eq;

    fn nb(id: &str, q: Vec3, p: Vec3) -> Neighbour {
        Neighbour {
            id: id.into(),
            q,
            p,
        }
    }

    fn input<'a>(q: Vec3, p: Vec3, neighbours: &'a [Neighbour]) -> LawInput<'a> {
        LawInput {
            id: "a",
            q,
            p,
            neighbours,
            obstacles: &[],
            goal: None,
            orientation: None,
        }
    }

    #[test]
    fn two_agents_at_d_have_zero_gradient() {
        let g = Gains::thesis();
        let ns = [nb("b", Vec3::new(0.5, 0.0, 0.0), Vec3::zeros())];
        let mut st = LawState::default();
        let out = compute_terms(
            &g,
            &Formation::Lattice,
            Dynamics::DoubleIntegrator,
            &input(Vec3::zeros(), Vec3::zeros(), &ns),
            &mut st,
            0.02,
        )
        .unwrap();
        assert!(out.terms.grad.norm() < 1e-15, "{:?}", out.terms.grad);
        assert!(out.terms.int.norm() < 1e-15);
        assert_eq!(out.neighbours_used, vec![std::sync::Arc::<str>::from("b")]);
    }

    #[test]
    fn two_agents_at_one_metre_by_hand() {
        // Table 6.1 gains. q_i = 0, q_j = (1,0,0), at rest, dt = 0.1.
        // ‖1‖σ = 0.4880885, d_α = 0.1242284, φ_α = 1.7096438 (see sigma.rs),
        // n_ij = (1,0,0)/√1.1 = (0.9534626, 0, 0),
        // e_i = 1.7096438 · 0.9534626 = 1.6300814 x̂, grad = 0.2 e_i = 0.3260163 x̂,
        // I = 0.1 e_i = 0.1630081 x̂, int = 0.09 I = 0.0146707 x̂.
        let g = Gains::thesis();
        let ns = [nb("b", Vec3::new(1.0, 0.0, 0.0), Vec3::zeros())];
        let mut st = LawState::default();
        let out = compute_terms(
            &g,
            &Formation::Lattice,
            Dynamics::DoubleIntegrator,
            &input(Vec3::zeros(), Vec3::zeros(), &ns),
            &mut st,
            0.1,
        )
        .unwrap();
        let z = sigma_norm_scalar(1.0, 0.1);
        let e = phi(z - sigma_norm_scalar(0.5, 0.1), 5.0, 5.0) / 1.1f64.sqrt();
        assert_relative_eq!(e, 1.630_081_4, epsilon = 1e-6);
        assert_relative_eq!(out.terms.grad.x, 0.2 * e, epsilon = 1e-12);
        assert_relative_eq!(st.integral.x, 0.1 * e, epsilon = 1e-12);
        assert_relative_eq!(out.terms.int.x, 0.09 * 0.1 * e, epsilon = 1e-12);
        assert_eq!(out.terms.grad.y, 0.0);
    }

    #[test]
    fn error_leaves_state_untouched() {
        let g = Gains::thesis();
        let ns = [nb("b1", Vec3::new(f64::NAN, 0.0, 0.0), Vec3::zeros())];
        let mut st = LawState {
            integral: Vec3::new(1.0, 2.0, 3.0),
        };
        let err = compute_terms(
            &g,
            &Formation::Lattice,
            Dynamics::DoubleIntegrator,
            &input(Vec3::zeros(), Vec3::zeros(), &ns),
            &mut st,
            0.1,
        )
        .unwrap_err();
        assert_eq!(
            err,
            LawError::NonFinite {
                field: "neighbours[b1].q".into()
            }
        );
        assert_eq!(st.integral, Vec3::new(1.0, 2.0, 3.0));
    }
}
