//! The plot of the x–y paths.

use super::super::*;

pub(in crate::report) fn plot_paths(run: &RunData, path: &Path) -> Result<()> {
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
            let reach = radius + run.d_obs_uav;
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
    let circle = |c: Vec3, r: f64| -> Vec<(f64, f64)> {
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
                let mut stops: Vec<Vec3> = Vec::new();
                for &(_, c) in &o.at {
                    if stops.last().is_none_or(|l| (*l - c).norm() > 1e-6) {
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
                    chart
                        .draw_series(DashedLineSeries::new(
                            circle(*c, radius + run.d_obs_uav),
                            5,
                            5,
                            SAFETY.stroke_width(1),
                        ))
                        .map_err(draw_err)?;
                }
                if many && stops.len() <= 12 {
                    // Label each stop with the times the obstacle arrived
                    // there (a stop visited twice gets both).
                    let mut labels: Vec<(Vec3, Vec<String>)> = Vec::new();
                    let mut last: Option<Vec3> = None;
                    for &(t, c) in &o.at {
                        if last.is_some_and(|l| (l - c).norm() < 1e-6) {
                            continue;
                        }
                        last = Some(c);
                        let time = format!("{:.0} s", if t.is_finite() { t.max(0.0) } else { 0.0 });
                        match labels.iter_mut().find(|(p, _)| (*p - c).norm() < 1e-6) {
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
        legend.push(("surface + d_obs".to_string(), Sample::Line(SAFETY, true)));
    }
    if any_wall {
        legend.push(("wall".to_string(), Sample::Line(BLACK, false)));
    }

    // Cluster centres: thin tracks, split where the centre jumps
    // (a reconfiguration), with hexagon start and plus end markers.
    for (n, c) in run.clusters.iter().enumerate() {
        let colour = PALETTE[(run.agents.len() + n) % PALETTE.len()];
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut prev: Option<Vec3> = None;
        let step = stride(c.at.len(), MAX_POINTS);
        for (k, &(_, q)) in c.at.iter().enumerate() {
            if k % step != 0 && k + 1 != c.at.len() {
                continue;
            }
            if prev.is_some_and(|p| (p - q).norm() > 0.15) {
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
                if a.kind == RobotKind::Uav {
                    "UAV"
                } else {
                    "UGV"
                }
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
            RobotKind::Uav => (Marker::Diamond, Marker::Star),
            RobotKind::Ugv => (Marker::Square, Marker::Pentagon),
        };
        has[usize::from(a.kind == RobotKind::Ugv)] = true;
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
pub(in crate::report) fn clip_line(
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
