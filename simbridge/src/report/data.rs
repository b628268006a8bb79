//! What the plots need from a run folder: the typed folder
//! ([`RunFolder`]) arranged per agent, obstacle and UGV over one time axis.

use super::*;

/// One agent's true state at every tick (`None` where the run has no row).
#[derive(Debug)]
pub(super) struct AgentTrack {
    pub(super) id: String,
    pub(super) kind: RobotKind,
    pub(super) q: Vec<Option<Vec3>>,
    pub(super) p: Vec<Option<Vec3>>,
    /// The safety filter's correction (m/s), where `trajectory.csv` has
    /// `safe_*`.
    pub(super) safe: Vec<Option<Vec3>>,
}

#[derive(Debug)]
pub(super) enum ObstacleShape {
    Sphere { radius: f64 },
    Wall { normal: Vec3 },
}

/// An obstacle and where it was: `(t, centre or wall point)`, ascending in
/// `t`; the entry with the largest `t <= now` applies.
#[derive(Debug)]
pub(super) struct ObstacleTrack {
    pub(super) id: String,
    pub(super) shape: ObstacleShape,
    pub(super) moving: bool,
    pub(super) at: Vec<(f64, Vec3)>,
}

impl ObstacleTrack {
    pub(super) fn position(&self, t: f64) -> Vec3 {
        step_lookup(&self.at, t).unwrap_or(self.at[0].1)
    }

    /// Distance from `q` to the obstacle's surface (negative inside).
    pub(super) fn surface_distance(&self, q: Vec3, t: f64) -> f64 {
        let c = self.position(t);
        match self.shape {
            ObstacleShape::Sphere { radius } => (q - c).norm() - radius,
            ObstacleShape::Wall { normal } => (q - c).dot(&normal).abs(),
        }
    }
}

#[derive(Debug)]
pub(super) struct Goal {
    /// `(from t, q_r, p_r)`, ascending in `t`, the first at `t = -inf`.
    pub(super) at: Vec<(f64, Vec3, Vec3)>,
}

#[derive(Debug)]
pub(super) struct Orientation {
    pub(super) reference_deg: f64,
    pub(super) agent: String,
}

/// The cluster centre assigned to one UGV over time.
#[derive(Debug)]
pub(super) struct ClusterTrack {
    pub(super) ugv: String,
    pub(super) at: Vec<(f64, Vec3)>,
}

/// Everything the plots need, loaded from a run folder.
#[derive(Debug)]
pub(super) struct RunData {
    pub(super) name: String,
    pub(super) t: Vec<f64>,
    pub(super) agents: Vec<AgentTrack>,
    pub(super) obstacles: Vec<ObstacleTrack>,
    pub(super) goal: Option<Goal>,
    pub(super) orientation: Option<Orientation>,
    pub(super) clusters: Vec<ClusterTrack>,
    /// Desired distance of every UAV pair `(i, j)`, `i < j` in agent order.
    pub(super) desired: BTreeMap<(usize, usize), f64>,
    pub(super) d_obs_uav: f64,
    pub(super) d_ugv: Option<f64>,
    pub(super) ugv_angle_deg: Option<f64>,
    /// `[safety]` per kind: `(enabled, separation_m)`.
    pub(super) safety_uav: (bool, f64),
    pub(super) safety_ugv: (bool, f64),
    /// The metrics' time series as the run recorded them.
    pub(super) series: Vec<SeriesRow>,
}

impl RunData {
    /// `staged`: the runner's own folder before it commits (no marker check).
    pub(super) fn load(dir: &Path, staged: bool) -> Result<Self> {
        let folder = if staged {
            RunFolder::read_staged(dir)?
        } else {
            RunFolder::open(dir)?
        };
        let r = &folder.resolved;
        let (t, agents) = agent_tracks(&dir.join(files::TRAJECTORY), &folder.trajectory)?;
        let mut desired = BTreeMap::new();
        let uavs: Vec<usize> = (0..agents.len())
            .filter(|&i| agents[i].kind == RobotKind::Uav)
            .collect();
        for (a, &i) in uavs.iter().enumerate() {
            for &j in &uavs[a + 1..] {
                let from_template = r.formation.points.as_ref().and_then(|tpl| {
                    let si = Vec3::from(*tpl.get(&agents[i].id)?);
                    let sj = Vec3::from(*tpl.get(&agents[j].id)?);
                    Some((si - sj).norm())
                });
                desired.insert((i, j), from_template.unwrap_or(r.gains.uav.d));
            }
        }
        let goal = r.goal.as_ref().map(|g| {
            let mut at = vec![(f64::NEG_INFINITY, Vec3::from(g.q), Vec3::from(g.p))];
            at.extend(
                g.waypoints
                    .iter()
                    .map(|w| (w.t_s, Vec3::from(w.q), Vec3::from(w.p))),
            );
            at.sort_by(|a, b| a.0.total_cmp(&b.0));
            Goal { at }
        });
        let safety = |s: &flockmesh_agent::safety::SafetyParams| (s.enabled, s.separation_m);
        Ok(RunData {
            name: r.scenario.name.clone(),
            t,
            agents,
            obstacles: obstacle_tracks(&r.obstacles, &folder.obstacles),
            goal,
            orientation: r.orientation.as_ref().map(|o| Orientation {
                reference_deg: o.reference_deg,
                agent: o.agent.clone(),
            }),
            clusters: cluster_tracks(&folder.clusters),
            desired,
            d_obs_uav: r.gains.uav.d_obs,
            d_ugv: r.ugv.as_ref().map(|u| u.d_ugv),
            ugv_angle_deg: r.ugv.as_ref().map(|u| u.angle_deg),
            safety_uav: safety(&r.safety.uav),
            safety_ugv: safety(&r.safety.ugv),
            series: folder.series,
        })
    }

    pub(super) fn uav_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == RobotKind::Uav)
            .collect()
    }

    pub(super) fn ugv_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == RobotKind::Ugv)
            .collect()
    }

    pub(super) fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    pub(super) fn colour(&self, i: usize) -> RGBColor {
        PALETTE[i % PALETTE.len()]
    }
}
