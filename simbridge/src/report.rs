//! Plots of a finished run, drawn like the thesis's figures.
//!
//! [`render`] reads a run folder (the layout every runner writes:
//! `trajectory.csv`, `clusters.csv`, `obstacles.csv`, `resolved.json`) and
//! writes PNG files beside it: the paths in the x–y plane, the inter-agent
//! distances against their desired values, the centroid-to-goal error, the
//! formation's orientation, the distances to obstacles against `d_obs` and
//! the UGV-to-cluster distances against `d_ugv`. It works from the files
//! alone, so the same plots come out of a pure run, a mesh run or a run
//! recorded on robots.
//!
//! Every series is recomputed from the trajectory rather than read from
//! `metrics.json`, because the plots need the whole time series and the
//! metrics hold only summaries. Quantities follow DESIGN §7 and the thesis:
//! distances between UAVs are Euclidean (3-D), the orientation `δ_c` is the
//! angle about z of the vector from the UAV centroid to the orientation
//! agent, and the UGV-to-cluster distance is measured in the x–y plane (the
//! cluster centre flies above the ground robot; the thesis works in the
//! plane).
//!
//! Text is drawn with the DejaVu Sans font embedded by the `dejavu` crate
//! and registered once with plotters, so rendering needs no system fonts.
//! (plotters 0.3.7's `ab_glyph` text path drops each glyph's left side
//! bearing, so letter spacing is slightly uneven; the text stays legible.)
//!
//! Rendering is deterministic: the same run folder gives byte-identical
//! PNGs.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use serde_json::Value;

/// Pixel size (width, height) of the path plot.
pub const PATHS_SIZE: (u32, u32) = (1000, 800);
/// Pixel size (width, height) of every time-series plot.
pub const SERIES_SIZE: (u32, u32) = (1000, 600);

/// File name of the x–y path plot (always written).
pub const PATHS_PNG: &str = "paths.png";
/// File name of the inter-agent distance plot (two or more UAVs).
pub const DISTANCES_PNG: &str = "distances.png";
/// File name of the centroid-to-goal error plot (scenarios with a goal).
pub const GOAL_ERROR_PNG: &str = "goal_error.png";
/// File name of the orientation plot (scenarios with an orientation reference).
pub const ORIENTATION_PNG: &str = "orientation.png";
/// File name of the obstacle distance plot (scenarios with obstacles).
pub const OBSTACLES_PNG: &str = "obstacle_distances.png";
/// File name of the UGV-to-cluster plot (scenarios with UGVs and `clusters.csv`).
pub const UGV_CLUSTER_PNG: &str = "ugv_cluster.png";
/// File name of the safety plot: the closest pair of each kind against the
/// separation, and the filter's largest correction (runs whose
/// `trajectory.csv` has the `safe_*` columns).
pub const SAFETY_PNG: &str = "safety.png";

/// Width in pixels of the legend panel on the right of every plot.
const LEGEND_W: u32 = 230;
const FONT: &str = "sans-serif";

/// Colours of agents, pairs and series (the "tab10" palette: distinct on
/// white and for the common colour-vision deficiencies).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const GREY: RGBColor = RGBColor(110, 110, 110);
const LIGHT_GREY: RGBColor = RGBColor(200, 200, 200);
const OBSTACLE_FILL: RGBColor = RGBColor(170, 170, 170);
const SAFETY: RGBColor = RGBColor(200, 60, 60);

