//! Scenario files: every malformed file is refused before anything runs,
//! with a message naming the file, the field and the value; valid files
//! resolve to the documented defaults.

mod common;

use flockmesh_simbridge::scenario::{AgentKind, Scenario, ScenarioError};

const BASE_HEADER: &str = r#"
[scenario]
name = "t"
duration_s = 1.0
"#;

const ONE_UAV: &str = r#"
[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]
"#;

/// Loads `text` through a file and returns the error message with the
/// temporary path replaced by `FILE`.
fn refused(text: &str) -> (String, ScenarioError) {
    let (_dir, path) = common::write_temp("x.toml", text);
    match Scenario::load(&path) {
        Ok(_) => panic!("scenario accepted:\n{text}"),
        Err(e) => {
            let msg = e.to_string().replace(&path.display().to_string(), "FILE");
            (msg, e)
        }
    }
}

fn assert_refused(text: &str, expected: &str) {
    let (msg, _) = refused(text);
    assert_eq!(msg, expected, "for:\n{text}");
}

#[test]
fn invalid_agent_id_names_index_value_and_rule() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[[agents]]
id = \"uav2\"
kind = \"uav\"
q = [1.0, 0.0, 1.0]
[[agents]]
id = \"uav 3\"
kind = \"uav\"
q = [2.0, 0.0, 1.0]
"
    );
    let (msg, e) = refused(&text);
    assert_eq!(
        msg,
        "FILE: agents[2].id = \"uav 3\": not a valid id (allowed: A-Z a-z 0-9 _ -, 1 to 64 characters)"
    );
    assert_eq!(e.field().as_deref(), Some("agents[2].id"));
}

#[test]
fn duplicate_ids_are_refused() {
    let text = format!("{BASE_HEADER}{ONE_UAV}{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: agents[1].id = \"uav1\": duplicate id (also agents[0].id)",
    );
}

#[test]
fn empty_fleet_is_refused() {
    assert_refused(
        BASE_HEADER,
        "FILE: agents: the fleet is empty: add at least one [[agents]] table",
    );
}

#[test]
fn negative_d_ugv_is_refused() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
[ugv]
d_ugv = -1
"
    );
    assert_refused(&text, "FILE: ugv.d_ugv = -1: must be > 0");
}

#[test]
fn ugvs_without_a_ugv_table_are_refused() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
"
    );
    assert_refused(
        &text,
        "FILE: ugv: a [ugv] table (at least d_ugv) is required because the fleet has UGVs (ugv1)",
    );
}

#[test]
fn ugvs_without_uavs_are_refused() {
    let text = format!(
        "{BASE_HEADER}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
[ugv]
d_ugv = 0.5
"
    );
    assert_refused(
        &text,
        "FILE: agents: the fleet has UGVs (ugv1) but no UAV for them to follow",
    );
}

#[test]
fn orientation_agent_must_be_a_uav_of_the_fleet() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[orientation]
reference_deg = 90.0
agent = \"uav9\"
"
    );
    assert_refused(
        &text,
        "FILE: orientation.agent = \"uav9\": not an agent of the fleet",
    );
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
[ugv]
d_ugv = 0.5
[orientation]
reference_deg = 90.0
agent = \"ugv1\"
"
    );
    assert_refused(
        &text,
        "FILE: orientation.agent = \"ugv1\": must be a UAV (UGVs hold their own angle, ugv.angle_deg)",
    );
}

#[test]
fn non_positive_dt_is_refused() {
    for (dt, shown) in [("0.0", "0"), ("-0.02", "-0.02"), ("nan", "NaN")] {
        let text = format!("[scenario]\nname = \"t\"\nduration_s = 1.0\ndt_s = {dt}\n{ONE_UAV}");
        assert_refused(
            &text,
            &format!("FILE: scenario.dt_s = {shown}: must be > 0"),
        );
    }
}

