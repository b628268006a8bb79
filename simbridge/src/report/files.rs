//! The run folder's CSV files read back: `trajectory.csv` by column
//! name, `clusters.csv`, and the moving obstacles' tracks.

use super::*;

/// Column indices by header name.
pub(super) struct Columns(BTreeMap<String, usize>);

impl Columns {
    pub(super) fn new(headers: &csv::StringRecord, file: &Path, required: &[&str]) -> Result<Self> {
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

    pub(super) fn str<'r>(&self, rec: &'r csv::StringRecord, name: &str) -> &'r str {
        self.0
            .get(name)
            .and_then(|&i| rec.get(i))
            .unwrap_or("")
            .trim()
    }

    pub(super) fn f64(
        &self,
        rec: &csv::StringRecord,
        name: &str,
        file: &Path,
        line: u64,
    ) -> Result<f64> {
        let s = self.str(rec, name);
        let v: f64 = s.parse().map_err(|_| {
            anyhow!(
                "{} line {line}: column `{name}` is `{s}`, not a number",
                file.display()
            )
        })?;
        Ok(v)
    }

    pub(super) fn p3(
        &self,
        rec: &csv::StringRecord,
        names: [&str; 3],
        file: &Path,
        line: u64,
    ) -> Result<P3> {
        Ok([
            self.f64(rec, names[0], file, line)?,
            self.f64(rec, names[1], file, line)?,
            self.f64(rec, names[2], file, line)?,
        ])
    }
}

pub(super) fn open_csv(file: &Path) -> Result<csv::Reader<std::fs::File>> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(file)
        .with_context(|| format!("opening {}", file.display()))
}

pub(super) fn read_trajectory(file: &Path) -> Result<(Vec<f64>, Vec<AgentTrack>)> {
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

pub(super) fn read_clusters(file: &Path) -> Result<Vec<ClusterTrack>> {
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
pub(super) fn merge_moving_obstacles(
    file: &Path,
    obstacles: &mut Vec<ObstacleTrack>,
) -> Result<()> {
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

pub(super) fn step_lookup(at: &[(f64, P3)], t: f64) -> Option<P3> {
    let idx = at.partition_point(|(ts, _)| *ts <= t);
    if idx == 0 {
        None
    } else {
        Some(at[idx - 1].1)
    }
}