/// Renders every plot that applies to the run in `run_dir` and returns the
/// paths of the PNG files written, in the order of the file-name constants
/// above. Plots that do not apply (no goal, no obstacles, ...) are skipped.
///
/// Errors name the file that is missing or malformed.
pub fn render(run_dir: &Path) -> Result<Vec<PathBuf>> {
    ensure_fonts()?;
    let run = RunData::load(run_dir)?;
    let mut written = Vec::new();

    let path = run_dir.join(PATHS_PNG);
    plot_paths(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
    written.push(path);

    if run.uav_indices().len() >= 2 {
        let path = run_dir.join(DISTANCES_PNG);
        plot_distances(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run.goal.is_some() {
        let path = run_dir.join(GOAL_ERROR_PNG);
        plot_goal_error(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run.orientation.is_some() {
        let path = run_dir.join(ORIENTATION_PNG);
        plot_orientation(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if !run.obstacles.is_empty() && !run.uav_indices().is_empty() {
        let path = run_dir.join(OBSTACLES_PNG);
        plot_obstacles(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if !run.clusters.is_empty() && !run.ugv_indices().is_empty() {
        let path = run_dir.join(UGV_CLUSTER_PNG);
        plot_ugv_cluster(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run
        .agents
        .iter()
        .any(|a| a.safe.iter().any(Option::is_some))
    {
        let path = run_dir.join(SAFETY_PNG);
        plot_safety(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Registers DejaVu Sans (regular and bold) as plotters' "sans-serif"
/// family, once per process.
fn ensure_fonts() -> Result<()> {
    static FONTS: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| {
                    "the embedded DejaVu Sans regular font is not a valid TTF".to_string()
                })?;
            plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
                .map_err(|_| "the embedded DejaVu Sans bold font is not a valid TTF".to_string())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

// ---------------------------------------------------------------------------
// Run data
// ---------------------------------------------------------------------------

type P3 = [f64; 3];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Uav,
    Ugv,
}

/// One agent's true state at every tick (`None` where the run has no row).
#[derive(Debug)]
struct AgentTrack {
    id: String,
    kind: Kind,
    q: Vec<Option<P3>>,
    p: Vec<Option<P3>>,
    /// The safety filter's correction (m/s), where `trajectory.csv` has
    /// `safe_*`.
    safe: Vec<Option<P3>>,
}

#[derive(Debug)]
enum ObstacleShape {
    Sphere { radius: f64 },
    Wall { normal: P3 },
}

/// An obstacle and where it was: `(t, centre or wall point)`, ascending in
/// `t`; the entry with the largest `t <= now` applies.
#[derive(Debug)]
struct ObstacleTrack {
    id: String,
    shape: ObstacleShape,
    moving: bool,
    at: Vec<(f64, P3)>,
}

impl ObstacleTrack {
    fn position(&self, t: f64) -> P3 {
        step_lookup(&self.at, t).unwrap_or(self.at[0].1)
    }

    /// Distance from `q` to the obstacle's surface (negative inside).
    fn surface_distance(&self, q: P3, t: f64) -> f64 {
        let c = self.position(t);
        match self.shape {
            ObstacleShape::Sphere { radius } => norm(sub(q, c)) - radius,
            ObstacleShape::Wall { normal } => dot(sub(q, c), normal).abs(),
        }
    }
}

#[derive(Debug)]
struct Goal {
    /// `(from t, q_r, p_r)`, ascending in `t`, the first at `t = -inf`.
    at: Vec<(f64, P3, P3)>,
}

impl Goal {
    fn at(&self, t: f64) -> (P3, P3) {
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
struct Orientation {
    reference_deg: f64,
    agent: String,
}

/// The cluster centre assigned to one UGV over time.
#[derive(Debug)]
struct ClusterTrack {
    ugv: String,
    at: Vec<(f64, P3)>,
}

/// Everything the plots need, loaded from a run folder.
#[derive(Debug)]
struct RunData {
    name: String,
    t: Vec<f64>,
    agents: Vec<AgentTrack>,
    obstacles: Vec<ObstacleTrack>,
    goal: Option<Goal>,
    orientation: Option<Orientation>,
    clusters: Vec<ClusterTrack>,
    /// Desired distance of every UAV pair `(i, j)`, `i < j` in agent order.
    desired: BTreeMap<(usize, usize), f64>,
    d_obs_uav: Option<f64>,
    d_ugv: Option<f64>,
    ugv_angle_deg: Option<f64>,
    /// `[safety]` per kind: `(enabled, separation_m)`.
    safety_uav: Option<(bool, f64)>,
    safety_ugv: Option<(bool, f64)>,
}

impl RunData {
    fn load(dir: &Path) -> Result<Self> {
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

    fn uav_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == Kind::Uav)
            .collect()
    }

    fn ugv_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == Kind::Ugv)
            .collect()
    }

    /// Centroid position and velocity of the UAVs (of every agent when there
    /// are none) at tick `k`; `None` if an agent has no row at that tick.
    fn centroid(&self, k: usize) -> Option<(P3, P3)> {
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

    fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    fn colour(&self, i: usize) -> RGBColor {
        PALETTE[i % PALETTE.len()]
    }
}

fn lookup<'a>(v: &'a Value, path: &[&str]) -> Option<&'a Value> {
    let mut cur = v;
    for key in path {
        cur = cur.get(key)?;
    }
    Some(cur)
}

fn as_p3(v: &Value) -> Option<P3> {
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
fn find_point_map(v: &Value) -> Option<BTreeMap<String, P3>> {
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

fn parse_goal(resolved: &Value) -> Option<Goal> {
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

fn parse_orientation(resolved: &Value) -> Option<Orientation> {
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
fn static_obstacles(resolved: &Value) -> Vec<ObstacleTrack> {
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

/// Column indices by header name.
struct Columns(BTreeMap<String, usize>);

impl Columns {
    fn new(headers: &csv::StringRecord, file: &Path, required: &[&str]) -> Result<Self> {
        let map: BTreeMap<String, usize> = headers
            .iter()
            .enumerate()
            .map(|(i, h)| (h.trim().to_string(), i))
            .collect();
        for r in required {
            if !map.contains_key(*r) {
                bail!("{}: missing column `{r}`", file.display());
            }
        }
        Ok(Columns(map))
    }

    fn str<'r>(&self, rec: &'r csv::StringRecord, name: &str) -> &'r str {
        self.0
            .get(name)
            .and_then(|&i| rec.get(i))
            .unwrap_or("")
            .trim()
    }

    fn f64(&self, rec: &csv::StringRecord, name: &str, file: &Path, line: u64) -> Result<f64> {
        let s = self.str(rec, name);
        let v: f64 = s.parse().map_err(|_| {
            anyhow!(
                "{} line {line}: column `{name}` is `{s}`, not a number",
                file.display()
            )
        })?;
        Ok(v)
    }

    fn p3(&self, rec: &csv::StringRecord, names: [&str; 3], file: &Path, line: u64) -> Result<P3> {
        Ok([
            self.f64(rec, names[0], file, line)?,
            self.f64(rec, names[1], file, line)?,
            self.f64(rec, names[2], file, line)?,
        ])
    }
}

fn open_csv(file: &Path) -> Result<csv::Reader<std::fs::File>> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(file)
        .with_context(|| format!("opening {}", file.display()))
}

fn read_trajectory(file: &Path) -> Result<(Vec<f64>, Vec<AgentTrack>)> {
    let mut rdr = open_csv(file)?;
    let headers = rdr
        .headers()
        .with_context(|| format!("reading the header of {}", file.display()))?
        .clone();
    let cols = Columns::new(
        &headers,
        file,
        &["tick", "t", "id", "kind", "x", "y", "z", "vx", "vy", "vz"],
    )?;
    let mut tick_index: BTreeMap<u64, usize> = BTreeMap::new();
    let mut times: Vec<f64> = Vec::new();
    let mut by_id: BTreeMap<String, usize> = BTreeMap::new();
    let mut agents: Vec<AgentTrack> = Vec::new();
    let has_safe = ["safe_x", "safe_y", "safe_z"]
        .iter()
        .all(|c| cols.0.contains_key(*c));
    let mut rows: Vec<(usize, usize, P3, P3, Option<P3>)> = Vec::new();
    for (n, rec) in rdr.records().enumerate() {
        let line = n as u64 + 2;
        let rec = rec.with_context(|| format!("{} line {line}", file.display()))?;
        let tick_s = cols.str(&rec, "tick");
        let tick: u64 = tick_s.parse().map_err(|_| {
            anyhow!(
                "{} line {line}: column `tick` is `{tick_s}`, not a tick number",
                file.display()
            )
        })?;
        let t = cols.f64(&rec, "t", file, line)?;
        let k = *tick_index.entry(tick).or_insert_with(|| {
            times.push(t);
            times.len() - 1
        });
        let id = cols.str(&rec, "id").to_string();
        let kind = match cols.str(&rec, "kind").to_ascii_lowercase().as_str() {
            "uav" => Kind::Uav,
            "ugv" => Kind::Ugv,
            other => bail!(
                "{} line {line}: column `kind` is `{other}`, expected `uav` or `ugv`",
                file.display()
            ),
        };
        let a = match by_id.get(&id) {
            Some(&a) => a,
            None => {
                agents.push(AgentTrack {
                    id: id.clone(),
                    kind,
                    q: Vec::new(),
                    p: Vec::new(),
                    safe: Vec::new(),
                });
                by_id.insert(id, agents.len() - 1);
                agents.len() - 1
            }
        };
        let q = cols.p3(&rec, ["x", "y", "z"], file, line)?;
        let p = cols.p3(&rec, ["vx", "vy", "vz"], file, line)?;
        let safe = if has_safe {
            Some(cols.p3(&rec, ["safe_x", "safe_y", "safe_z"], file, line)?)
        } else {
            None
        };
        rows.push((k, a, q, p, safe));
    }
    if agents.is_empty() {
        bail!("{}: no rows", file.display());
    }
    // Ticks are written in order, but sort defensively so the time axis is
    // monotone whatever the writer did.
    let mut order: Vec<usize> = (0..times.len()).collect();
    order.sort_by(|&a, &b| times[a].total_cmp(&times[b]));
    let mut rank = vec![0; times.len()];
    for (r, &k) in order.iter().enumerate() {
        rank[k] = r;
    }
    let sorted_t: Vec<f64> = order.iter().map(|&k| times[k]).collect();
    for a in &mut agents {
        a.q = vec![None; sorted_t.len()];
        a.p = vec![None; sorted_t.len()];
        a.safe = vec![None; sorted_t.len()];
    }
    for (k, a, q, p, safe) in rows {
        agents[a].q[rank[k]] = Some(q);
        agents[a].p[rank[k]] = Some(p);
        agents[a].safe[rank[k]] = safe;
    }
    // Agent order: by id, as the writers order rows, so colours are stable.
    agents.sort_by(|a, b| a.id.cmp(&b.id));
    Ok((sorted_t, agents))
}

fn read_clusters(file: &Path) -> Result<Vec<ClusterTrack>> {
    let mut rdr = open_csv(file)?;
    let headers = rdr
        .headers()
        .with_context(|| format!("reading the header of {}", file.display()))?
        .clone();
    let cols = Columns::new(&headers, file, &["t", "ugv", "cx", "cy", "cz"])?;
    let mut tracks: BTreeMap<String, Vec<(f64, P3)>> = BTreeMap::new();
    for (n, rec) in rdr.records().enumerate() {
        let line = n as u64 + 2;
        let rec = rec.with_context(|| format!("{} line {line}", file.display()))?;
        let t = cols.f64(&rec, "t", file, line)?;
        let c = cols.p3(&rec, ["cx", "cy", "cz"], file, line)?;
        tracks
            .entry(cols.str(&rec, "ugv").to_string())
            .or_default()
            .push((t, c));
    }
    Ok(tracks
        .into_iter()
        .map(|(ugv, mut at)| {
            at.sort_by(|a, b| a.0.total_cmp(&b.0));
            ClusterTrack { ugv, at }
        })
        .collect())
}

/// Replaces the positions of the obstacles listed in `obstacles.csv` by their
/// recorded track (adding any the resolved scenario did not list).
fn merge_moving_obstacles(file: &Path, obstacles: &mut Vec<ObstacleTrack>) -> Result<()> {
    let mut rdr = open_csv(file)?;
    let headers = rdr
        .headers()
        .with_context(|| format!("reading the header of {}", file.display()))?
        .clone();
    let cols = Columns::new(&headers, file, &["t", "id", "cx", "cy", "cz"])?;
    // Per obstacle id: its recorded positions and radius.
    type Track = (Vec<(f64, P3)>, Option<f64>);
    let mut tracks: BTreeMap<String, Track> = BTreeMap::new();
    for (n, rec) in rdr.records().enumerate() {
        let line = n as u64 + 2;
        let rec = rec.with_context(|| format!("{} line {line}", file.display()))?;
        let t = cols.f64(&rec, "t", file, line)?;
        let c = cols.p3(&rec, ["cx", "cy", "cz"], file, line)?;
        let radius = cols.str(&rec, "radius").parse::<f64>().ok();
        let entry = tracks.entry(cols.str(&rec, "id").to_string()).or_default();
        entry.0.push((t, c));
        if radius.is_some() {
            entry.1 = radius;
        }
    }
    for (id, (mut at, radius)) in tracks {
        at.sort_by(|a, b| a.0.total_cmp(&b.0));
        if at.is_empty() {
            continue;
        }
        // Before the first recorded row the obstacle was where the first row says.
        at[0].0 = f64::NEG_INFINITY;
        match obstacles.iter_mut().find(|o| o.id == id) {
            Some(o) => {
                o.at = at;
                o.moving = true;
            }
            None => obstacles.push(ObstacleTrack {
                id,
                shape: ObstacleShape::Sphere {
                    radius: radius.unwrap_or(0.0),
                },
                moving: true,
                at,
            }),
        }
    }
    Ok(())
}

fn step_lookup(at: &[(f64, P3)], t: f64) -> Option<P3> {
    let idx = at.partition_point(|(ts, _)| *ts <= t);
    if idx == 0 {
        None
    } else {
        Some(at[idx - 1].1)
    }
}

// ---------------------------------------------------------------------------
// Small vector helpers (plain arrays: the report does not need nalgebra)
// ---------------------------------------------------------------------------

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: P3, b: P3) -> P3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: P3, s: f64) -> P3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}

/// Wraps `deg` into `(centre − 180°, centre + 180°]`.
fn wrap_deg_around(deg: f64, centre: f64) -> f64 {
    let mut x = (deg - centre).rem_euclid(360.0);
    if x > 180.0 {
        x -= 360.0;
    }
    centre + x
}

// ---------------------------------------------------------------------------
// Drawing helpers
// ---------------------------------------------------------------------------

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Marker shapes, drawn in pixels around a point.
#[derive(Clone, Copy, Debug)]
enum Marker {
    Diamond,
    Star,
    Square,
    Pentagon,
    Hexagon,
    Plus,
    Cross,
    Circle,
}

fn regular_polygon(at: (i32, i32), n: usize, r: f64, rot: f64) -> Vec<(i32, i32)> {
    (0..n)
        .map(|k| {
            let a = rot + 2.0 * PI * k as f64 / n as f64;
            (
                at.0 + (r * a.cos()).round() as i32,
                at.1 - (r * a.sin()).round() as i32,
            )
        })
        .collect()
}

fn draw_marker(
    root: &Root,
    at: (i32, i32),
    marker: Marker,
    size: i32,
    colour: RGBColor,
) -> Result<()> {
    let r = f64::from(size);
    let fill = colour.filled();
    let line = colour.stroke_width(2);
    match marker {
        Marker::Diamond => root
            .draw(&Polygon::new(regular_polygon(at, 4, r, PI / 2.0), fill))
            .map_err(draw_err),
        Marker::Square => root
            .draw(&Polygon::new(
                regular_polygon(at, 4, r * 0.9, PI / 4.0),
                fill,
            ))
            .map_err(draw_err),
        Marker::Pentagon => root
            .draw(&Polygon::new(regular_polygon(at, 5, r, PI / 2.0), fill))
            .map_err(draw_err),
        Marker::Hexagon => root
            .draw(&Polygon::new(regular_polygon(at, 6, r, 0.0), fill))
            .map_err(draw_err),
        Marker::Star => {
            let pts: Vec<(i32, i32)> = (0..10)
                .map(|k| {
                    let rad = if k % 2 == 0 { r * 1.3 } else { r * 0.55 };
                    let a = PI / 2.0 + PI * k as f64 / 5.0;
                    (
                        at.0 + (rad * a.cos()).round() as i32,
                        at.1 - (rad * a.sin()).round() as i32,
                    )
                })
                .collect();
            root.draw(&Polygon::new(pts, fill)).map_err(draw_err)
        }
        Marker::Plus => {
            root.draw(&PathElement::new(
                vec![(at.0 - size, at.1), (at.0 + size, at.1)],
                line,
            ))
            .map_err(draw_err)?;
            root.draw(&PathElement::new(
                vec![(at.0, at.1 - size), (at.0, at.1 + size)],
                line,
            ))
            .map_err(draw_err)
        }
        Marker::Cross => {
            root.draw(&PathElement::new(
                vec![(at.0 - size, at.1 - size), (at.0 + size, at.1 + size)],
                line,
            ))
            .map_err(draw_err)?;
            root.draw(&PathElement::new(
                vec![(at.0 - size, at.1 + size), (at.0 + size, at.1 - size)],
                line,
            ))
            .map_err(draw_err)
        }
        Marker::Circle => root.draw(&Circle::new(at, size, line)).map_err(draw_err),
    }
}

/// One legend entry: a sample (a line, dashed or not, or a marker) and text.
enum Sample {
    Line(RGBColor, bool),
    Mark(Marker, RGBColor),
    Patch(RGBColor),
}

fn draw_legend(root: &Root, area: &Root, title: &str, entries: &[(String, Sample)]) -> Result<()> {
    let (x0, y0) = area.get_base_pixel();
    let x = x0 + 12;
    let mut y = y0 + 70;
    root.draw(&Text::new(
        title.to_string(),
        (x, y - 30),
        (FONT, 18).into_font().style(FontStyle::Bold).color(&BLACK),
    ))
    .map_err(draw_err)?;
    let max_rows = ((area.dim_in_pixel().1 as i32 - 90) / 24).max(1) as usize;
    for (n, (label, sample)) in entries.iter().enumerate() {
        if n == max_rows && entries.len() > max_rows {
            root.draw(&Text::new(
                format!("… {} more", entries.len() - n),
                (x, y - 8),
                (FONT, 15).into_font().color(&GREY),
            ))
            .map_err(draw_err)?;
            break;
        }
        match *sample {
            Sample::Line(c, dashed) => {
                if dashed {
                    for k in 0..3 {
                        root.draw(&PathElement::new(
                            vec![(x + k * 10, y), (x + k * 10 + 6, y)],
                            c.stroke_width(2),
                        ))
                        .map_err(draw_err)?;
                    }
                } else {
                    root.draw(&PathElement::new(
                        vec![(x, y), (x + 26, y)],
                        c.stroke_width(2),
                    ))
                    .map_err(draw_err)?;
                }
            }
            Sample::Mark(m, c) => draw_marker(root, (x + 13, y), m, 6, c)?,
            Sample::Patch(c) => root
                .draw(&Rectangle::new(
                    [(x + 3, y - 7), (x + 23, y + 7)],
                    c.filled(),
                ))
                .map_err(draw_err)?,
        }
        root.draw(&Text::new(
            label.clone(),
            (x + 36, y - 8),
            (FONT, 15).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
        y += 24;
    }
    Ok(())
}

fn padded_range(lo: f64, hi: f64, frac: f64, min_span: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo <= hi {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let mut span = hi - lo;
    let mid = 0.5 * (lo + hi);
    if span < min_span {
        span = min_span;
    }
    let half = 0.5 * span * (1.0 + 2.0 * frac);
    (mid - half, mid + half)
}

/// A time series: name, colour, dashed, points.
struct Series {
    label: String,
    colour: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

/// Draws one time-series chart into `area`, with horizontal reference lines.
fn series_chart(
    area: &Root,
    title: &str,
    y_desc: &str,
    t_max: f64,
    series: &[Series],
    references: &[Series],
    y_floor: Option<f64>,
) -> Result<()> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in series.iter().chain(references) {
        for &(_, y) in &s.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    let (mut y0, y1) = padded_range(lo, hi, 0.06, 0.05);
    if let Some(f) = y_floor {
        if lo >= f {
            y0 = y0.max(f);
        }
    }
    let t_max = if t_max > 0.0 { t_max } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22).into_font())
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .max_light_lines(2)
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(draw_err)?;
    for r in references {
        chart
            .draw_series(DashedLineSeries::new(
                r.points.clone(),
                8,
                6,
                r.colour.stroke_width(2),
            ))
            .map_err(draw_err)?;
    }
    for s in series {
        let style = s.colour.stroke_width(2);
        for run in finite_runs(&s.points) {
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(run, 6, 4, style))
                    .map_err(draw_err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(run, style))
                    .map_err(draw_err)?;
            }
        }
    }
    Ok(())
}

/// Splits a polyline at non-finite points and at jumps of more than half
/// a turn (an angle wrapping around), which would otherwise draw as
/// vertical strokes across the chart.
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            if cur.last().is_some_and(|&(_, py)| (y - py).abs() > 180.0) {
                out.push(std::mem::take(&mut cur));
            }
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A horizontal reference line over the whole run.
fn reference(label: String, colour: RGBColor, y: f64, t_max: f64) -> Series {
    Series {
        label,
        colour,
        dashed: true,
        points: vec![(0.0, y), (t_max, y)],
    }
}

fn legend_entries(series: &[Series], references: &[Series]) -> Vec<(String, Sample)> {
    series
        .iter()
        .map(|s| (s.label.clone(), Sample::Line(s.colour, s.dashed)))
        .chain(
            references
                .iter()
                .map(|s| (s.label.clone(), Sample::Line(s.colour, true))),
        )
        .collect()
}

fn new_root(path: &Path, size: (u32, u32)) -> Result<Root<'_>> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    Ok(root)
}

/// Tick stride so a plot draws at most about `max_points` points per series.
fn stride(n: usize, max_points: usize) -> usize {
    n.div_ceil(max_points.max(1)).max(1)
}

fn sampled(n: usize, max_points: usize) -> impl Iterator<Item = usize> {
    let s = stride(n, max_points);
    (0..n).step_by(s).chain(if n > 0 && (n - 1) % s != 0 {
        Some(n - 1)
    } else {
        None
    })
}

const MAX_POINTS: usize = 2500;

// ---------------------------------------------------------------------------
// The plots
// ---------------------------------------------------------------------------

fn plot_paths(run: &RunData, path: &Path) -> Result<()> {
    let root = new_root(path, PATHS_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(PATHS_SIZE.0 - LEGEND_W);

    // Bounds: every position, obstacle, goal and cluster centre.
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for a in &run.agents {
        for q in a.q.iter().flatten() {
            xs.push(q[0]);
            ys.push(q[1]);
        }
    }
    for o in &run.obstacles {
        if let ObstacleShape::Sphere { radius } = o.shape {
            // The d_obs ring too, so it is drawn whole.
            let reach = radius + run.d_obs_uav.unwrap_or(0.0);
            for &(_, c) in &o.at {
                xs.extend([c[0] - reach, c[0] + reach]);
                ys.extend([c[1] - reach, c[1] + reach]);
            }
        }
    }
    if let Some(g) = &run.goal {
        for &(_, q, _) in &g.at {
            xs.push(q[0]);
            ys.push(q[1]);
        }
    }
    for c in &run.clusters {
        for &(_, q) in &c.at {
            xs.push(q[0]);
            ys.push(q[1]);
        }
    }
    let minmax = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            })
    };
    let (x_lo, x_hi) = minmax(&xs);
    let (y_lo, y_hi) = minmax(&ys);
    let (mut x0, mut x1) = padded_range(x_lo, x_hi, 0.06, 0.5);
    let (mut y0, mut y1) = padded_range(y_lo, y_hi, 0.06, 0.5);
    // Equal scale on both axes, so distances and circles look right: widen
    // the narrower range to the plotting area's aspect ratio (its size is
    // the panel minus the label areas and margins set below).
    let plot_w = f64::from(PATHS_SIZE.0 - LEGEND_W) - 70.0 - 24.0;
    let plot_h = f64::from(PATHS_SIZE.1) - 48.0 - 24.0 - 40.0;
    let aspect = plot_w / plot_h;
    let (w, h) = (x1 - x0, y1 - y0);
    if w / h < aspect {
        let extra = 0.5 * (h * aspect - w);
        x0 -= extra;
        x1 += extra;
    } else {
        let extra = 0.5 * (w / aspect - h);
        y0 -= extra;
        y1 += extra;
    }

    let title = format!("{}: paths in the x–y plane", run.name);
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(&title, (FONT, 22).into_font())
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(220, 220, 220))
        .draw()
        .map_err(draw_err)?;

    let mut legend: Vec<(String, Sample)> = Vec::new();

    // Obstacles first, under the paths: filled discs (moving ones at every
    // distinct position, joined by a dashed line) and the d_obs boundary.
    let circle = |c: P3, r: f64| -> Vec<(f64, f64)> {
        (0..=72)
            .map(|k| {
                let a = 2.0 * PI * f64::from(k) / 72.0;
                (c[0] + r * a.cos(), c[1] + r * a.sin())
            })
            .collect()
    };
    let mut any_obstacle = false;
    let mut any_wall = false;
    for o in &run.obstacles {
        match o.shape {
            ObstacleShape::Sphere { radius } => {
                any_obstacle = true;
                let mut stops: Vec<P3> = Vec::new();
                for &(_, c) in &o.at {
                    if stops.last().is_none_or(|l| norm(sub(*l, c)) > 1e-6) {
                        stops.push(c);
                    }
                }
                let many = stops.len() > 1;
                if many {
                    let line: Vec<(f64, f64)> = stops.iter().map(|c| (c[0], c[1])).collect();
                    chart
                        .draw_series(DashedLineSeries::new(line, 6, 5, GREY.stroke_width(1)))
                        .map_err(draw_err)?;
                }
                // A moving obstacle that glides leaves hundreds of stops:
                // draw a bounded number of them.
                let step = stride(stops.len(), 40);
                for (n, c) in stops.iter().enumerate() {
                    if n % step != 0 && n + 1 != stops.len() {
                        continue;
                    }
                    let alpha = if many { 0.45 } else { 0.8 };
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            circle(*c, radius),
                            OBSTACLE_FILL.mix(alpha).filled(),
                        )))
                        .map_err(draw_err)?;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            circle(*c, radius),
                            BLACK.stroke_width(1),
                        )))
                        .map_err(draw_err)?;
                    if let Some(d_obs) = run.d_obs_uav {
                        chart
                            .draw_series(DashedLineSeries::new(
                                circle(*c, radius + d_obs),
                                5,
                                5,
                                SAFETY.stroke_width(1),
                            ))
                            .map_err(draw_err)?;
                    }
                }
                if many && stops.len() <= 12 {
                    // Label each stop with the times the obstacle arrived
                    // there (a stop visited twice gets both).
                    let mut labels: Vec<(P3, Vec<String>)> = Vec::new();
                    let mut last: Option<P3> = None;
                    for &(t, c) in &o.at {
                        if last.is_some_and(|l| norm(sub(l, c)) < 1e-6) {
                            continue;
                        }
                        last = Some(c);
                        let time = format!("{:.0} s", if t.is_finite() { t.max(0.0) } else { 0.0 });
                        match labels.iter_mut().find(|(p, _)| norm(sub(*p, c)) < 1e-6) {
                            Some((_, times)) => times.push(time),
                            None => labels.push((c, vec![time])),
                        }
                    }
                    for (c, times) in labels {
                        let px = chart.backend_coord(&(c[0], c[1]));
                        let label = format!("{} {}", o.id, times.join(", "));
                        let half = 4 * label.chars().count() as i32;
                        root.draw(&Text::new(
                            label,
                            (px.0 - half, px.1 - 7),
                            (FONT, 13).into_font().color(&BLACK),
                        ))
                        .map_err(draw_err)?;
                    }
                }
            }
            ObstacleShape::Wall { normal } => {
                any_wall = true;
                let p = o.position(0.0);
                let dir = [-normal[1], normal[0]];
                if let Some(seg) = clip_line((p[0], p[1]), (dir[0], dir[1]), (x0, x1), (y0, y1)) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![seg.0, seg.1],
                            BLACK.stroke_width(3),
                        )))
                        .map_err(draw_err)?;
                }
            }
        }
    }
    if any_obstacle {
        legend.push(("obstacle".to_string(), Sample::Patch(OBSTACLE_FILL)));
        if run.d_obs_uav.is_some() {
            legend.push(("surface + d_obs".to_string(), Sample::Line(SAFETY, true)));
        }
    }
    if any_wall {
        legend.push(("wall".to_string(), Sample::Line(BLACK, false)));
    }

    // Cluster centres: thin tracks, split where the centre jumps
    // (a reconfiguration), with hexagon start and plus end markers.
    for (n, c) in run.clusters.iter().enumerate() {
        let colour = PALETTE[(run.agents.len() + n) % PALETTE.len()];
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut prev: Option<P3> = None;
        let step = stride(c.at.len(), MAX_POINTS);
        for (k, &(_, q)) in c.at.iter().enumerate() {
            if k % step != 0 && k + 1 != c.at.len() {
                continue;
            }
            if prev.is_some_and(|p| norm(sub(p, q)) > 0.15) {
                segments.push(Vec::new());
            }
            if let Some(seg) = segments.last_mut() {
                seg.push((q[0], q[1]));
            }
            prev = Some(q);
        }
        // Thin solid strokes: a flip-flopping centre leaves many short
        // segments, which a dash pattern would mostly leave blank.
        for seg in segments.into_iter().filter(|s| !s.is_empty()) {
            chart
                .draw_series(LineSeries::new(seg, colour.stroke_width(1)))
                .map_err(draw_err)?;
        }
        legend.push((format!("cluster of {}", c.ugv), Sample::Line(colour, false)));
    }

    // Agent paths.
    for (i, a) in run.agents.iter().enumerate() {
        let pts: Vec<(f64, f64)> = sampled(a.q.len(), MAX_POINTS)
            .map(|k| a.q[k].map_or((f64::NAN, f64::NAN), |q| (q[0], q[1])))
            .collect();
        for run_pts in finite_runs(&pts) {
            chart
                .draw_series(LineSeries::new(run_pts, run.colour(i).stroke_width(2)))
                .map_err(draw_err)?;
        }
        legend.push((
            format!(
                "{} ({})",
                a.id,
                if a.kind == Kind::Uav { "UAV" } else { "UGV" }
            ),
            Sample::Line(run.colour(i), false),
        ));
    }

    // Markers on top: black like the thesis's figures.
    let mut has = [false; 2];
    for a in &run.agents {
        let first = a.q.iter().flatten().next();
        let last = a.q.iter().rev().flatten().next();
        let (start, end) = match a.kind {
            Kind::Uav => (Marker::Diamond, Marker::Star),
            Kind::Ugv => (Marker::Square, Marker::Pentagon),
        };
        has[usize::from(a.kind == Kind::Ugv)] = true;
        if let Some(q) = first {
            draw_marker(&root, chart.backend_coord(&(q[0], q[1])), start, 7, BLACK)?;
        }
        if let Some(q) = last {
            draw_marker(&root, chart.backend_coord(&(q[0], q[1])), end, 7, BLACK)?;
        }
    }
    for c in &run.clusters {
        if let Some(&(_, q)) = c.at.first() {
            draw_marker(
                &root,
                chart.backend_coord(&(q[0], q[1])),
                Marker::Hexagon,
                6,
                BLACK,
            )?;
        }
        if let Some(&(_, q)) = c.at.last() {
            draw_marker(
                &root,
                chart.backend_coord(&(q[0], q[1])),
                Marker::Plus,
                8,
                BLACK,
            )?;
        }
    }
    if let Some(g) = &run.goal {
        for &(_, q, _) in &g.at {
            let px = chart.backend_coord(&(q[0], q[1]));
            draw_marker(&root, px, Marker::Cross, 8, SAFETY)?;
            draw_marker(&root, px, Marker::Circle, 11, SAFETY)?;
        }
    }
    if has[0] {
        legend.push((
            "UAV start".to_string(),
            Sample::Mark(Marker::Diamond, BLACK),
        ));
        legend.push(("UAV end".to_string(), Sample::Mark(Marker::Star, BLACK)));
    }
    if has[1] {
        legend.push(("UGV start".to_string(), Sample::Mark(Marker::Square, BLACK)));
        legend.push(("UGV end".to_string(), Sample::Mark(Marker::Pentagon, BLACK)));
    }
    if !run.clusters.is_empty() {
        legend.push((
            "cluster start".to_string(),
            Sample::Mark(Marker::Hexagon, BLACK),
        ));
        legend.push(("cluster end".to_string(), Sample::Mark(Marker::Plus, BLACK)));
    }
    if run.goal.is_some() {
        legend.push(("goal q_r".to_string(), Sample::Mark(Marker::Cross, SAFETY)));
    }
    draw_legend(&root, &legend_area, "Legend", &legend)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// Clips the infinite line `p + s·dir` to the box; `None` if it misses.
