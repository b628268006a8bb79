//! The fleet's Zenoh access control, by role, generated from its roster.
//!
//! Mutual TLS tells a node who is at the other end of a link (the common
//! name of its certificate); this module decides what each party may do,
//! as the `access_control` block of a Zenoh configuration. It is generated
//! rather than written by hand because Zenoh's rules name concrete
//! certificate names and keys, one set per robot, and a hand-kept list
//! drifts from the keys the binaries use: every key here comes from
//! [`Keys`], the same builders the agents publish with.
//!
//! Default deny; then, on links into this node (ingress):
//!
//! | party (certificate CN) | may |
//! |---|---|
//! | anyone on a TLS/QUIC link | subscribe, query, watch liveliness in the fleet |
//! | `mission` | put `goal`, `obstacles`, `obstacle/*`, `estop` (engage and clear), `flight` |
//! | `mocap` (the motion-capture bridge) | put `mocap/*` |
//! | robot `<id>` (its agent) | put its own `pose/<id>`, `pose/*/*/<id>`, `telemetry/<id>`, `robot/<id>/cmd`; declare its `alive/<id>` token; serve and answer queries on its `pose/<id>` and its replicas of `goal`, `obstacles` |
//! | a UGV `<id>` in addition | declare `coord/candidate/<id>`; put, serve and answer `coord/assignment` |
//! | `<id>.bridge` (the robot's driver) | put `robot/<id>/state`; subscribe to its `mocap/<id>` (stated although `anyone` covers it, so narrowing the read rule keeps it) |
//! | `ground` (the ground station) | declare `coord/candidate/<ground id>`; put `coord/assignment` |
//!
//! and everything in the fleet may leave this node (egress) to a TLS/QUIC
//! link: a router forwards what it let in. Zenoh enforces the rules on
//! each node's own links, so a router needs them and, in a peer-to-peer
//! mesh, every peer does. Nothing else may be published: `sim/clock`
//! belongs to simulations, which run on local meshes.

use flockmesh_schemas::{AgentId, FleetName, Keys};
use serde_json::{json, Value};

/// The certificate name of the mission station.
pub const MISSION_CN: &str = "mission";

/// The certificate name of the motion-capture bridge (the only party that
/// may publish `mocap/*`).
pub const MOCAP_CN: &str = "mocap";

/// The certificate name of the ground station (its router, and the
/// coordinator candidate it runs).
pub const GROUND_CN: &str = "ground";

/// The certificate name of robot `id`'s bridge (its driver process).
pub fn bridge_cn(id: &AgentId) -> String {
    format!("{id}.bridge")
}

/// Who is in the fleet, by role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FleetRoles {
    /// The fleet.
    pub fleet: FleetName,
    /// The UGVs: they stand for election and publish assignments.
    pub ugvs: Vec<AgentId>,
    /// The UAVs.
    pub uavs: Vec<AgentId>,
    /// The ground station's candidate id, if it stands for election.
    pub ground: Option<AgentId>,
}

/// Why a roster cannot become access control.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AclError {
    /// No robot at all.
    #[error("no robots: give the UGVs (--ugv) and the UAVs (--uav)")]
    NoRobots,
    /// The same id twice (among the robots and the ground candidate).
    #[error("id {id:?} is given twice (each robot has one role)")]
    Duplicate {
        /// The id.
        id: String,
    },
    /// A robot id that is a certificate name of another party.
    #[error("robot id {id:?} is the certificate name of the {party}; pick another id")]
    Reserved {
        /// The id.
        id: String,
        /// Whose name it is.
        party: &'static str,
    },
}

impl FleetRoles {
    fn check(&self) -> Result<(), AclError> {
        if self.ugvs.is_empty() && self.uavs.is_empty() {
            return Err(AclError::NoRobots);
        }
        let mut seen = std::collections::BTreeSet::new();
        for id in self.ugvs.iter().chain(&self.uavs).chain(&self.ground) {
            if !seen.insert(id.as_str()) {
                return Err(AclError::Duplicate {
                    id: id.as_str().to_owned(),
                });
            }
        }
        for id in self.ugvs.iter().chain(&self.uavs) {
            let party = match id.as_str() {
                MISSION_CN => "mission station",
                GROUND_CN => "ground station",
                MOCAP_CN => "motion-capture bridge",
                _ => continue,
            };
            return Err(AclError::Reserved {
                id: id.as_str().to_owned(),
                party,
            });
        }
        Ok(())
    }
}

/// Every message kind Zenoh's access control knows.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
];

