//! The run folder's rows turned into what the plots draw: one track per
//! agent over a common time axis, the UGVs' cluster centres and the
//! obstacles' positions over time.

use super::*;

/// The time axis (ascending) and every agent's track on it, agents in id
/// order so colours are stable.
pub(super) fn agent_tracks(
    file: &Path,
    rows: &[TrajectoryRow],
) -> Result<(Vec<f64>, Vec<AgentTrack>)> {
    if rows.is_empty() {
        bail!("{}: no rows", file.display());
    }
    // Ticks are written in order; index them by tick so the axis is
    // monotone whatever the writer did.
    let mut times: BTreeMap<u64, f64> = BTreeMap::new();
    for r in rows {
        times.entry(r.tick).or_insert(r.t);
    }
    let mut order: Vec<(u64, f64)> = times.into_iter().collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    let rank: BTreeMap<u64, usize> = order
        .iter()
        .enumerate()
        .map(|(k, (tick, _))| (*tick, k))
        .collect();
    let t: Vec<f64> = order.iter().map(|(_, t)| *t).collect();

    let mut agents: BTreeMap<&str, AgentTrack> = BTreeMap::new();
    for r in rows {
        let a = agents.entry(&r.id).or_insert_with(|| AgentTrack {
            id: r.id.clone(),
            kind: r.kind,
            q: vec![None; t.len()],
            p: vec![None; t.len()],
            safe: vec![None; t.len()],
        });
        let k = rank[&r.tick];
        a.q[k] = Some(r.q);
        a.p[k] = Some(r.p);
        a.safe[k] = r.safe;
    }
    Ok((t, agents.into_values().collect()))
}

/// Each UGV's cluster centre over time (ticks with an empty cluster left
/// out), UGVs in id order.
pub(super) fn cluster_tracks(rows: &[ClusterRow]) -> Vec<ClusterTrack> {
    let mut tracks: BTreeMap<&str, Vec<(f64, Vec3)>> = BTreeMap::new();
    for r in rows {
        let at = tracks.entry(&r.ugv).or_default();
        if let Some(c) = r.centre {
            at.push((r.t, c));
        }
    }
    tracks
        .into_iter()
        .map(|(ugv, mut at)| {
            at.sort_by(|a, b| a.0.total_cmp(&b.0));
            ClusterTrack {
                ugv: ugv.to_string(),
                at,
            }
        })
        .collect()
}

/// The obstacles as `resolved.json` declares them (their positions at
/// t = 0), with the recorded track of every one `obstacles.csv` lists.
pub(super) fn obstacle_tracks(
    declared: &[ResolvedObstacle],
    moving: &[ObstacleRow],
) -> Vec<ObstacleTrack> {
    let mut out: Vec<ObstacleTrack> = declared
        .iter()
        .filter_map(|o| {
            let (shape, at) = match o.kind {
                RawObstacleKind::Wall => {
                    let normal = Vec3::from(o.normal?).try_normalize(0.0)?;
                    (ObstacleShape::Wall { normal }, Vec3::from(o.point?))
                }
                RawObstacleKind::Sphere => (
                    ObstacleShape::Sphere { radius: o.radius? },
                    Vec3::from(o.centre?),
                ),
            };
            Some(ObstacleTrack {
                id: o.id.clone(),
                shape,
                moving: !o.waypoints.is_empty(),
                at: vec![(f64::NEG_INFINITY, at)],
            })
        })
        .collect();
    // Per obstacle id: its recorded positions and radius.
    type Recorded = (Vec<(f64, Vec3)>, f64);
    let mut tracks: BTreeMap<&str, Recorded> = BTreeMap::new();
    for r in moving {
        let entry = tracks.entry(&r.id).or_default();
        entry.0.push((r.t, r.centre));
        entry.1 = r.radius;
    }
    for (id, (mut at, radius)) in tracks {
        at.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Before the first recorded row the obstacle was where the first row says.
        at[0].0 = f64::NEG_INFINITY;
        match out.iter_mut().find(|o| o.id == id) {
            Some(o) => {
                o.at = at;
                o.moving = true;
            }
            None => out.push(ObstacleTrack {
                id: id.to_string(),
                shape: ObstacleShape::Sphere { radius },
                moving: true,
                at,
            }),
        }
    }
    out
}

/// The entry of `at` (ascending in time) in force at `t`: the last one not
/// after it.
pub(super) fn step_lookup(at: &[(f64, Vec3)], t: f64) -> Option<Vec3> {
    let idx = at.partition_point(|(ts, _)| *ts <= t);
    (idx > 0).then(|| at[idx - 1].1)
}

/// Wraps `deg` into `(centre − 180°, centre + 180°]`.
pub(super) fn wrap_deg_around(deg: f64, centre: f64) -> f64 {
    let mut x = (deg - centre).rem_euclid(360.0);
    if x > 180.0 {
        x -= 360.0;
    }
    centre + x
}
