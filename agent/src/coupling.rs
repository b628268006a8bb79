//! The UGV → cluster coupling (thesis §3.3, DESIGN §4), as one pure
//! function both the pure simulator and the mesh agent call, so a UGV gets
//! the same control inputs bit for bit whichever runner computes them.
//!
//! A UGV follows its cluster of UAVs as a two-agent formation:
//! - one virtual α-neighbour, `cluster-<ugv>`, at the members' centroid
//!   projected to the UGV's own height (the thesis works in the plane), with
//!   the members' mean planar velocity;
//! - a pair template: the virtual point at the origin, the UGV at `d_ugv`
//!   in direction `angle` (so the vector centre → UGV is held at `angle`);
//! - an orientation reference `angle` with the UGV itself as the
//!   orientation agent;
//! - every other UGV as a sphere of radius `peer_radius`, appended after the
//!   scenario's obstacles.
//!
//! Sums run in the order given (callers sort by id), so the result is
//! deterministic.

use std::collections::BTreeMap;

use crate::law::{Formation, LawError, Neighbour, Obstacle, OrientationRef, Vec3};

/// Prefix of a UGV's virtual cluster neighbour id.
pub const VIRTUAL_PREFIX: &str = "cluster-";

/// The coupling parameters of a UGV (scenario `[ugv]`, agent config `[ugv]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UgvCoupling {
    /// Distance UGV ↔ cluster centre (m, > 0).
    pub d_ugv: f64,
    /// Angle of the vector cluster centre → UGV (rad).
    pub angle_rad: f64,
    /// Radius of the sphere each other UGV presents (m, ≥ 0).
    pub peer_radius: f64,
}

/// What a UGV's control step takes from its cluster and its peers.
#[derive(Clone, Debug, PartialEq)]
pub struct UgvStepInputs {
    /// The one virtual α-neighbour (the cluster centre at the UGV's height).
    pub neighbours: Vec<Neighbour>,
    /// The spheres of the other UGVs, to append to the scenario obstacles.
    pub obstacles: Vec<Obstacle>,
    /// `angle` about the UGV as orientation agent.
    pub orientation: OrientationRef,
    /// The members' centroid (3-D, not projected).
    pub centre: Vec3,
    /// Distance from the UGV's measured position to the virtual neighbour (m).
    pub distance_m: f64,
}

/// The id of `ugv`'s virtual cluster neighbour: `cluster-<ugv>`.
pub fn virtual_neighbour_id(ugv: &str) -> String {
    format!("{VIRTUAL_PREFIX}{ugv}")
}

/// The pair formation of a UGV and its virtual cluster agent: the virtual
/// point at the origin, the UGV at `d_ugv` in direction `angle_rad`.
pub fn ugv_formation(ugv_id: &str, coupling: &UgvCoupling) -> Result<Formation, LawError> {
    let mut template = BTreeMap::new();
    template.insert(virtual_neighbour_id(ugv_id), Vec3::zeros());
    template.insert(
        ugv_id.to_string(),
        Vec3::new(coupling.angle_rad.cos(), coupling.angle_rad.sin(), 0.0) * coupling.d_ugv,
    );
    Formation::shape(template)
}

/// The coupling inputs of UGV `ugv_id` at measured position `q`, given its
/// cluster members' `(q, p)` (id order) and the other UGVs' positions (id
/// order, without this one). `None` when the cluster is empty: the UGV has
/// nothing to follow and holds position (zero command).
pub fn ugv_step_inputs(
    ugv_id: &str,
    q: Vec3,
    members: &[(Vec3, Vec3)],
    other_ugvs: &[Vec3],
    coupling: &UgvCoupling,
) -> Option<UgvStepInputs> {
    if members.is_empty() {
        return None;
    }
    let count = members.len() as f64;
    let centre = members.iter().map(|m| m.0).sum::<Vec3>() / count;
    let velocity = members.iter().map(|m| m.1).sum::<Vec3>() / count;
    let virtual_agent = Neighbour {
        id: virtual_neighbour_id(ugv_id).into(),
        q: Vec3::new(centre.x, centre.y, q.z),
        p: Vec3::new(velocity.x, velocity.y, 0.0),
    };
    let distance_m = (virtual_agent.q - q).norm();
    let obstacles = other_ugvs
        .iter()
        .map(|&centre| Obstacle::Sphere {
            centre,
            radius: coupling.peer_radius,
        })
        .collect();
    Some(UgvStepInputs {
        neighbours: vec![virtual_agent],
        obstacles,
        orientation: OrientationRef {
            reference_rad: coupling.angle_rad,
            agent: ugv_id.to_string(),
        },
        centre,
        distance_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const COUPLING: UgvCoupling = UgvCoupling {
        d_ugv: 0.5,
        angle_rad: std::f64::consts::PI,
        peer_radius: 0.15,
    };

    #[test]
    fn empty_cluster_gives_nothing_to_follow() {
        assert!(ugv_step_inputs("ugv1", Vec3::zeros(), &[], &[], &COUPLING).is_none());
    }

    #[test]
    fn virtual_agent_is_the_planar_centroid_at_the_ugv_height() {
        let members = [
            (Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.2, 0.0, 0.4)),
            (Vec3::new(0.0, 2.0, 1.5), Vec3::new(0.0, 0.4, -0.2)),
        ];
        let out = ugv_step_inputs(
            "ugv1",
            Vec3::new(0.5, 0.0, 0.1),
            &members,
            &[Vec3::new(3.0, 0.0, 0.0)],
            &COUPLING,
        )
        .expect("a non-empty cluster");
        assert_eq!(out.neighbours.len(), 1);
        assert_eq!(&*out.neighbours[0].id, "cluster-ugv1");
        assert_eq!(out.neighbours[0].q, Vec3::new(0.5, 1.0, 0.1));
        assert_eq!(out.neighbours[0].p, Vec3::new(0.1, 0.2, 0.0));
        assert_eq!(out.centre, Vec3::new(0.5, 1.0, 1.25));
        assert!((out.distance_m - 1.0).abs() < 1e-15);
        assert_eq!(
            out.obstacles,
            vec![Obstacle::Sphere {
                centre: Vec3::new(3.0, 0.0, 0.0),
                radius: 0.15
            }]
        );
        assert_eq!(out.orientation.agent, "ugv1");
        assert_eq!(out.orientation.reference_rad, std::f64::consts::PI);
    }

    #[test]
    fn pair_template_holds_d_ugv() {
        let formation = ugv_formation("ugv1", &COUPLING).expect("valid template");
        let gains = crate::law::GainsConfig::default()
            .resolve()
            .expect("defaults resolve");
        let d = formation.desired_distance(&gains, "ugv1", "cluster-ugv1");
        assert!((d - 0.5).abs() < 1e-12, "d = {d}");
    }
}
