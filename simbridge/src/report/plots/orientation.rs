//! The plot of the formation's orientation against its reference.

use super::super::*;

pub(in crate::report) fn plot_orientation(run: &RunData, path: &Path) -> Result<()> {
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
