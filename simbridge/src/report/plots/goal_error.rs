//! The plot of the centroid's distance to the goal, as the run's metrics
//! recorded it (`series.csv`'s `goal_error_m`, `goal_velocity_error_m_s`).

use super::super::*;

pub(in crate::report) fn plot_goal_error(run: &RunData, path: &Path) -> Result<()> {
    if run.goal.is_none() {
        bail!("the run has no goal");
    }
    let root = new_root(path, SERIES_SIZE)?;
    let (chart_area, legend_area) = root.split_horizontally(SERIES_SIZE.0 - LEGEND_W);
    let (top, bottom) = chart_area.split_vertically(SERIES_SIZE.1 / 2);
    let t_max = run.duration();
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    for k in sampled(run.series.len(), MAX_POINTS) {
        let s = &run.series[k];
        pos.push((s.t, s.goal_error_m.unwrap_or(f64::NAN)));
        vel.push((s.t, s.goal_velocity_error_m_s.unwrap_or(f64::NAN)));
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