#[test]
fn too_many_ticks_are_refused() {
    let text = format!("[scenario]\nname = \"t\"\nduration_s = 1000000.0\n{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: scenario.duration_s = 1000000: 50000000 ticks at dt_s = 0.02: at most 10000000 ticks allowed",
    );
    let text = format!("[scenario]\nname = \"t\"\nduration_s = 0.001\n{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: scenario.duration_s = 0.001: shorter than one tick (dt_s = 0.02)",
    );
}

#[test]
fn neighbour_delay_and_loss_are_bounded() {
    let text = format!(
        "[scenario]\nname = \"t\"\nduration_s = 1.0\nneighbour_delay_ticks = 501\n{ONE_UAV}"
    );
    assert_refused(
        &text,
        "FILE: scenario.neighbour_delay_ticks = 501: must be 0 to 500 (ticks)",
    );
    let text =
        format!("[scenario]\nname = \"t\"\nduration_s = 1.0\nneighbour_loss = 1.0\n{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: scenario.neighbour_loss = 1: must be a probability >= 0 and < 1",
    );
}

#[test]
fn gain_errors_carry_the_gains_prefix() {
    let text = format!("{BASE_HEADER}[gains.uav]\nh_alpha = 1.5\n{ONE_UAV}");
    let (msg, e) = refused(&text);
    assert_eq!(msg, "FILE: gains.uav.h_alpha = 1.5: must be in (0, 1)");
    assert_eq!(e.field().as_deref(), Some("gains.uav.h_alpha"));

    // gains.ugv is overlaid on gains.uav and checked on its own.
    let text = format!("{BASE_HEADER}[gains.ugv]\na = 6.0\n{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: gains.ugv.a = 6: must be <= b = 5 (0 < a <= b)",
    );
}

#[test]
fn toml_syntax_errors_give_the_line() {
    let text = "[scenario]\nname = \"t\"\nduration_s = = 1.0\n";
    let (msg, e) = refused(text);
    match e {
        ScenarioError::Syntax { line, .. } => assert_eq!(line, 3, "{msg}"),
        other => panic!("expected a syntax error, got {other:?}"),
    }
    assert!(msg.starts_with("FILE:3:"), "{msg}");
}

#[test]
fn unknown_keys_are_refused_with_their_line() {
    let text = format!("{BASE_HEADER}durationn_s = 2.0\n{ONE_UAV}");
    let (msg, e) = refused(&text);
    assert!(matches!(e, ScenarioError::Syntax { line: 5, .. }), "{msg}");
    assert!(msg.contains("unknown field `durationn_s`"), "{msg}");

    let text = format!("{BASE_HEADER}[gains.uav]\nc1_aplha = 0.2\n{ONE_UAV}");
    let (msg, _) = refused(&text);
    assert!(msg.contains("unknown field `c1_aplha`"), "{msg}");
}

#[test]
fn shape_needs_the_right_number_of_uavs() {
    let text = format!("{BASE_HEADER}[formation]\nkind = \"shape\"\nshape = \"square\"\n{ONE_UAV}");
    assert_refused(
        &text,
        "FILE: formation.shape = \"square\": needs 4 UAVs, the fleet has 1",
    );
}

#[test]
fn explicit_points_must_match_the_uavs() {
    let text = format!(
        "{BASE_HEADER}[formation]\nkind = \"shape\"\n[formation.points]\nuav1 = [0.0, 0.0, 0.0]\nghost = [1.0, 0.0, 0.0]\n{ONE_UAV}"
    );
    assert_refused(
        &text,
        "FILE: formation.points.ghost = [1, 0, 0]: not a UAV of the fleet",
    );
}

#[test]
fn non_finite_positions_are_refused() {
    let text = format!(
        "{BASE_HEADER}
[[agents]]
id = \"uav1\"
kind = \"uav\"
q = [nan, 0.0, 1.0]
"
    );
    assert_refused(
        &text,
        "FILE: agents[0].q = [NaN, 0, 1]: every component must be finite",
    );
}

