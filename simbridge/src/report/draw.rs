//! Drawing helpers every plot uses: the root area, markers, the legend
//! panel, a time-series chart, sampling.

use super::*;

pub(super) type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

pub(super) fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Marker shapes, drawn in pixels around a point.
#[derive(Clone, Copy, Debug)]
pub(super) enum Marker {
    Diamond,
    Star,
    Square,
    Pentagon,
    Hexagon,
    Plus,
    Cross,
    Circle,
}

pub(super) fn regular_polygon(at: (i32, i32), n: usize, r: f64, rot: f64) -> Vec<(i32, i32)> {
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

pub(super) fn draw_marker(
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
pub(super) enum Sample {
    Line(RGBColor, bool),
    Mark(Marker, RGBColor),
    Patch(RGBColor),
}

pub(super) fn draw_legend(
    root: &Root,
    area: &Root,
    title: &str,
    entries: &[(String, Sample)],
) -> Result<()> {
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

pub(super) fn padded_range(lo: f64, hi: f64, frac: f64, min_span: f64) -> (f64, f64) {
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
pub(super) struct Series {
    pub(super) label: String,
    pub(super) colour: RGBColor,
    pub(super) dashed: bool,
    pub(super) points: Vec<(f64, f64)>,
}

/// Draws one time-series chart into `area`, with horizontal reference lines.
pub(super) fn series_chart(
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
pub(super) fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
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
pub(super) fn reference(label: String, colour: RGBColor, y: f64, t_max: f64) -> Series {
    Series {
        label,
        colour,
        dashed: true,
        points: vec![(0.0, y), (t_max, y)],
    }
}

pub(super) fn legend_entries(series: &[Series], references: &[Series]) -> Vec<(String, Sample)> {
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

pub(super) fn new_root(path: &Path, size: (u32, u32)) -> Result<Root<'_>> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    Ok(root)
}

/// Tick stride so a plot draws at most about `max_points` points per series.
pub(super) fn stride(n: usize, max_points: usize) -> usize {
    n.div_ceil(max_points.max(1)).max(1)
}

pub(super) fn sampled(n: usize, max_points: usize) -> impl Iterator<Item = usize> {
    let s = stride(n, max_points);
    (0..n)
        .step_by(s)
        .chain(if n > 0 && !(n - 1).is_multiple_of(s) {
            Some(n - 1)
        } else {
            None
        })
}

pub(super) const MAX_POINTS: usize = 2500;
