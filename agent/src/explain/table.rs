//! The report as a plain-text table (`flockmesh-agent explain` without
//! `--json`).

use super::*;

/// A number in at most six decimals without trailing zeros (and no "-0").
pub(super) fn num(x: f64) -> String {
    let s = format!("{:.6}", x + 0.0);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

pub(super) fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{:.4}", x + 0.0))
}

/// Adds 0.0 so that a negative zero prints as 0.
pub(super) fn z(x: f64) -> f64 {
    x + 0.0
}

/// The human-readable table `explain` prints without `--json`.
pub fn render_table(e: &Explanation) -> String {
    let mut s = String::new();
    // Writing to a String cannot fail; the results are ignored on purpose.
    let kind = match e.kind {
        RobotKind::Uav => "uav (double integrator: u is an acceleration, m/s²)",
        RobotKind::Ugv => "ugv (single integrator: u is a velocity, m/s)",
    };
    let _ = writeln!(s, "agent {}  kind {}  dt {} s", e.id, kind, num(e.dt));
    let g = &e.gains;
    let law = match g.law {
        crate::law::Law::Thesis => "thesis",
        crate::law::Law::Flockmesh => "flockmesh",
    };
    let _ = writeln!(s, "\ngains (resolved; law {law})");
    let _ = writeln!(
        s,
        "  c1_alpha {}  c2_alpha {}  c3_alpha {}  c1_beta {}  c2_beta {}",
        num(g.c1_alpha),
        num(g.c2_alpha),
        num(g.c3_alpha),
        num(g.c1_beta),
        num(g.c2_beta)
    );
    let _ = writeln!(
        s,
        "  c1_gamma {}  c2_gamma {}  c1_delta {}  navigation {:?}  adaptive_decay {}",
        num(g.c1_gamma),
        num(g.c2_gamma),
        num(g.c1_delta),
        g.navigation,
        opt(g.adaptive_decay)
    );
    let _ = writeln!(
        s,
        "  a {}  b {}  epsilon {}  h_alpha {}  h_beta {}",
        num(g.a),
        num(g.b),
        num(g.epsilon),
        num(g.h_alpha),
        num(g.h_beta)
    );
    let _ = writeln!(
        s,
        "  d {}  k {}  r {}  ratio {}  d_obs {}  r_obs {}",
        num(g.d),
        num(g.k),
        num(g.r),
        num(g.ratio),
        num(g.d_obs),
        num(g.r_obs)
    );
    let _ = writeln!(
        s,
        "  r_alpha {:.6}  d_beta {:.6}  c1_alpha_effective {:.6}",
        e.derived.r_alpha, e.derived.d_beta, e.derived.c1_alpha_effective
    );

    let _ = writeln!(s, "\nterms");
    let _ = writeln!(
        s,
        "  {:<7} {:>11} {:>11} {:>11} {:>11}",
        "term", "x", "y", "z", "norm"
    );
    let t = &e.terms;
    for (name, v) in [
        ("grad", &t.grad),
        ("cons", &t.cons),
        ("int", &t.int),
        ("beta", &t.beta),
        ("gamma", &t.gamma),
        ("delta", &t.delta),
        ("total", &t.total),
        ("u", &t.u),
    ] {
        let _ = writeln!(
            s,
            "  {:<7} {:>11.6} {:>11.6} {:>11.6} {:>11.6}",
            name,
            z(v.x),
            z(v.y),
            z(v.z),
            v.norm
        );
    }

    let _ = writeln!(
        s,
        "\nneighbours (sorted by id; used = within r = {})",
        num(g.r)
    );
    // The product law's pair force f(s) and consensus weight w_ij sit in
    // the thesis's φ_α and a_ij columns.
    let (force, weight) = match g.law {
        crate::law::Law::Thesis => ("phi_alpha", "a_ij"),
        crate::law::Law::Flockmesh => ("pair_f", "w_ij"),
    };
    let _ = writeln!(
        s,
        "  {:<12} {:>9} {:>9} {:>10} {:>9} status",
        "id", "dist", "d_ij", force, weight
    );
    for n in &e.neighbours {
        let status = match (n.status, n.skeleton_edge) {
            (crate::law::NeighbourStatus::Used, Some(true)) => "used (skeleton edge)",
            (crate::law::NeighbourStatus::Used, Some(false)) => "used (no edge: repels only)",
            (crate::law::NeighbourStatus::Used, None) => "used",
            (crate::law::NeighbourStatus::OutOfRange, _) => "out of range",
            (crate::law::NeighbourStatus::IsSelf, _) => "self (skipped)",
        };
        let _ = writeln!(
            s,
            "  {:<12} {:>9.4} {:>9} {:>10.5} {:>9.5} {}",
            n.id,
            n.distance,
            opt(n.desired_distance),
            z(n.phi_alpha),
            z(n.a_ij),
            status
        );
    }
    if e.neighbours.is_empty() {
        let _ = writeln!(s, "  (none)");
    }

    let _ = writeln!(
        s,
        "\nobstacles (in range = beta-agent within r_obs = {})",
        num(g.r_obs)
    );
    let _ = writeln!(
        s,
        "  {:<3} {:<7} {:>27} {:>9} {:>9} {:>9} range",
        "#", "kind", "beta-agent q_hat", "dist", "phi_beta", "b_ik"
    );
    for o in &e.obstacles {
        let q = format!(
            "({:.3}, {:.3}, {:.3})",
            z(o.q_hat[0]),
            z(o.q_hat[1]),
            z(o.q_hat[2])
        );
        let range = match (o.in_range, o.inside) {
            (true, true) => "in (inside!)",
            (true, false) => "in",
            (false, _) => "out",
        };
        let _ = writeln!(
            s,
            "  {:<3} {:<7} {:>27} {:>9.4} {:>9.5} {:>9.5} {}",
            o.index,
            o.kind,
            q,
            o.distance,
            z(o.phi_beta),
            z(o.b_ik),
            range
        );
    }
    if e.obstacles.is_empty() {
        let _ = writeln!(s, "  (none)");
    }

    if let Some(o) = &e.orientation {
        let _ = writeln!(s, "\norientation");
        let _ = writeln!(
            s,
            "  centroid ({:.4}, {:.4}, {:.4})  agent visible {}  delta_c {} rad  error {} rad",
            z(o.centroid.x),
            z(o.centroid.y),
            z(o.centroid.z),
            o.agent_visible,
            opt(o.delta_c_rad),
            opt(o.error_rad)
        );
    }

    if let Some(r) = &e.route {
        let _ = writeln!(
            s,
            "\nnavigation routed around obstacle {} via ({:.4}, {:.4}, {:.4})",
            r.obstacle,
            z(r.waypoint.x),
            z(r.waypoint.y),
            z(r.waypoint.z)
        );
    }

    let c = &e.command;
    let _ = writeln!(s, "\ncommand (velocity setpoint, m/s)");
    for (name, v) in [
        ("world", &c.world_velocity),
        ("body", &c.body_velocity),
        ("safe", &c.safe),
    ] {
        let _ = writeln!(
            s,
            "  {:<7} {:>11.6} {:>11.6} {:>11.6} {:>11.6}",
            name,
            z(v.x),
            z(v.y),
            z(v.z),
            v.norm
        );
    }
    let i = &e.state_after.law.integral;
    let _ = writeln!(
        s,
        "\nstate after: integral ({:.6}, {:.6}, {:.6})",
        z(i.x),
        z(i.y),
        z(i.z)
    );
    s
}
