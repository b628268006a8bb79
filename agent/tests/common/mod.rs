//! Helpers shared by the integration tests.
#![allow(dead_code)]

use flockmesh_agent::law::{
    compute_terms, Dynamics, Formation, Gains, LawInput, LawState, Neighbour, Terms, Vec3,
};

/// A neighbour list: agent `i` sees every other agent of the flock.
pub fn others(ids: &[String], qs: &[Vec3], ps: &[Vec3], i: usize) -> Vec<Neighbour> {
    (0..qs.len())
        .filter(|&j| j != i)
        .map(|j| Neighbour {
            id: ids[j].as_str().into(),
            q: qs[j],
            p: ps[j],
        })
        .collect()
}

/// The law's terms for agent `i` of a flock (no obstacles, goal or
/// orientation), with a fresh integral.
pub fn flock_terms(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    ids: &[String],
    qs: &[Vec3],
    ps: &[Vec3],
    i: usize,
) -> Terms {
    let ns = others(ids, qs, ps, i);
    let input = LawInput {
        id: &ids[i],
        q: qs[i],
        p: ps[i],
        neighbours: &ns,
        obstacles: &[],
        goal: None,
        orientation: None,
    };
    let mut st = LawState::default();
    match compute_terms(gains, formation, dynamics, &input, &mut st, 0.1) {
        Ok(out) => out.terms,
        Err(e) => panic!("law refused a finite configuration: {e}"),
    }
}

pub fn ids(n: usize) -> Vec<String> {
    (0..n).map(|k| format!("a{k}")).collect()
}