/// What every certified party may do: read.
const READ_MESSAGES: [&str; 4] = [
    "declare_subscriber",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

fn rule(id: &str, flow: &str, messages: &[&str], key_exprs: Vec<String>) -> Value {
    json!({
        "id": id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": key_exprs,
    })
}

/// The collected rules, subjects and policies.
#[derive(Default)]
struct Block {
    rules: Vec<Value>,
    subjects: Vec<Value>,
    policies: Vec<Value>,
}

impl Block {
    /// A party known by its certificate name, with its ingress rules (by
    /// message kinds: puts, tokens, served queries).
    fn party(&mut self, cn: &str, grants: &[(&str, &[&str], Vec<String>)]) {
        let mut rule_ids = Vec::new();
        for (what, messages, keys) in grants {
            if keys.is_empty() {
                continue;
            }
            let id = format!("{cn}:{what}");
            self.rules
                .push(rule(&id, "ingress", messages, keys.clone()));
            rule_ids.push(id);
        }
        self.subjects
            .push(json!({ "id": cn, "cert_common_names": [cn] }));
        self.policies
            .push(json!({ "rules": rule_ids, "subjects": [cn] }));
    }
}

/// The `access_control` block for `roles` (the value of the key, not the
/// whole configuration).
pub fn access_control(roles: &FleetRoles) -> Result<Value, AclError> {
    roles.check()?;
    let keys = Keys::new(&roles.fleet);
    let fleet = keys.fleet_wildcard();
    let mut block = Block::default();
    block.rules.push(rule(
        "certified:read",
        "ingress",
        &READ_MESSAGES,
        vec![fleet.clone()],
    ));
    block.rules.push(rule(
        "certified:deliver",
        "egress",
        &ALL_MESSAGES,
        vec![fleet.clone()],
    ));
    block.subjects.push(json!({
        "id": "certified",
        "link_protocols": ["tls", "quic"],
    }));
    block.policies.push(json!({
        "rules": ["certified:read", "certified:deliver"],
        "subjects": ["certified"],
    }));
    block.party(
        MISSION_CN,
        &[(
            "put",
            &["put"],
            vec![
                keys.goal(),
                keys.obstacles(),
                keys.all_obstacles(),
                keys.estop(),
                keys.flight(),
            ],
        )],
    );
    block.party(MOCAP_CN, &[("put", &["put"], vec![keys.all_mocap()])]);
    let robots = roles
        .ugvs
        .iter()
        .map(|id| (id, true))
        .chain(roles.uavs.iter().map(|id| (id, false)));
    for (id, ugv) in robots {
        let mut puts = vec![
            keys.pose(id),
            keys.cell_poses_of(id),
            keys.telemetry(id),
            keys.robot_cmd(id),
        ];
        let mut tokens = vec![keys.alive(id)];
        let mut served = vec![keys.pose(id), keys.goal(), keys.obstacles()];
        if ugv {
            puts.push(keys.assignment());
            tokens.push(keys.candidate(id));
            served.push(keys.assignment());
        }
        block.party(
            id.as_str(),
            &[
                ("put", &["put"], puts),
                ("tokens", &["liveliness_token"], tokens),
                ("serve", &["declare_queryable", "reply"], served),
            ],
        );
        block.party(
            &bridge_cn(id),
            &[
                ("put", &["put"], vec![keys.robot_state(id)]),
                ("mocap", &["declare_subscriber"], vec![keys.mocap(id)]),
            ],
        );
    }
    if let Some(ground) = &roles.ground {
        block.party(
            GROUND_CN,
            &[
                ("put", &["put"], vec![keys.assignment()]),
                (
                    "tokens",
                    &["liveliness_token"],
                    vec![keys.candidate(ground)],
                ),
            ],
        );
    }
    Ok(json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": block.rules,
        "subjects": block.subjects,
        "policies": block.policies,
    }))
}