#[test]
fn obstacle_fields_are_checked() {
    let sphere = format!(
        "{BASE_HEADER}{ONE_UAV}
[[obstacles]]
id = \"o1\"
kind = \"sphere\"
centre = [0.0, 0.0, 1.0]
radius = 0.0
"
    );
    assert_refused(&sphere, "FILE: obstacles[0].radius = 0: must be > 0");
    let wall = format!(
        "{BASE_HEADER}{ONE_UAV}
[[obstacles]]
id = \"w\"
kind = \"wall\"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 0.0]
"
    );
    assert_refused(
        &wall,
        "FILE: obstacles[0].normal = [0, 0, 0]: must be a direction: its norm (0) must be finite \
         and at least 1e-6 (limits::MIN_DIRECTION_NORM)",
    );
    let moving_wall = format!(
        "{BASE_HEADER}{ONE_UAV}
[[obstacles]]
id = \"w\"
kind = \"wall\"
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
[[obstacles.waypoints]]
t_s = 1.0
centre = [1.0, 0.0, 0.0]
"
    );
    assert_refused(
        &moving_wall,
        "FILE: obstacles[0].waypoints: only spheres can move",
    );
}

#[test]
fn waypoints_must_be_in_time_order() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[goal]
q = [0.0, 0.0, 1.0]
[[goal.waypoints]]
t_s = 5.0
q = [1.0, 0.0, 1.0]
[[goal.waypoints]]
t_s = 5.0
q = [2.0, 0.0, 1.0]
"
    );
    assert_refused(
        &text,
        "FILE: goal.waypoints[1].t_s = 5: must be later than the previous waypoint's t_s = 5",
    );
}

#[test]
fn noise_and_limits_are_checked() {
    let noise = format!("{BASE_HEADER}{ONE_UAV}[noise]\nstd_dev = -0.1\n");
    assert_refused(&noise, "FILE: noise.std_dev = -0.1: must be >= 0");
    let speed = format!("{BASE_HEADER}{ONE_UAV}[limits.uav]\nmax_speed = 0.0\n");
    assert_refused(&speed, "FILE: limits.uav.max_speed = 0: must be > 0");
    let fence = format!(
        "{BASE_HEADER}{ONE_UAV}[limits.uav]\ngeofence = {{ min = [-1.0, -1.0, 2.0], max = [1.0, 1.0, 3.0] }}\n"
    );
    assert_refused(
        &fence,
        "FILE: agents[0].q = [0, 0, 1]: outside limits.uav.geofence",
    );
}

#[test]
fn cluster_period_must_be_a_multiple_of_dt() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
[ugv]
d_ugv = 0.5
cluster_period_s = 0.03
"
    );
    assert_refused(
        &text,
        "FILE: ugv.cluster_period_s = 0.03: must be a whole multiple (>= 1) of dt_s = 0.02",
    );
}

#[test]
fn expectations_need_something_to_check() {
    let text = format!("{BASE_HEADER}{ONE_UAV}[expect]\ngoal_error_final_max_m = 0.2\n");
    assert_refused(
        &text,
        "FILE: expect.goal_error_final_max_m = 0.2: has nothing to check: needs a [goal] and at least one UAV",
    );
}

#[test]
fn unknown_enum_values_are_refused() {
    let text = format!("{BASE_HEADER}{ONE_UAV}[models]\nuav = \"rk4\"\n");
    let (msg, _) = refused(&text);
    assert!(msg.contains("unknown variant `rk4`"), "{msg}");
}

#[test]
fn read_errors_name_the_file() {
    let e = Scenario::load("/nonexistent/flockmesh/x.toml").expect_err("no such file");
    assert!(
        e.to_string()
            .starts_with("/nonexistent/flockmesh/x.toml: cannot read the file:"),
        "{e}"
    );
}

