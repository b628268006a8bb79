//! `[[faults]]` validation: every error names the field and the value.

use flockmesh_simbridge::scenario::{FaultAction, FaultKey, Scenario};

const BASE: &str = r#"
[scenario]
name = "f"
duration_s = 2.0
dt_s = 0.02
[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]
"#;

fn load(faults: &str) -> Result<Scenario, String> {
    Scenario::from_toml_str(&format!("{BASE}\n{faults}"), "<inline>").map_err(|e| e.to_string())
}

#[test]
fn valid_faults_resolve_to_ticks() {
    let s = load(
        "[[faults]]\nt_s = 0.1\nkind = \"kill\"\nagent = \"uav1\"\n\n[[faults]]\nt_s = 1.0\n\
         kind = \"garbage\"\nkey = \"goal\"\ncount = 7\n\n[[faults]]\nt_s = 1.5\nkind = \"estop\"\n",
    )
    .expect("valid");
    let f = s.faults();
    assert_eq!(f.len(), 3);
    assert_eq!(f[0].tick, 5);
    assert_eq!(
        f[0].action,
        FaultAction::Kill {
            agent: "uav1".into()
        }
    );
    assert_eq!(f[1].tick, 50);
    assert_eq!(
        f[1].action,
        FaultAction::Garbage {
            agent: None,
            key: FaultKey::Goal,
            count: 7
        }
    );
    assert_eq!(f[2].action, FaultAction::Estop);
}

#[test]
fn errors_name_the_field() {
    let e = load("[[faults]]\nt_s = 0.1\nkind = \"kill\"\nagent = \"uav9\"\n").unwrap_err();
    assert!(e.contains("faults[0].agent = \"uav9\""), "{e}");
    let e = load("[[faults]]\nt_s = 0.1\nkind = \"pause\"\n").unwrap_err();
    assert!(e.contains("faults[0].agent"), "{e}");
    let e = load("[[faults]]\nt_s = 5.0\nkind = \"estop\"\n").unwrap_err();
    assert!(e.contains("faults[0].t_s = 5"), "{e}");
    let e = load("[[faults]]\nt_s = 0.1\nkind = \"garbage\"\nagent = \"uav1\"\n").unwrap_err();
    assert!(e.contains("faults[0].key"), "{e}");
    let e = load(
        "[[faults]]\nt_s = 0.1\nkind = \"garbage\"\nagent = \"uav1\"\nkey = \"cmd\"\ncount = 0\n",
    )
    .unwrap_err();
    assert!(e.contains("faults[0].count = 0"), "{e}");
    let e = load("[[faults]]\nt_s = 0.1\nkind = \"estop\"\ncount = 3\n").unwrap_err();
    assert!(e.contains("faults[0].count"), "{e}");
    let e = load("[[faults]]\nt_s = 0.1\nkind = \"explode\"\n").unwrap_err();
    assert!(e.contains("explode"), "{e}");
}
