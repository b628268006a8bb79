//! Helpers shared by the simbridge integration tests.

#![allow(dead_code)]

use std::path::PathBuf;

use flockmesh_simbridge::scenario::{Scenario, ScenarioError};

/// Writes `text` into `name` inside a fresh temporary folder.
pub fn write_temp(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(name);
    std::fs::write(&path, text).expect("write scenario");
    (dir, path)
}

/// Loads scenario text through a real file, as users do.
pub fn load(text: &str) -> Result<Scenario, ScenarioError> {
    let (_dir, path) = write_temp("scenario.toml", text);
    Scenario::load(&path)
}

/// Parses scenario text that must be valid.
pub fn scenario(text: &str) -> Scenario {
    match Scenario::from_toml_str(text, "<test>") {
        Ok(s) => s,
        Err(e) => panic!("test scenario refused: {e}"),
    }
}

/// Two UAVs, no noise, no goal: the smallest scenario with a neighbour.
pub const TWO_UAVS: &str = r#"
[scenario]
name = "two"
dt_s = 0.02
duration_s = 0.1
neighbour_delay_ticks = 0

[[agents]]
id = "b"
kind = "uav"
q = [0.8, 0.1, 1.0]
p = [0.0, 0.05, 0.0]

[[agents]]
id = "a"
kind = "uav"
q = [0.0, 0.0, 1.0]
"#;

/// Four UAVs with noise, a goal, an obstacle and expectations.
pub const FOUR_UAVS: &str = r#"
[scenario]
name = "four"
dt_s = 0.02
duration_s = 2.0
seed = 7

[gains.uav]
c1_delta = 0.25

[formation]
kind = "shape"
shape = "square"

[[agents]]
id = "uav1"
kind = "uav"
q = [0.6, 0.5, 1.0]
[[agents]]
id = "uav2"
kind = "uav"
q = [-0.4, 0.8, 1.0]
[[agents]]
id = "uav3"
kind = "uav"
q = [-0.7, -0.3, 1.0]
[[agents]]
id = "uav4"
kind = "uav"
q = [0.3, -0.9, 1.0]

[goal]
q = [-1.0, 0.0, 1.0]

[orientation]
reference_deg = 45.0
agent = "uav1"

[[obstacles]]
id = "o1"
kind = "sphere"
centre = [0.0, 2.0, 1.0]
radius = 0.25

[noise]
mean = 0.0
std_dev = 0.001

[limits.uav]
max_speed = 1.0

[expect]
goal_error_final_max_m = 100.0
min_inter_agent_distance_min_m = 1000.0
"#;