#[test]
fn a_valid_scenario_resolves_defaults_and_sorts_agents() {
    let s = common::scenario(common::FOUR_UAVS);
    assert_eq!(s.name(), "four");
    assert_eq!(s.dt_s(), 0.02);
    assert_eq!(s.ticks(), 100);
    assert_eq!(s.seed(), 7);
    assert_eq!(s.neighbour_delay_ticks(), 1);
    let ids: Vec<&str> = s.agents().iter().map(|a| a.id.as_str()).collect();
    assert_eq!(ids, ["uav1", "uav2", "uav3", "uav4"]);
    // The product law's defaults through the agent crate; r = k d.
    assert_eq!(s.gains_uav().law, flockmesh_agent::law::Law::Flockmesh);
    assert_eq!(s.gains_uav().c1_alpha, 0.5);
    assert_eq!(s.gains_uav().r, 3.5);
    assert_eq!(s.gains_uav().c1_delta, 0.25);
    // Square of side d: sides 0.5, diagonals √2·0.5, vertex k = k-th UAV.
    assert!((s.desired_distance("uav1", "uav2") - 0.5).abs() < 1e-12);
    assert!((s.desired_distance("uav1", "uav3") - 0.5 * 2f64.sqrt()).abs() < 1e-12);
    let o = s.orientation().expect("orientation");
    assert!((o.reference_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    assert_eq!(s.noise().map(|n| n.std_dev), Some(0.001));
}

#[test]
fn agents_are_sorted_by_id_and_p_defaults_to_zero() {
    let s = common::scenario(common::TWO_UAVS);
    assert_eq!(s.agents()[0].id, "a");
    assert_eq!(s.agents()[0].kind, AgentKind::Uav);
    assert_eq!(s.agents()[0].p, nalgebra::Vector3::zeros());
    assert_eq!(s.agents()[1].id, "b");
    assert_eq!(s.agents()[1].p, nalgebra::Vector3::new(0.0, 0.05, 0.0));
    assert!(s.noise().is_none());
}

#[test]
fn ugv_gains_overlay_uav_gains_and_hold_the_angle_by_default() {
    let text = format!(
        "{BASE_HEADER}
[gains.uav]
c1_gamma = 0.05
ratio = 0.6
[gains.ugv]
c1_beta = 2.0
{ONE_UAV}
[[agents]]
id = \"ugv1\"
kind = \"ugv\"
q = [0.0, 0.0, 0.0]
[ugv]
d_ugv = 0.5
"
    );
    let s = common::scenario(&text);
    let ugv = s.gains_ugv();
    assert_eq!(ugv.c1_beta, 2.0);
    assert_eq!(ugv.c1_gamma, 0.05);
    assert!((ugv.d_obs - 0.3).abs() < 1e-15);
    assert_eq!(ugv.c1_delta, 0.25);
    assert_eq!(s.gains_uav().c1_beta, 0.3);
    let u = s.ugv().expect("ugv");
    assert_eq!(u.angle_deg, 180.0);
    assert_eq!(u.peer_radius, 0.15);
    assert_eq!(u.cluster_period_ticks, 1);
}

#[test]
fn resolved_view_uses_thesis_names() {
    let s = common::scenario(common::FOUR_UAVS);
    let json = serde_json::to_value(s.resolved()).expect("serialise");
    assert_eq!(json["gains"]["uav"]["law"], "flockmesh");
    assert_eq!(json["gains"]["uav"]["c1_alpha"], 0.5);
    assert_eq!(json["gains"]["uav"]["r"], 3.5);
    assert_eq!(json["gains"]["uav"]["d_obs"], 0.4);
    assert_eq!(json["gains"]["uav"]["r_obs"], 7.0 * 0.4);
    assert_eq!(json["gains"]["uav"]["h_alpha"], 0.2);
    assert!(json["gains"]["ugv"].is_null());
    assert_eq!(json["formation"]["kind"], "shape");
    assert_eq!(json["formation"]["shape"], "square");
    // Vertex 0 on +x at the circumradius d / (2 sin(π/4)) = d/√2.
    let x0 = json["formation"]["points"]["uav1"][0]
        .as_f64()
        .expect("number");
    assert!((x0 - 0.5 / 2f64.sqrt()).abs() < 1e-15, "{x0}");
    assert_eq!(json["orientation"]["reference_deg"], 45.0);
    assert_eq!(json["scenario"]["ticks"], 100);
    assert_eq!(json["expect"]["goal_error_final_max_m"], 100.0);
}

#[test]
fn overrides_revalidate() {
    let s = common::scenario(common::TWO_UAVS);
    let longer = s.clone().with_duration(1.0).expect("valid override");
    assert_eq!(longer.ticks(), 50);
    let e = s.with_duration(-1.0).expect_err("negative duration");
    assert_eq!(e.to_string(), "<test>: --duration = -1: must be > 0");
}

#[test]
fn an_unknown_law_is_refused_with_the_choices() {
    let text = format!("{BASE_HEADER}{ONE_UAV}\n[gains.uav]\nlaw = \"flocking\"\n");
    let (msg, _) = refused(&text);
    assert!(
        msg.contains("unknown variant `flocking`, expected `thesis` or `flockmesh`"),
        "{msg}"
    );
}

#[test]
fn the_law_resolves_with_its_own_defaults() {
    let (_dir, path) = common::write_temp(
        "law.toml",
        &format!("{BASE_HEADER}{ONE_UAV}\n[gains.uav]\nlaw = \"thesis\"\n"),
    );
    let s = Scenario::load(&path).unwrap();
    let g = s.gains(AgentKind::Uav);
    assert_eq!(g.law, flockmesh_agent::law::Law::Thesis);
    // Table 6.1; c2α = 2√c1α.
    assert_eq!((g.c1_alpha, g.c3_alpha, g.h_alpha), (0.2, 0.09, 0.2));
    assert!((g.c2_alpha - 2.0 * 0.2f64.sqrt()).abs() < 1e-15);
    // No law: the product law, with its own α defaults.
    let (_dir, path) = common::write_temp("nolaw.toml", &format!("{BASE_HEADER}{ONE_UAV}"));
    let s = Scenario::load(&path).unwrap();
    let g = s.gains(AgentKind::Uav);
    assert_eq!(g.law, flockmesh_agent::law::Law::Flockmesh);
    assert_eq!((g.c1_alpha, g.c2_alpha, g.c3_alpha), (0.5, 3.0, 0.0));
}

/// One UAV starting at `q`, with `extra` tables after it.
fn one_uav_at(q: &str, extra: &str) -> String {
    format!("{BASE_HEADER}[[agents]]\nid = \"uav1\"\nkind = \"uav\"\nq = {q}\n{extra}")
}

#[test]
fn positions_beyond_the_physical_bound_are_refused() {
    let bound = "every component must be within +-10000 m (limits::MAX_POSITION_M)";
    assert_refused(
        &one_uav_at("[1e160, 0.0, 1.0]", ""),
        &format!("FILE: agents[0].q = [1e160, 0, 1]: {bound}"),
    );
    assert_refused(
        &one_uav_at("[0.0, 0.0, 1.0]", "[goal]\nq = [0.0, 1e160, 0.0]\n"),
        &format!("FILE: goal.q = [0, 1e160, 0]: {bound}"),
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[goal]\nq = [0.0, 0.0, 1.0]\n[[goal.waypoints]]\nt_s = 0.5\nq = [0.0, 0.0, -10000.5]\n",
        ),
        &format!("FILE: goal.waypoints[0].q = [0, 0, -10000.5]: {bound}"),
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[[obstacles]]\nid = \"o\"\nkind = \"sphere\"\ncentre = [2e4, 0.0, 0.0]\nradius = 1.0\n",
        ),
        &format!("FILE: obstacles[0].centre = [20000, 0, 0]: {bound}"),
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[[obstacles]]\nid = \"w\"\nkind = \"wall\"\npoint = [0.0, 1e300, 0.0]\nnormal = [1.0, 0.0, 0.0]\n",
        ),
        &format!("FILE: obstacles[0].point = [0, 1e300, 0]: {bound}"),
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[limits.uav]\ngeofence = { min = [-1e160, -1.0, 0.0], max = [1.0, 1.0, 2.0] }\n",
        ),
        &format!("FILE: limits.uav.geofence.min = [-1e160, -1, 0]: {bound}"),
    );
    // At the bound is a place a fleet can be.
    let (_dir, path) = common::write_temp("x.toml", &one_uav_at("[10000.0, -10000.0, 1.0]", ""));
    Scenario::load(&path).expect("a start at the bound is accepted");
}

