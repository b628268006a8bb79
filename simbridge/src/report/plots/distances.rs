//! The plot of the inter-agent distances.

use super::super::*;

pub(in crate::report) fn plot_distances(run: &RunData, path: &Path) -> Result<()> {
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
                    (Some(qi), Some(qj)) => (run.t[k], (qi - qj).norm()),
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
