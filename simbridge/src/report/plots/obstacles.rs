//! The plot of the distance of every robot to every obstacle.

use super::super::*;

pub(in crate::report) fn plot_obstacles(run: &RunData, path: &Path) -> Result<()> {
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
    let d = run.d_obs_uav;
    let references = vec![
        reference(format!("d_obs = {d:.3} m"), SAFETY, d, t_max),
        reference("surface".to_string(), LIGHT_GREY, 0.0, t_max),
    ];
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
pub(in crate::report) fn closest_pair(points: &mut [Vec3]) -> Option<f64> {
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
            best = best.min((points[i] - points[j]).norm());
        }
    }
    Some(best)
}