#[test]
fn velocities_radii_and_normals_beyond_the_physical_bounds_are_refused() {
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[goal]\nq = [0.0, 0.0, 1.0]\np = [1e160, 0.0, 0.0]\n",
        ),
        "FILE: goal.p = [1e160, 0, 0]: every component must be within +-100 m/s \
         (limits::MAX_SPEED_M_S)",
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[[obstacles]]\nid = \"o\"\nkind = \"sphere\"\ncentre = [0.0, 0.0, 0.0]\nradius = 1e160\n",
        ),
        "FILE: obstacles[0].radius = 1e160: must be at most 10000 m (limits::MAX_LENGTH_M)",
    );
    assert_refused(
        &one_uav_at(
            "[0.0, 0.0, 1.0]",
            "[[obstacles]]\nid = \"w\"\nkind = \"wall\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1e-300, 0.0, 0.0]\n",
        ),
        "FILE: obstacles[0].normal = [1e-300, 0, 0]: must be a direction: its norm (0) must be \
         finite and at least 1e-6 (limits::MIN_DIRECTION_NORM)",
    );
    assert_refused(
        &one_uav_at("[0.0, 0.0, 1.0]", "[limits.uav]\nmax_speed = 1e160\n"),
        "FILE: limits.uav.max_speed = 1e160: must be at most 100 m/s (limits::MAX_SPEED_M_S)",
    );
}

