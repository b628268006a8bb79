//! `flockmesh-agent explain` on the shipped examples, in both formats, and
//! on bad snapshots.

use flockmesh_agent::law::{
    Formation, GainsConfig, Goal, Neighbour, Obstacle, OrientationRef, Vec3,
};
use flockmesh_agent::step::{Controller, ControllerState, Geofence, Limits, RobotKind, StepInput};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

fn explain(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_flockmesh-agent"))
        .arg("explain")
        .args(args)
        .output()
        .expect("the binary runs");
    out
}

fn json_of(path: &Path) -> Value {
    let out = explain(&[path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "explain failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("--json prints JSON")
}

fn v3(v: &Value) -> Vec3 {
    Vec3::new(
        v["x"].as_f64().unwrap(),
        v["y"].as_f64().unwrap(),
        v["z"].as_f64().unwrap(),
    )
}

fn assert_close(a: Vec3, b: Vec3, what: &str) {
    assert!((a - b).norm() <= 1e-12, "{what}: {a:?} vs {b:?}");
}

/// The total is the sum of the terms and every norm is the vector's norm.
fn check_terms(j: &Value) -> Vec3 {
    let t = &j["terms"];
    let sum = ["grad", "cons", "int", "beta", "gamma", "delta"]
        .iter()
        .map(|k| v3(&t[k]))
        .sum::<Vec3>();
    assert_close(v3(&t["total"]), sum, "total vs sum of terms");
    for k in [
        "grad", "cons", "int", "beta", "gamma", "delta", "total", "u",
    ] {
        let n = t[k]["norm"].as_f64().unwrap();
        assert!((n - v3(&t[k]).norm()).abs() < 1e-12, "{k} norm");
    }
    sum
}

#[test]
fn toml_example_matches_a_direct_library_call() {
    let j = json_of(&example("snapshot.toml"));
    let total = check_terms(&j);

    // The same situation, built by hand with the library.
    let gains = GainsConfig {
        c1_alpha: Some(0.2),
        c3_alpha: Some(0.09),
        c1_beta: Some(0.3),
        c1_gamma: Some(0.25),
        c2_gamma: Some(0.2),
        c1_delta: Some(0.1),
        d: Some(0.5),
        k: Some(7.0),
        ratio: Some(0.8),
        ..GainsConfig::thesis()
    }
    .resolve()
    .unwrap();
    let formation = Formation::square(0.5, &["uav1", "uav2", "uav3", "uav4"]).unwrap();
    let limits = Limits {
        max_speed: Some(1.0),
        max_accel: Some(2.0),
        geofence: Some(Geofence {
            min: Vec3::new(-3.0, -3.0, 0.2),
            max: Vec3::new(3.0, 3.0, 2.5),
        }),
    };
    let mut c =
        Controller::new(RobotKind::Uav, gains, formation, limits).with_state(ControllerState {
            velocity_setpoint: Vec3::new(0.1, 0.0, 0.0),
            ..ControllerState::default()
        });
    let n = |id: &str, q: [f64; 3], p: [f64; 3]| Neighbour {
        id: id.into(),
        q: q.into(),
        p: p.into(),
    };
    let neighbours = [
        n("uav2", [0.6, 0.0, 1.0], [0.0, 0.05, 0.0]),
        n("uav3", [0.6, 0.6, 1.0], [0.0, 0.0, 0.0]),
        n("uav4", [0.0, 0.45, 1.0], [-0.05, 0.0, 0.0]),
        n("uav5", [5.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
    ];
    let obstacles = [
        Obstacle::Sphere {
            centre: Vec3::new(-0.5, -0.2, 1.0),
            radius: 0.25,
        },
        Obstacle::Wall {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        },
    ];
    let goal = Goal {
        q_r: Vec3::new(-1.55, 0.0, 1.0),
        p_r: Vec3::zeros(),
    };
    let orientation = OrientationRef {
        reference_rad: 0.0,
        agent: "uav2".into(),
    };
    let out = c
        .step(
            &StepInput {
                id: "uav1",
                q: Vec3::new(0.0, 0.0, 1.0),
                p: Vec3::new(0.1, 0.0, 0.0),
                yaw_rad: std::f64::consts::FRAC_PI_2,
                neighbours: &neighbours,
                obstacles: &obstacles,
                goal: Some(&goal),
                orientation: Some(&orientation),
                safety: Default::default(),
            },
            0.02,
        )
        .unwrap();
    assert_close(total, out.terms.total, "total vs library");
    assert_close(v3(&j["terms"]["u"]), out.u, "u vs library");
    assert_close(
        v3(&j["command"]["world_velocity"]),
        out.command.world_velocity,
        "world velocity",
    );
    assert_close(
        v3(&j["command"]["body_velocity"]),
        out.command.body_velocity,
        "body velocity",
    );
    // All six terms are nonzero in this example, so each one is exercised.
    for k in ["grad", "cons", "int", "beta", "gamma", "delta"] {
        assert!(
            j["terms"][k]["norm"].as_f64().unwrap() > 1e-4,
            "{k} is zero"
        );
    }
    // Resolved gains and neighbour details.
    assert_eq!(j["gains"]["r"].as_f64(), Some(3.5));
    assert!((j["gains"]["r_obs"].as_f64().unwrap() - 2.8).abs() < 1e-12);
    let ns = j["neighbours"].as_array().unwrap();
    assert_eq!(ns.len(), 4);
    assert_eq!(ns[1]["id"], "uav3");
    // uav3 is on the square's diagonal: d_ij = √2 · 0.5.
    assert!((ns[1]["desired_distance"].as_f64().unwrap() - 0.5f64 * 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(ns[3]["id"], "uav5");
    assert_eq!(ns[3]["status"], "out_of_range");
    assert_eq!(ns[3]["desired_distance"], Value::Null);
    assert_eq!(
        j["neighbours_used"],
        serde_json::json!(["uav2", "uav3", "uav4"])
    );
    let obs = j["obstacles"].as_array().unwrap();
    assert_eq!(obs[0]["kind"], "sphere");
    assert_eq!(obs[0]["in_range"], true);
    assert!(obs[0]["phi_beta"].as_f64().unwrap() < 0.0);
    // Yaw 90°: body = (world.y, −world.x).
    let w = v3(&j["command"]["world_velocity"]);
    let b = v3(&j["command"]["body_velocity"]);
    assert_close(b, Vec3::new(w.y, -w.x, w.z), "body frame");
}

#[test]
fn json_example_is_a_ugv_without_damping() {
    let j = json_of(&example("snapshot.json"));
    check_terms(&j);
    assert_eq!(j["kind"], "ugv");
    assert_eq!(v3(&j["terms"]["cons"]), Vec3::zeros());
    // γ = −c1γ (q − q_r) = −0.25·(0 + 1.55) x̂.
    assert_close(
        v3(&j["terms"]["gamma"]),
        Vec3::new(-0.3875, 0.0, 0.0),
        "UGV gamma",
    );
    // With max_speed 1 and the total well below it, u is the total.
    assert_close(v3(&j["terms"]["u"]), v3(&j["terms"]["total"]), "u");
}

#[test]
fn table_agrees_with_json() {
    let path = example("snapshot.toml");
    let table = explain(&[path.to_str().unwrap()]);
    assert!(table.status.success());
    let text = String::from_utf8(table.stdout).unwrap();
    for needle in [
        "terms",
        "grad",
        "total",
        "uav5",
        "out of range",
        "sphere",
        "command (velocity setpoint, m/s)",
        "r_alpha 4.916434",
    ] {
        assert!(text.contains(needle), "table lacks {needle:?}:\n{text}");
    }
    let j = json_of(&path);
    let total_x = j["terms"]["total"]["x"].as_f64().unwrap();
    assert!(
        text.contains(&format!("{total_x:.6}")),
        "table total differs from JSON total {total_x}"
    );
}

#[test]
fn the_same_snapshot_in_toml_and_json_gives_the_same_report() {
    let snapshot = flockmesh_agent::explain::load_snapshot(&example("snapshot.toml")).unwrap();
    let as_json = write_temp(
        "converted.json",
        &serde_json::to_string_pretty(&snapshot).unwrap(),
    );
    assert_eq!(json_of(&example("snapshot.toml")), json_of(&as_json));
}

fn write_temp(name: &str, text: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn failure(path: &Path) -> String {
    let out = explain(&[path.to_str().unwrap(), "--json"]);
    assert!(!out.status.success(), "a bad snapshot must fail");
    assert!(out.stdout.is_empty(), "no report on failure");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn bad_snapshots_name_the_field() {
    let base = std::fs::read_to_string(example("snapshot.toml")).unwrap();
    let bad_gain = write_temp(
        "bad_gain.toml",
        &base.replace("c1_alpha = 0.2", "c1_alpha = 0.2\nh_alpha = 1.2"),
    );
    let err = failure(&bad_gain);
    assert!(
        err.contains("gains.h_alpha = 1.2: must be in (0, 1)"),
        "{err}"
    );

    let nan = write_temp(
        "nan.toml",
        &base.replace("q = [0.0, 0.0, 1.0]", "q = [nan, 0.0, 1.0]"),
    );
    let err = failure(&nan);
    assert!(err.contains("non-finite value in agent.q"), "{err}");

    let unknown = write_temp("unknown.toml", &base.replace("yaw_rad =", "yaw_deg ="));
    let err = failure(&unknown);
    assert!(err.contains("unknown field `yaw_deg`"), "{err}");

    let json = std::fs::read_to_string(example("snapshot.json")).unwrap();
    let missing = write_temp("missing.json", &json.replace("\"dt\": 0.02,", ""));
    let err = failure(&missing);
    assert!(err.contains("missing field `dt`"), "{err}");

    let radius = write_temp(
        "radius.toml",
        &base.replace("radius = 0.25", "radius = -0.25"),
    );
    let err = failure(&radius);
    assert!(
        err.contains("obstacles[0].radius = -0.25: must be >= 0"),
        "{err}"
    );

    let ext = write_temp("snapshot.yaml", "dt: 1");
    let err = failure(&ext);
    assert!(err.contains("extension must be .toml or .json"), "{err}");
}

/// `law = "flockmesh"`: the product law's terms in the same slots, its
/// pair forces and weights in the neighbour rows, and a gradient that is
/// `c1α·d·Σ f n̂` of those rows.
#[test]
fn the_product_law_is_explained_in_the_same_slots() {
    let text = std::fs::read_to_string(example("snapshot.toml")).unwrap();
    // The square becomes a lattice; the gains table gains the law.
    let start = text.find("[formation]").unwrap();
    let end = start + text[start..].find("\n\n").unwrap();
    let text = format!(
        "{}[formation]\nkind = \"lattice\"{}",
        &text[..start],
        &text[end..]
    )
    .replace("law = \"thesis\"", "law = \"flockmesh\"");
    assert!(text.contains("law = \"flockmesh\""));
    let path = write_temp("flockmesh-snapshot.toml", &text);
    let j = json_of(&path);
    check_terms(&j);
    assert_eq!(j["gains"]["law"], "flockmesh");
    assert_eq!(
        v3(&j["terms"]["int"]),
        Vec3::zeros(),
        "the product law has no integral"
    );
    let (c1, d) = (
        j["gains"]["c1_alpha"].as_f64().unwrap(),
        j["gains"]["d"].as_f64().unwrap(),
    );
    let q = Vec3::new(0.0, 0.0, 1.0);
    let neighbours: Vec<Vec3> = ["uav2", "uav3", "uav4"]
        .iter()
        .map(|id| {
            let n = text.find(&format!("id = \"{id}\"")).unwrap();
            let line = text[n..].lines().nth(1).unwrap();
            let v: Vec<f64> = line
                .trim_start_matches("q = [")
                .trim_end_matches(']')
                .split(',')
                .map(|x| x.trim().parse().unwrap())
                .collect();
            Vec3::new(v[0], v[1], v[2])
        })
        .collect();
    let rows = j["neighbours"].as_array().unwrap();
    let mut grad = Vec3::zeros();
    for (row, qj) in rows.iter().zip(&neighbours) {
        assert_eq!(row["status"], "used", "{row}");
        assert!(row["skeleton_edge"].is_boolean(), "{row}");
        let f = row["phi_alpha"].as_f64().unwrap();
        grad += c1 * d * f * (qj - q).normalize();
    }
    assert_eq!(rows[3]["status"], "out_of_range");
    assert_close(v3(&j["terms"]["grad"]), grad, "grad vs c1·d·Σ f n̂");
    // uav4 at 0.45 m (s = 0.9) repels. uav3, on the diagonal 0.85 m away,
    // has uav2 in its lune (0.47 m from both lune centres, radius 0.64 m):
    // no edge, and beyond d it exerts nothing. uav2 is an edge.
    assert!(rows[2]["phi_alpha"].as_f64().unwrap() < 0.0, "uav4 repels");
    assert_eq!(rows[1]["skeleton_edge"], false, "{}", rows[1]);
    assert_eq!(rows[1]["phi_alpha"].as_f64().unwrap(), 0.0);
    assert_eq!(rows[0]["skeleton_edge"], true, "{}", rows[0]);

    let out = explain(&[path.to_str().unwrap()]);
    let table = String::from_utf8(out.stdout).unwrap();
    for needle in ["law flockmesh", "pair_f", "w_ij", "skeleton edge"] {
        assert!(table.contains(needle), "no {needle:?} in\n{table}");
    }
    // The sphere blocks the way only once it is moved onto the path (and
    // the goal out of its ball inflated by d_obs and the flock's spread,
    // 0.25 + 0.4 + 0.45 m): then navigation is routed round it, and both
    // outputs say so.
    assert!(j.get("route").is_none(), "{}", j["route"]);
    assert!(!table.contains("navigation routed"));
    let on_path = text
        .replace("centre = [-0.5, -0.2, 1.0]", "centre = [-0.7, 0.1, 1.0]")
        .replace("q_r = [-1.55, 0.0, 1.0]", "q_r = [-2.5, 0.0, 1.0]");
    assert_ne!(on_path, text);
    let path = write_temp("flockmesh-routed.toml", &on_path);
    let j = json_of(&path);
    assert_eq!(j["route"]["obstacle"], 0, "{}", j["route"]);
    // The waypoint is as far from the centre navigated as the goal is.
    let arr = |v: &Value| {
        Vec3::new(
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        )
    };
    let centre = arr(&j["orientation"]["centroid"]);
    let goal = Vec3::new(-2.5, 0.0, 1.0);
    let waypoint = arr(&j["route"]["waypoint"]);
    assert!(((waypoint - centre).norm() - (goal - centre).norm()).abs() < 1e-9);
    let out = explain(&[path.to_str().unwrap()]);
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("navigation routed around obstacle 0 via"),
        "{table}"
    );
}