fn clip_line(
    p: (f64, f64),
    dir: (f64, f64),
    xr: (f64, f64),
    yr: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for (pc, dc, (a, b)) in [(p.0, dir.0, xr), (p.1, dir.1, yr)] {
        if dc.abs() < 1e-12 {
            if pc < a || pc > b {
                return None;
            }
        } else {
            let s0 = (a - pc) / dc;
            let s1 = (b - pc) / dc;
            lo = lo.max(s0.min(s1));
            hi = hi.min(s0.max(s1));
        }
    }
    if lo > hi {
        return None;
    }
    Some((
        (p.0 + lo * dir.0, p.1 + lo * dir.1),
        (p.0 + hi * dir.0, p.1 + hi * dir.1),
    ))
}

fn plot_distances(run: &RunData, path: &Path) -> Result<()> {
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let uavs = run.uav_indices();
    let t_max = run.duration();
    let ticks: Vec<usize> = sampled(run.t.len(), MAX_POINTS).collect();
    let mut series = Vec::new();
    let mut n = 0;
    for (a, &i) in uavs.iter().enumerate() {
        for &j in &uavs[a + 1..] {
            let points = ticks
                .iter()
                .map(|&k| match (run.agents[i].q[k], run.agents[j].q[k]) {
                    (Some(qi), Some(qj)) => (run.t[k], norm(sub(qi, qj))),
                    _ => (run.t[k], f64::NAN),
                })
                .collect();
            series.push(Series {
                label: format!("{}–{}", run.agents[i].id, run.agents[j].id),
                colour: PALETTE[n % PALETTE.len()],
                dashed: n >= PALETTE.len(),
                points,
            });
            n += 1;
        }
    }
    // One reference line per distinct desired distance (a lattice has one,
    // a square two, a pentagon two).
    let mut distinct: Vec<f64> = Vec::new();
    for &d in run.desired.values() {
        if !distinct.iter().any(|x| (x - d).abs() < 1e-6) {
            distinct.push(d);
        }
    }
    distinct.sort_by(f64::total_cmp);
    let references: Vec<Series> = distinct
        .iter()
        .enumerate()
        .map(|(k, &d)| {
            let label = if distinct.len() == 1 {
                format!("d = {d:.3} m")
            } else {
                format!("d_ij = {d:.3} m")
            };
            reference(label, if k == 0 { BLACK } else { GREY }, d, t_max)
        })
        .collect();
    let title = format!("{}: inter-agent distances", run.name);
    series_chart(
        &chart_area,
        &title,
        "distance (m)",
        t_max,
        &series,
        &references,
        Some(0.0),
    )?;
    draw_legend(
        &root,
        &legend_area,
        "UAV pairs",
        &legend_entries(&series, &references),
    )?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn plot_goal_error(run: &RunData, path: &Path) -> Result<()> {
    let Some(goal) = &run.goal else {
        bail!("the run has no goal");
    };
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let (top, bottom) = chart_area.split_vertically(SERIES_SIZE.1 / 2);
    let t_max = run.duration();
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for k in sampled(run.t.len(), MAX_POINTS) {
        let t = run.t[k];
        match run.centroid(k) {
            Some((qc, pc)) => {
                let (qr, pr) = goal.at(t);
                pos.push((t, norm(sub(qc, qr))));
                vel.push((t, norm(sub(pc, pr))));
            }
            None => {
                pos.push((t, f64::NAN));
                vel.push((t, f64::NAN));
            }
        }
    }
    let pos = [Series {
        label: "‖q_c − q_r‖".to_string(),
        colour: PALETTE[0],
        dashed: false,
        points: pos,
    }];
    let vel = [Series {
        label: "‖p_c − p_r‖".to_string(),
        colour: PALETTE[1],
        dashed: false,
        points: vel,
    }];
    series_chart(
        &top,
        &format!("{}: centroid-to-goal error", run.name),
        "position (m)",
        t_max,
        &pos,
        &[],
        Some(0.0),
    )?;
    series_chart(&bottom, "", "velocity (m/s)", t_max, &vel, &[], Some(0.0))?;
    let mut entries = legend_entries(&pos, &[]);
    entries.extend(legend_entries(&vel, &[]));
    draw_legend(&root, &legend_area, "Centroid error", &entries)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn plot_orientation(run: &RunData, path: &Path) -> Result<()> {
    let Some(o) = &run.orientation else {
        bail!("the run has no orientation reference");
    };
    let Some(oa) = run.agents.iter().position(|a| a.id == o.agent) else {
        bail!("orientation agent `{}` is not in trajectory.csv", o.agent);
    };
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let t_max = run.duration();
    let points = sampled(run.t.len(), MAX_POINTS)
        .map(|k| {
            let t = run.t[k];
            match (run.centroid(k), run.agents[oa].q[k]) {
                (Some((qc, _)), Some(q)) => {
                    let v = sub(q, qc);
                    let deg = v[1].atan2(v[0]).to_degrees();
                    (t, wrap_deg_around(deg, o.reference_deg))
                }
                _ => (t, f64::NAN),
            }
        })
        .collect();
    let series = [Series {
        label: format!("δ_c ({})", o.agent),
        colour: PALETTE[0],
        dashed: false,
        points,
    }];
    let references = [reference(
        format!("δ_ref = {:.1}°", o.reference_deg),
        BLACK,
        o.reference_deg,
        t_max,
    )];
    series_chart(
        &chart_area,
        &format!("{}: formation orientation", run.name),
        "angle about z (deg)",
        t_max,
        &series,
        &references,
        None,
    )?;
    draw_legend(
        &root,
        &legend_area,
        "Orientation",
        &legend_entries(&series, &references),
    )?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn plot_obstacles(run: &RunData, path: &Path) -> Result<()> {
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let uavs = run.uav_indices();
    let t_max = run.duration();
    let ticks: Vec<usize> = sampled(run.t.len(), MAX_POINTS).collect();
    // One series per UAV and obstacle when that stays readable, else one
    // per UAV (its nearest obstacle).
    let per_pair = uavs.len() * run.obstacles.len() <= PALETTE.len();
    let mut series = Vec::new();
    for (n, &i) in uavs.iter().enumerate() {
        let a = &run.agents[i];
        if per_pair {
            for (m, o) in run.obstacles.iter().enumerate() {
                let points = ticks
                    .iter()
                    .map(|&k| {
                        let t = run.t[k];
                        (t, a.q[k].map_or(f64::NAN, |q| o.surface_distance(q, t)))
                    })
                    .collect();
                let idx = n * run.obstacles.len() + m;
                series.push(Series {
                    label: if run.obstacles.len() == 1 {
                        a.id.clone()
                    } else {
                        format!("{} – {}", a.id, o.id)
                    },
                    colour: PALETTE[idx % PALETTE.len()],
                    dashed: false,
                    points,
                });
            }
        } else {
            let points = ticks
                .iter()
                .map(|&k| {
                    let t = run.t[k];
                    let d = a.q[k].map_or(f64::NAN, |q| {
                        run.obstacles
                            .iter()
                            .map(|o| o.surface_distance(q, t))
                            .fold(f64::INFINITY, f64::min)
                    });
                    (t, d)
                })
                .collect();
            series.push(Series {
                label: format!("{} (nearest)", a.id),
                colour: run.colour(n),
                dashed: n >= PALETTE.len(),
                points,
            });
        }
    }
    let references: Vec<Series> = run
        .d_obs_uav
        .map(|d| reference(format!("d_obs = {d:.3} m"), SAFETY, d, t_max))
        .into_iter()
        .chain(std::iter::once(reference(
            "surface".to_string(),
            LIGHT_GREY,
            0.0,
            t_max,
        )))
        .collect();
    series_chart(
        &chart_area,
        &format!("{}: distance to obstacle surface", run.name),
        "distance (m)",
        t_max,
        &series,
        &references,
        None,
    )?;
    draw_legend(
        &root,
        &legend_area,
        "UAV – obstacle",
        &legend_entries(&series, &references),
    )?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// The closest centre distance among `points` (a sweep along x: near
/// linear for a spread-out fleet); `None` with fewer than two.
fn closest_pair(points: &mut [P3]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    points.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut best = f64::INFINITY;
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            if points[j][0] - points[i][0] >= best {
                break;
            }
            best = best.min(norm(sub(points[i], points[j])));
        }
    }
    Some(best)
}

/// When the safety filter acted: the closest pair of each kind against the
/// separation (top) and the largest correction `‖v_safe − v_nominal‖` over
/// the robots of each kind (bottom).
fn plot_safety(run: &RunData, path: &Path) -> Result<()> {
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let (top, bottom) = chart_area.split_vertically(SERIES_SIZE.1 / 2);
    let t_max = run.duration();
    let ticks: Vec<usize> = sampled(run.t.len(), MAX_POINTS).collect();
    let kinds = [
        ("UAV", run.uav_indices(), run.safety_uav, 0),
        ("UGV", run.ugv_indices(), run.safety_ugv, 1),
    ];
    let mut pairs = Vec::new();
    let mut corrections = Vec::new();
    let mut references = Vec::new();
    let mut enabled = Vec::new();
    for (name, members, safety, c) in kinds {
        if members.is_empty() {
            continue;
        }
        if members.len() >= 2 {
            let points = ticks
                .iter()
                .map(|&k| {
                    let mut at: Vec<P3> =
                        members.iter().filter_map(|&i| run.agents[i].q[k]).collect();
                    (run.t[k], closest_pair(&mut at).unwrap_or(f64::NAN))
                })
                .collect();
            pairs.push(Series {
                label: format!("closest {name} pair"),
                colour: PALETTE[c],
                dashed: false,
                points,
            });
            if let Some((_, sep)) = safety {
                if !references
                    .iter()
                    .any(|r: &Series| (r.points[0].1 - sep).abs() < 1e-9)
                {
                    references.push(reference(
                        format!("separation {sep:.2} m"),
                        SAFETY,
                        sep,
                        t_max,
                    ));
                }
            }
        }
        let points = ticks
            .iter()
            .map(|&k| {
                let largest = members
                    .iter()
                    .filter_map(|&i| run.agents[i].safe[k])
                    .map(norm)
                    .fold(f64::NAN, f64::max);
                (run.t[k], largest)
            })
            .collect();
        corrections.push(Series {
            label: format!("largest {name} correction"),
            colour: PALETTE[c + 2],
            dashed: false,
            points,
        });
        if let Some((on, _)) = safety {
            enabled.push(format!("{name} filter {}", if on { "on" } else { "off" }));
        }
    }
    let state = if enabled.is_empty() {
        String::new()
    } else {
        format!(" ({})", enabled.join(", "))
    };
    series_chart(
        &top,
        &format!("{}: safety{state}", run.name),
        "distance (m)",
        t_max,
        &pairs,
        &references,
        Some(0.0),
    )?;
    series_chart(
        &bottom,
        "",
        "correction (m/s)",
        t_max,
        &corrections,
        &[],
        Some(0.0),
    )?;
    let mut entries = legend_entries(&pairs, &references);
    entries.extend(legend_entries(&corrections, &[]));
    draw_legend(&root, &legend_area, "Safety filter", &entries)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn plot_ugv_cluster(run: &RunData, path: &Path) -> Result<()> {
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let (top, bottom) = chart_area.split_vertically(SERIES_SIZE.1 / 2);
    let t_max = run.duration();
    let ticks: Vec<usize> = sampled(run.t.len(), MAX_POINTS).collect();
    let angle_ref = run.ugv_angle_deg.unwrap_or(180.0);
    let mut dist = Vec::new();
    let mut angle = Vec::new();
    for (n, &u) in run.ugv_indices().iter().enumerate() {
        let a = &run.agents[u];
        let Some(track) = run.clusters.iter().find(|c| c.ugv == a.id) else {
            continue;
        };
        let mut dp = Vec::new();
        let mut ap = Vec::new();
        for &k in &ticks {
            let t = run.t[k];
            match (a.q[k], step_lookup(&track.at, t)) {
                (Some(q), Some(c)) => {
                    let v = [q[0] - c[0], q[1] - c[1], 0.0];
                    let dist = norm(v);
                    dp.push((t, dist));
                    // The angle of a UGV sitting on its cluster centre is
                    // noise: leave a gap rather than a scribble.
                    let defined = dist > 0.05 * run.d_ugv.unwrap_or(1.0);
                    ap.push((
                        t,
                        if defined {
                            wrap_deg_around(v[1].atan2(v[0]).to_degrees(), angle_ref)
                        } else {
                            f64::NAN
                        },
                    ));
                }
                _ => {
                    dp.push((t, f64::NAN));
                    ap.push((t, f64::NAN));
                }
            }
        }
        let colour = PALETTE[n % PALETTE.len()];
        dist.push(Series {
            label: format!("{} to its cluster", a.id),
            colour,
            dashed: false,
            points: dp,
        });
        angle.push(Series {
            label: format!("{} angle", a.id),
            colour,
            dashed: false,
            points: ap,
        });
    }
    let dist_refs: Vec<Series> = run
        .d_ugv
        .map(|d| reference(format!("d_ugv = {d:.3} m"), BLACK, d, t_max))
        .into_iter()
        .collect();
    let angle_refs = [reference(
        format!("δ_ugv = {angle_ref:.0}°"),
        GREY,
        angle_ref,
        t_max,
    )];
    series_chart(
        &top,
        &format!("{}: UGV to cluster centre (x–y plane)", run.name),
        "distance (m)",
        t_max,
        &dist,
        &dist_refs,
        Some(0.0),
    )?;
    series_chart(
        &bottom,
        "",
        "angle centre→UGV (deg)",
        t_max,
        &angle,
        &angle_refs,
        None,
    )?;
    let mut entries = legend_entries(&dist, &dist_refs);
    entries.extend(
        angle_refs
            .iter()
            .map(|s| (s.label.clone(), Sample::Line(s.colour, true))),
    );
    draw_legend(&root, &legend_area, "UGV – cluster", &entries)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_angles_within_half_a_turn_of_the_centre() {
        assert!((wrap_deg_around(350.0, 0.0) - (-10.0)).abs() < 1e-12);
        assert!((wrap_deg_around(-170.0, 180.0) - 190.0).abs() < 1e-12);
        assert!((wrap_deg_around(90.0, 90.0) - 90.0).abs() < 1e-12);
    }

    #[test]
    fn clip_line_cuts_a_diagonal_at_the_box_corners() {
        let seg = clip_line((0.0, 0.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)).unwrap();
        assert!((seg.0 .0 + 1.0).abs() < 1e-12 && (seg.0 .1 + 1.0).abs() < 1e-12);
        assert!((seg.1 .0 - 1.0).abs() < 1e-12 && (seg.1 .1 - 1.0).abs() < 1e-12);
        assert!(clip_line((0.0, 5.0), (1.0, 0.0), (-1.0, 1.0), (-1.0, 1.0)).is_none());
    }

    #[test]
    fn closest_pair_sweeps_to_the_true_minimum() {
        let mut pts = vec![
            [0.0, 0.0, 0.0],
            [5.0, 0.0, 0.0],
            [0.1, 3.0, 0.0],
            [5.0, 0.3, 0.4],
        ];
        assert_eq!(closest_pair(&mut pts), Some(0.5));
        assert_eq!(closest_pair(&mut [[1.0, 2.0, 3.0]]), None);
    }

    #[test]
    fn step_lookup_takes_the_latest_entry_not_after_t() {
        let at = [(f64::NEG_INFINITY, [0.0; 3]), (10.0, [1.0, 0.0, 0.0])];
        assert_eq!(step_lookup(&at, 9.99), Some([0.0; 3]));
        assert_eq!(step_lookup(&at, 10.0), Some([1.0, 0.0, 0.0]));
    }

    #[test]
    fn sampled_ticks_keep_the_last_tick_and_respect_the_budget() {
        let ks: Vec<usize> = sampled(10_001, 2500).collect();
        assert_eq!(ks.first(), Some(&0));
        assert_eq!(ks.last(), Some(&10_000));
        assert!(ks.len() <= 2502, "{}", ks.len());
    }

    #[test]
    fn point_map_is_found_however_the_template_is_nested() {
        let v: Value = serde_json::json!({
            "kind": "shape",
            "Shape": {"template": {"uav1": [0.0, 0.0, 0.0], "uav2": [0.5, 0.0, 0.0]}}
        });
        let m = find_point_map(&v).unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m["uav2"], [0.5, 0.0, 0.0]);
    }
}