#[test]
fn a_run_whose_record_is_out_of_proportion_is_refused() {
    // 10^7 ticks of one UAV: within MAX_TICKS, but the record would need
    // gigabytes.
    let text = format!("[scenario]\nname = \"t\"\nduration_s = 200000.0\n{ONE_UAV}");
    let (msg, _) = refused(&text);
    assert_eq!(
        msg,
        "FILE: scenario.duration_s = 200000: 10000000 ticks at dt_s = 0.02 with 1 agents: the \
         run's record would take about 7.0 GB of memory (400 bytes per tick and agent + 300 per \
         tick) and 8.0 GB of trajectory.csv, past the bound of 2.0 GB (MAX_RECORD_BYTES); \
         shorten the run or split it"
    );
    // 210 robots for 10 minutes are past it too; for 5 minutes they are not.
    let many: String = (0..210)
        .map(|i| format!("[[agents]]\nid = \"u{i}\"\nkind = \"uav\"\nq = [{i}.0, 0.0, 1.0]\n"))
        .collect();
    let (msg, _) = refused(&format!(
        "[scenario]\nname = \"t\"\nduration_s = 600.0\n{many}"
    ));
    assert!(
        msg.contains("30000 ticks at dt_s = 0.02 with 210 agents"),
        "{msg}"
    );
    common::load(&format!(
        "[scenario]\nname = \"t\"\nduration_s = 300.0\n{many}"
    ))
    .expect("210 robots for 5 minutes fit");
    // The same bound holds for a --duration override.
    let (_dir, path) = common::write_temp("x.toml", &format!("{BASE_HEADER}{ONE_UAV}"));
    let scenario = Scenario::load(&path).expect("valid");
    let err = scenario.with_duration(200_000.0).expect_err("refused");
    assert!(
        err.to_string()
            .contains("--duration = 200000: 10000000 ticks"),
        "{err}"
    );
}

