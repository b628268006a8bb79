//! The plot of each UGV's distance to its cluster station.

use super::super::*;

pub(in crate::report) fn plot_ugv_cluster(run: &RunData, path: &Path) -> Result<()> {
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
                    let v = (q - c).xy();
                    let dist = v.norm();
                    dp.push((t, dist));
                    // The angle of a UGV sitting on its cluster centre is
                    // noise: leave a gap rather than a scribble.
                    let defined = dist > 0.05 * run.d_ugv.unwrap_or(1.0);
                    ap.push((
                        t,
                        if defined {
                            wrap_deg_around(v.y.atan2(v.x).to_degrees(), angle_ref)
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
