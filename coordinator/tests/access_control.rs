//! The generated access control is what Zenoh 1.10 accepts: rendered as
//! JSON5, read back by Zenoh's own configuration parser, unchanged.

use flockmesh_coordinator::acl::{access_control, render, FleetRoles};
use flockmesh_schemas::{AgentId, FleetName};

#[test]
fn the_rendered_block_is_a_valid_zenoh_access_control() {
    let id = |s: &str| AgentId::new(s).unwrap();
    let roles = FleetRoles {
        fleet: FleetName::new("lab").unwrap(),
        ugvs: vec![id("ugv1"), id("ugv2")],
        uavs: vec![id("uav1")],
        ground: Some(id("zz-ground")),
    };
    let block = access_control(&roles).unwrap();
    let text = render(&block);
    let config = zenoh::Config::from_json5(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let back: serde_json::Value =
        serde_json::from_str(&config.get_json("access_control").unwrap()).unwrap();
    // Zenoh fills in the optional fields it has defaults for; everything we
    // wrote is there as written.
    for list in ["rules", "subjects", "policies"] {
        let ours = block[list].as_array().unwrap();
        let theirs = back[list].as_array().unwrap();
        assert_eq!(ours.len(), theirs.len(), "{list}");
        for (a, b) in ours.iter().zip(theirs) {
            for (k, v) in a.as_object().unwrap() {
                assert_eq!(&b[k], v, "{list}: {k} of {a}");
            }
        }
    }
    assert_eq!(back["enabled"], true);
    assert_eq!(back["default_permission"], "deny");
}
