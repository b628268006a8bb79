//! What a run folder holds, read back for the plots: the trajectory, the
//! clusters, the goal, the orientation reference and the obstacles.

use super::*;

pub(super) type P3 = [f64; 3];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    Uav,
    Ugv,
}

/// One agent's true state at every tick (`None` where the run has no row).
#[derive(Debug)]
pub(super) struct AgentTrack {
    pub(super) id: String,
    pub(super) kind: Kind,
    pub(super) q: Vec<Option<P3>>,
    pub(super) p: Vec<Option<P3>>,
    /// The safety filter's correction (m/s), where `trajectory.csv` has
    /// `safe_*`.
    pub(super) safe: Vec<Option<P3>>,
}

#[derive(Debug)]
pub(super) enum ObstacleShape {
    Sphere { radius: f64 },
    Wall { normal: P3 },
}

/// An obstacle and where it was: `(t, centre or wall point)`, ascending in
/// `t`; the entry with the largest `t <= now` applies.
#[derive(Debug)]
pub(super) struct ObstacleTrack {
    pub(super) id: String,
    pub(super) shape: ObstacleShape,
    pub(super) moving: bool,
    pub(super) at: Vec<(f64, P3)>,
}

impl ObstacleTrack {
    pub(super) fn position(&self, t: f64) -> P3 {
        step_lookup(&self.at, t).unwrap_or(self.at[0].1)
    }

    /// Distance from `q` to the obstacle's surface (negative inside).
    pub(super) fn surface_distance(&self, q: P3, t: f64) -> f64 {
        let c = self.position(t);
        match self.shape {
            ObstacleShape::Sphere { radius } => norm(sub(q, c)) - radius,
            ObstacleShape::Wall { normal } => dot(sub(q, c), normal).abs(),
        }
    }
}

#[derive(Debug)]
pub(super) struct Goal {
    /// `(from t, q_r, p_r)`, ascending in `t`, the first at `t = -inf`.
    pub(super) at: Vec<(f64, P3, P3)>,
}

impl Goal {
    pub(super) fn at(&self, t: f64) -> (P3, P3) {
        let mut cur = (self.at[0].1, self.at[0].2);
        for &(from, q, p) in &self.at {
            if from <= t {
                cur = (q, p);
            }
        }
        cur
    }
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
    pub(super) at: Vec<(f64, P3)>,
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
    pub(super) d_obs_uav: Option<f64>,
    pub(super) d_ugv: Option<f64>,
    pub(super) ugv_angle_deg: Option<f64>,
    /// `[safety]` per kind: `(enabled, separation_m)`.
    pub(super) safety_uav: Option<(bool, f64)>,
    pub(super) safety_ugv: Option<(bool, f64)>,
}

impl RunData {
    pub(super) fn load(dir: &Path) -> Result<Self> {
        let resolved_path = dir.join("resolved.json");
        let resolved: Value = if resolved_path.exists() {
            let text = std::fs::read_to_string(&resolved_path)
                .with_context(|| format!("reading {}", resolved_path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", resolved_path.display()))?
        } else {
            Value::Null
        };

        let (t, agents) = read_trajectory(&dir.join("trajectory.csv"))?;
        let clusters_path = dir.join("clusters.csv");
        let clusters = if clusters_path.exists() {
            read_clusters(&clusters_path)?
        } else {
            Vec::new()
        };
        let mut obstacles = static_obstacles(&resolved);
        let obstacles_path = dir.join("obstacles.csv");
        if obstacles_path.exists() {
            merge_moving_obstacles(&obstacles_path, &mut obstacles)?;
        }

        let name = lookup(&resolved, &["scenario", "name"])
            .or_else(|| lookup(&resolved, &["name"]))
            .and_then(Value::as_str)
            .map(str::to_string)
            .or_else(|| dir.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "run".to_string());

        let d_uav = lookup(&resolved, &["gains", "uav", "d"]).and_then(Value::as_f64);
        let d_obs_uav = lookup(&resolved, &["gains", "uav", "d_obs"]).and_then(Value::as_f64);
        let d_ugv = lookup(&resolved, &["ugv", "d_ugv"]).and_then(Value::as_f64);
        let ugv_angle_deg = lookup(&resolved, &["ugv", "angle_deg"])
            .and_then(Value::as_f64)
            .or_else(|| {
                lookup(&resolved, &["ugv", "angle_rad"])
                    .and_then(Value::as_f64)
                    .map(f64::to_degrees)
            });

        let safety_of = |kind: &str| {
            let enabled = lookup(&resolved, &["safety", kind, "enabled"])?.as_bool()?;
            let sep = lookup(&resolved, &["safety", kind, "separation_m"])?.as_f64()?;
            Some((enabled, sep))
        };
        let (safety_uav, safety_ugv) = (safety_of("uav"), safety_of("ugv"));

        let template = lookup(&resolved, &["formation"]).and_then(find_point_map);
        let mut desired = BTreeMap::new();
        let uavs: Vec<usize> = (0..agents.len())
            .filter(|&i| agents[i].kind == Kind::Uav)
            .collect();
        for (a, &i) in uavs.iter().enumerate() {
            for &j in &uavs[a + 1..] {
                let from_template = template.as_ref().and_then(|tpl| {
                    let si = tpl.get(&agents[i].id)?;
                    let sj = tpl.get(&agents[j].id)?;
                    Some(norm(sub(*si, *sj)))
                });
                if let Some(dij) = from_template.or(d_uav) {
                    desired.insert((i, j), dij);
                }
            }
        }

        Ok(RunData {
            name,
            t,
            agents,
            obstacles,
            goal: parse_goal(&resolved),
            orientation: parse_orientation(&resolved),
            clusters,
            desired,
            d_obs_uav,
            d_ugv,
            ugv_angle_deg,
            safety_uav,
            safety_ugv,
        })
    }

    pub(super) fn uav_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == Kind::Uav)
            .collect()
    }

