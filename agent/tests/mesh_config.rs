//! The agent config file: defaults, overrides, and errors that name the
//! field and the value.

use std::time::Duration;

use flockmesh_agent::config::{AgentConfig, DriverKind, Overrides, RawAgentConfig, Timing};
use flockmesh_agent::step::RobotKind;

fn err(text: &str) -> String {
    AgentConfig::from_toml(text).unwrap_err().to_string()
}

#[test]
fn defaults_fill_a_minimal_file() {
    let c = AgentConfig::from_toml("id = \"uav1\"\nkind = \"uav\"\n").unwrap();
    assert_eq!(c.id.as_str(), "uav1");
    assert_eq!(c.fleet.as_str(), "default");
    assert_eq!(c.rate_hz, 50.0);
    assert_eq!(c.driver, DriverKind::Sim);
    assert_eq!(c.timing, Timing::Realtime);
    assert_eq!(c.neighbour_delay_ticks, 0);
    assert_eq!(c.lockstep_timeout, Duration::from_secs(5));
    assert_eq!(c.hold_after, Duration::from_millis(500));
    assert_eq!(c.stop_after, Duration::from_secs(2));
    // Table 6.1: r = k * d = 7 * 0.5.
    assert_eq!(c.gains.r, 3.5);
    assert!(c.ugv.is_none());
}

#[test]
fn a_ugv_file_with_shape_and_coupling() {
    let c = AgentConfig::from_toml(
        "id = \"ugv1\"\nkind = \"ugv\"\ntiming = \"lockstep\"\nneighbour_delay_ticks = 1\n\
         [gains]\nc1_beta = 2.0\n[formation]\nkind = \"shape\"\n\
         [formation.points]\nuav1 = [0.0, 0.0, 0.0]\nuav2 = [0.5, 0.0, 0.0]\n\
         [limits]\nmax_speed = 0.5\n[ugv]\nd_ugv = 0.5\nangle_deg = 180.0\npeer_radius = 0.15\n",
    )
    .unwrap();
    assert_eq!(c.kind, RobotKind::Ugv);
    assert_eq!(c.gains.c1_beta, 2.0);
    let u = c.ugv.unwrap();
    assert_eq!(u.angle_rad, std::f64::consts::PI);
    assert_eq!(c.limits.max_speed, Some(0.5));
}

#[test]
fn overrides_win_over_the_file() {
    let mut raw: RawAgentConfig = toml::from_str("id = \"uav1\"\nkind = \"uav\"\n").unwrap();
    raw.apply(&Overrides {
        id: Some("uav7".into()),
        rate_hz: Some(100.0),
        timing: Some(Timing::Lockstep),
        ..Overrides::default()
    });
    let c = AgentConfig::from_raw(&raw).unwrap();
    assert_eq!(c.id.as_str(), "uav7");
    assert_eq!(c.rate_hz, 100.0);
    assert_eq!(c.timing, Timing::Lockstep);
}

#[test]
fn errors_name_the_field_and_the_value() {
    assert!(err("id = \"uav1\"\nkind = \"uav\"\nbogus = 1\n").contains("bogus"));
    assert_eq!(
        err("kind = \"uav\"\n"),
        "id is required (in the file or as --id)"
    );
    assert!(err("id = \"a/b\"\nkind = \"uav\"\n").starts_with("id = \"a/b\""));
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nrate_hz = -5.0\n"),
        "rate_hz = -5: must be finite, > 0 and <= 10000"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nneighbour_delay_ticks = 501\n"),
        "neighbour_delay_ticks = 501: must be 0 to 500"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nreceive_loss = 1.0\n"),
        "receive_loss = 1: must be in [0, 1)"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\ntiming = \"lockstep\"\nreceive_loss = 0.1\n"),
        "receive_loss = 0.1: realtime only (a lost pose would stall a lockstep tick until its timeout)"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nreceive_delay_ms = -1.0\n"),
        "receive_delay_ms = -1: must be in [0, 10000] ms"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\ntiming = \"lockstep\"\nreceive_jitter_ms = 5.0\n"),
        "receive_jitter_ms = 5: realtime only (lockstep delays by neighbour_delay_ticks)"
    );
    assert!(
        err("id = \"u\"\nkind = \"uav\"\ndriver = \"external\"\ntiming = \"lockstep\"\n")
            .starts_with("timing = \"lockstep\": lockstep needs driver = \"sim\"")
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nhold_after_s = 1.0\nstop_after_s = 0.5\n"),
        "stop_after_s = 0.5: must be >= hold_after_s"
    );
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\nstaleness_s = 1.0\ngone_after_s = 0.5\n"),
        "gone_after_s = 0.5: must be >= staleness_s"
    );
    assert!(err("id = \"u\"\nkind = \"ugv\"\n").starts_with("ugv is required"));
    assert_eq!(
        err("id = \"u\"\nkind = \"uav\"\n[formation]\nkind = \"ring\"\n"),
        "formation.kind = \"ring\": must be \"lattice\" or \"shape\""
    );
}

#[test]
fn values_past_the_physical_bounds_are_refused() {
    let uav = "id = \"uav1\"\nkind = \"uav\"\n";
    assert_eq!(
        err(&format!(
            "{uav}[limits]\ngeofence = {{ min = [-1e160, -1.0, 0.0], max = [1.0, 1.0, 2.0] }}\n"
        )),
        "limits.geofence.min = [-1e160, -1, 0]: every component must be finite and within \
         +-10000 m (limits::MAX_POSITION_M)"
    );
    assert_eq!(
        err(&format!("{uav}[limits]\nmax_speed = 1e160\n")),
        "limits.max_speed = 1e160: must be at most 100 m/s (limits::MAX_SPEED_M_S)"
    );
    assert_eq!(
        err(&format!(
            "{uav}[formation]\nkind = \"shape\"\n[formation.points]\nuav1 = [0.0, 0.0, 0.0]\n\
             uav2 = [1e160, 0.0, 0.0]\n"
        )),
        "formation.points.uav2 = [1e160, 0, 0]: every component must be finite and within \
         +-10000 m (limits::MAX_POSITION_M)"
    );
    assert_eq!(
        err(
            "id = \"ugv1\"\nkind = \"ugv\"\n[ugv]\nd_ugv = 1e160\nangle_deg = 0.0\n\
             peer_radius = 0.1\n"
        ),
        "ugv.d_ugv = 1e160: must be at most 10000 m (limits::MAX_LENGTH_M)"
    );
}
