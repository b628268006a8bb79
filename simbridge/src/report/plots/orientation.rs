//! The plot of the formation's orientation against its reference: the
//! reference less the error the run's metrics recorded (`series.csv`'s
//! `orientation_error_deg`, `δ_ref − δ_c` wrapped to ±180°).

use super::super::*;

pub(in crate::report) fn plot_orientation(run: &RunData, path: &Path) -> Result<()> {
    let Some(o) = &run.orientation else {
        bail!("the run has no orientation reference");
    };
    if !run.agents.iter().any(|a| a.id == o.agent) {
        bail!("orientation agent `{}` is not in trajectory.csv", o.agent);
    }
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let t_max = run.duration();
    let points = sampled(run.series.len(), MAX_POINTS)
        .map(|k| {
            let s = &run.series[k];
            let error = s.orientation_error_deg.unwrap_or(f64::NAN);
            (s.t, o.reference_deg - error)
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