/// `{ access_control: … }` as JSON5 text to paste into a configuration:
/// one rule, subject or policy per line, so a reader can check each.
pub fn render(block: &Value) -> String {
    let mut out = String::from("{\n  access_control: {\n");
    out.push_str("    enabled: true,\n    default_permission: \"deny\",\n");
    for list in ["rules", "subjects", "policies"] {
        out.push_str(&format!("    {list}: [\n"));
        for item in block[list].as_array().into_iter().flatten() {
            out.push_str(&format!("      {item},\n"));
        }
        out.push_str("    ],\n");
    }
    out.push_str("  },\n}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(s: &str) -> AgentId {
        AgentId::new(s).unwrap()
    }

    fn roles() -> FleetRoles {
        FleetRoles {
            fleet: FleetName::new("lab").unwrap(),
            ugvs: vec![id("ugv1")],
            uavs: vec![id("uav1")],
            ground: Some(id("zz-ground")),
        }
    }

    /// The keys a party may use with `message` on ingress.
    fn granted(block: &Value, cn: &str, message: &str) -> Vec<String> {
        let policy = block["policies"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["subjects"][0] == cn)
            .unwrap_or_else(|| panic!("no policy for {cn}"));
        let mut keys = Vec::new();
        for rule_id in policy["rules"].as_array().unwrap() {
            let rule = block["rules"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["id"] == *rule_id)
                .unwrap();
            let messages = rule["messages"].as_array().unwrap();
            if rule["flows"] == json!(["ingress"]) && messages.iter().any(|m| m == message) {
                for k in rule["key_exprs"].as_array().unwrap() {
                    keys.push(k.as_str().unwrap().to_owned());
                }
            }
        }
        keys.sort();
        keys
    }

    #[test]
    fn each_role_gets_exactly_its_keys() {
        let block = access_control(&roles()).unwrap();
        let p = "flockmesh/v6/lab";
        assert_eq!(
            granted(&block, "mission", "put"),
            [
                format!("{p}/estop"),
                format!("{p}/flight"),
                format!("{p}/goal"),
                format!("{p}/obstacle/*"),
                format!("{p}/obstacles"),
            ]
        );
        assert_eq!(
            granted(&block, "uav1", "put"),
            [
                format!("{p}/pose/*/*/uav1"),
                format!("{p}/pose/uav1"),
                format!("{p}/robot/uav1/cmd"),
                format!("{p}/telemetry/uav1"),
            ]
        );
        assert_eq!(
            granted(&block, "uav1", "liveliness_token"),
            [format!("{p}/alive/uav1")]
        );
        assert_eq!(
            granted(&block, "ugv1", "liveliness_token"),
            [
                format!("{p}/alive/ugv1"),
                format!("{p}/coord/candidate/ugv1")
            ]
        );
        assert!(granted(&block, "ugv1", "put").contains(&format!("{p}/coord/assignment")));
        assert!(!granted(&block, "uav1", "reply").contains(&format!("{p}/coord/assignment")));
        assert_eq!(
            granted(&block, "uav1.bridge", "put"),
            [format!("{p}/robot/uav1/state")]
        );
        assert_eq!(
            granted(&block, "uav1.bridge", "declare_subscriber"),
            [format!("{p}/mocap/uav1")]
        );
        assert_eq!(granted(&block, "mocap", "put"), [format!("{p}/mocap/*")]);
        assert_eq!(
            granted(&block, "ground", "liveliness_token"),
            [format!("{p}/coord/candidate/zz-ground")]
        );
        assert_eq!(
            granted(&block, "ground", "put"),
            [format!("{p}/coord/assignment")]
        );
        // Nobody may put the simulation clock or another robot's state;
        // only the mission station gives flight orders, only the mocap
        // bridge measures.
        for cn in ["mission", "uav1", "ugv1", "uav1.bridge", "ground", "mocap"] {
            let puts = granted(&block, cn, "put");
            assert!(!puts.iter().any(|k| k.contains("sim/clock")), "{cn}");
            assert!(!puts.iter().any(|k| k.ends_with("/state")) || cn == "uav1.bridge");
            assert!(!puts.iter().any(|k| k.ends_with("/flight")) || cn == "mission");
            assert!(!puts.iter().any(|k| k.contains("/mocap/")) || cn == "mocap");
        }
        assert_eq!(block["default_permission"], "deny");
    }

    #[test]
    fn bad_rosters_are_refused_with_the_id() {
        let mut r = roles();
        r.uavs.push(id("ugv1"));
        assert_eq!(
            access_control(&r).unwrap_err(),
            AclError::Duplicate { id: "ugv1".into() }
        );
        let mut r = roles();
        r.ground = Some(id("uav1"));
        assert!(access_control(&r).is_err());
        let mut r = roles();
        r.uavs.push(id("mission"));
        let err = access_control(&r).unwrap_err().to_string();
        assert!(
            err.contains("\"mission\"") && err.contains("mission station"),
            "{err}"
        );
        let mut r = roles();
        r.uavs.push(id("mocap"));
        assert!(access_control(&r).is_err());
        let mut r = roles();
        r.ugvs.clear();
        r.uavs.clear();
        assert_eq!(access_control(&r).unwrap_err(), AclError::NoRobots);
    }
}
