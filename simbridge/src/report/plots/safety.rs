//! The plot of the closest pairs against the separation and the filter's correction.

use super::super::*;

/// When the safety filter acted: the closest pair of each kind against the
/// separation (top) and the largest correction `‖v_safe − v_nominal‖` over
/// the robots of each kind (bottom).
pub(in crate::report) fn plot_safety(run: &RunData, path: &Path) -> Result<()> {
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
    for (name, members, (on, sep), c) in kinds {
        if members.is_empty() {
            continue;
        }
        if members.len() >= 2 {
            let points = ticks
                .iter()
                .map(|&k| {
                    let mut at: Vec<Vec3> =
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
        let points = ticks
            .iter()
            .map(|&k| {
                let largest = members
                    .iter()
                    .filter_map(|&i| run.agents[i].safe[k])
                    .map(|v| v.norm())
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
        enabled.push(format!("{name} filter {}", if on { "on" } else { "off" }));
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