/// `[[mission]]`, `[battery]` and `[flight]`: a bad entry is refused before
/// anything runs, naming the field and the value.
#[test]
fn bad_flight_operations_are_refused_naming_the_field() {
    let fence = "[limits.uav]\ngeofence = { min = [-5.0, -5.0, 0.0], max = [5.0, 5.0, 2.0] }\n";
    let cases: &[(String, &str)] = &[
        (
            "[[mission]]\nat_s = -1.0\ncommand = \"land\"\n".into(),
            "FILE: mission[0].at_s = -1: must be >= 0",
        ),
        (
            "[[mission]]\nat_s = 0.5\ncommand = \"land\"\nids = [\"uav9\"]\n".into(),
            "FILE: mission[0].ids[0] = \"uav9\": not an agent of the fleet",
        ),
        (
            format!("{fence}[[mission]]\nat_s = 0.1\ncommand = \"takeoff\"\nheight_m = 3.0\n"),
            "FILE: mission[0].height_m = 3: outside the UAVs' geofence z range [0, 2]",
        ),
        (
            "[[mission]]\nat_s = 0.1\ncommand = \"takeoff\"\n".into(),
            "FILE: mission[0].height_m: command = \"takeoff\" needs height_m",
        ),
        (
            "[[mission]]\nat_s = 0.1\ncommand = \"land\"\nheight_m = 1.0\n".into(),
            "FILE: mission[0].height_m: not used by command = Land",
        ),
        (
            "[[mission]]\nat_s = 5.0\ncommand = \"hold\"\n".into(),
            "FILE: mission[0].at_s = 5: at or after the end of the run (1 s)",
        ),
        (
            "[battery]\nuav_endurance_s = 100.0\nlow_fraction = 1.5\n".into(),
            "FILE: battery.low_fraction = 1.5: must be a fraction in [0, 1]",
        ),
        (
            "[battery]\nuav_endurance_s = 0.0\n".into(),
            "FILE: battery.uav_endurance_s = 0: must be > 0",
        ),
        (
            "[flight]\nclimb_m_s = -0.5\n".into(),
            "FILE: flight.climb_m_s = -0.5: must be > 0 and at most 1e4",
        ),
    ];
    for (extra, expected) in cases {
        assert_refused(&format!("{BASE_HEADER}{ONE_UAV}{extra}"), expected);
    }
    // A starting battery outside [0, 1], and one without [battery].
    let agent = |b: &str| {
        format!(
            "{BASE_HEADER}[[agents]]\nid = \"uav1\"\nkind = \"uav\"\nq = [0.0, 0.0, 0.0]\nbattery = {b}\n"
        )
    };
    assert_refused(
        &format!("{}[battery]\nuav_endurance_s = 60.0\n", agent("1.2")),
        "FILE: agents[0].battery = 1.2: must be a fraction in [0, 1]",
    );
    let (msg, _) = refused(&agent("0.5"));
    assert!(msg.contains("agents[0].battery"), "{msg}");
}

/// A valid schedule resolves in tick order, with every UAV's battery full
/// unless its file says otherwise.
#[test]
fn a_mission_schedule_resolves_in_tick_order() {
    let text = format!(
        "{BASE_HEADER}{ONE_UAV}[battery]\nuav_endurance_s = 60.0\n\
         [[mission]]\nat_s = 0.5\ncommand = \"land\"\n\
         [[mission]]\nat_s = 0.1\ncommand = \"takeoff\"\nheight_m = 1.0\nids = [\"uav1\"]\n"
    );
    let (_dir, path) = common::write_temp("ok.toml", &text);
    let s = Scenario::load(&path).unwrap();
    let ticks: Vec<u64> = s.mission().iter().map(|m| m.tick).collect();
    assert_eq!(ticks, vec![5, 25]);
    assert_eq!(s.agents()[0].battery, Some(1.0));
    assert_eq!(s.flight().low_battery, 0.2);
}