    pub(super) fn ugv_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == Kind::Ugv)
            .collect()
    }

    /// Centroid position and velocity of the UAVs (of every agent when there
    /// are none) at tick `k`; `None` if an agent has no row at that tick.
    pub(super) fn centroid(&self, k: usize) -> Option<(P3, P3)> {
        let mut members = self.uav_indices();
        if members.is_empty() {
            members = (0..self.agents.len()).collect();
        }
        let n = members.len() as f64;
        let mut q = [0.0; 3];
        let mut p = [0.0; 3];
        for &i in &members {
            q = add(q, self.agents[i].q[k]?);
            p = add(p, self.agents[i].p[k]?);
        }
        Some((scale(q, 1.0 / n), scale(p, 1.0 / n)))
    }

    pub(super) fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    pub(super) fn colour(&self, i: usize) -> RGBColor {
        PALETTE[i % PALETTE.len()]
    }
}

pub(super) fn lookup<'a>(v: &'a Value, path: &[&str]) -> Option<&'a Value> {
    let mut cur = v;
    for key in path {
        cur = cur.get(key)?;
    }
    Some(cur)
}

pub(super) fn as_p3(v: &Value) -> Option<P3> {
    match v {
        Value::Array(a) if a.len() == 3 => Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?]),
        Value::Object(o) => Some([
            o.get("x")?.as_f64()?,
            o.get("y")?.as_f64()?,
            o.get("z")?.as_f64()?,
        ]),
        _ => None,
    }
}

/// Finds the first object (depth first, in key order) whose values are all
/// 3-vectors: the resolved shape template, however the runner nests it.
pub(super) fn find_point_map(v: &Value) -> Option<BTreeMap<String, P3>> {
    match v {
        Value::Object(o) => {
            if o.len() >= 2 {
                let pts: Option<BTreeMap<String, P3>> = o
                    .iter()
                    .map(|(k, v)| as_p3(v).map(|p| (k.clone(), p)))
                    .collect();
                if pts.is_some() {
                    return pts;
                }
            }
            o.values().find_map(find_point_map)
        }
        Value::Array(a) => a.iter().find_map(find_point_map),
        _ => None,
    }
}

pub(super) fn parse_goal(resolved: &Value) -> Option<Goal> {
    let g = lookup(resolved, &["goal"])?;
    if g.is_null() {
        return None;
    }
    let q = as_p3(g.get("q")?)?;
    let p = g.get("p").and_then(as_p3).unwrap_or([0.0; 3]);
    let mut at = vec![(f64::NEG_INFINITY, q, p)];
    if let Some(wps) = g.get("waypoints").and_then(Value::as_array) {
        for w in wps {
            let (Some(t), Some(q)) = (
                w.get("t_s").or_else(|| w.get("t")).and_then(Value::as_f64),
                w.get("q").and_then(as_p3),
            ) else {
                continue;
            };
            let p = w.get("p").and_then(as_p3).unwrap_or([0.0; 3]);
            at.push((t, q, p));
        }
    }
    at.sort_by(|a, b| a.0.total_cmp(&b.0));
    Some(Goal { at })
}

pub(super) fn parse_orientation(resolved: &Value) -> Option<Orientation> {
    let o = lookup(resolved, &["orientation"])?;
    let agent = o.get("agent")?.as_str()?.to_string();
    let reference_deg = o.get("reference_deg").and_then(Value::as_f64).or_else(|| {
        o.get("reference_rad")
            .and_then(Value::as_f64)
            .map(f64::to_degrees)
    })?;
    Some(Orientation {
        reference_deg,
        agent,
    })
}

/// Obstacles as declared in `resolved.json` (their initial positions).
pub(super) fn static_obstacles(resolved: &Value) -> Vec<ObstacleTrack> {
    let Some(list) = lookup(resolved, &["obstacles"]).and_then(Value::as_array) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (n, o) in list.iter().enumerate() {
        let id = o
            .get("id")
            .and_then(Value::as_str)
            .map(str::to_string)
            .unwrap_or_else(|| format!("o{}", n + 1));
        let kind = o.get("kind").and_then(Value::as_str).unwrap_or("sphere");
        let moving = o
            .get("waypoints")
            .and_then(Value::as_array)
            .is_some_and(|w| !w.is_empty());
        let track = if kind == "wall" {
            let (Some(point), Some(normal)) = (
                o.get("point").and_then(as_p3),
                o.get("normal").and_then(as_p3),
            ) else {
                continue;
            };
            let len = norm(normal);
            if len <= 0.0 {
                continue;
            }
            ObstacleTrack {
                id,
                shape: ObstacleShape::Wall {
                    normal: scale(normal, 1.0 / len),
                },
                moving,
                at: vec![(f64::NEG_INFINITY, point)],
            }
        } else {
            let (Some(centre), Some(radius)) = (
                o.get("centre").and_then(as_p3),
                o.get("radius").and_then(Value::as_f64),
            ) else {
                continue;
            };
            ObstacleTrack {
                id,
                shape: ObstacleShape::Sphere { radius },
                moving,
                at: vec![(f64::NEG_INFINITY, centre)],
            }
        };
        out.push(track);
    }
    out
}
