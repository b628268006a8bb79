//! Plots of a finished run, drawn like the thesis's figures.
//!
//! [`render`] reads a run folder with [`RunFolder::open`] (the layout every
//! runner writes, typed) and writes PNG files beside it: the paths in the x–y plane, the inter-agent
//! distances against their desired values, the centroid-to-goal error, the
//! formation's orientation, the distances to obstacles against `d_obs` and
//! the UGV-to-cluster distances against `d_ugv`. It works from the files
//! alone, so the same plots come out of a pure run, a mesh run or a run
//! recorded on robots.
//!
//! What the run's metrics recorded is plotted as recorded: the goal error
//! and the orientation come from `series.csv`. What no file holds per tick —
//! every pair's distance, each obstacle's, each UGV's to its cluster, the
//! filter's correction — is computed from `trajectory.csv` with the
//! metrics' definitions. Quantities follow DESIGN §7 and the thesis:
//! distances between UAVs are Euclidean (3-D), the orientation `δ_c` is the
//! angle about z of the vector from the UAV centroid to the orientation
//! agent, and the UGV-to-cluster distance is measured in the x–y plane (the
//! cluster centre flies above the ground robot; the thesis works in the
//! plane).
//!
//! Text is drawn with the DejaVu Sans font embedded by the `dejavu` crate
//! and registered once with plotters, so rendering needs no system fonts.
//! (plotters 0.3.7's `ab_glyph` text path drops each glyph's left side
//! bearing, so letter spacing is slightly uneven; the text stays legible.)
//!
//! Rendering is deterministic: the same run folder gives byte-identical
//! PNGs.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, bail, Context, Result};
use flockmesh_schemas::RobotKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::run_folder::{files, ClusterRow, ObstacleRow, RunFolder, SeriesRow, TrajectoryRow};
use crate::scenario::raw::RawObstacleKind;
use crate::scenario::resolved::ResolvedObstacle;
use crate::scenario::Vec3;

/// Pixel size (width, height) of the path plot.
pub const PATHS_SIZE: (u32, u32) = (1000, 800);
/// Pixel size (width, height) of every time-series plot.
pub const SERIES_SIZE: (u32, u32) = (1000, 600);

/// File name of the x–y path plot (always written).
pub const PATHS_PNG: &str = "paths.png";
/// File name of the inter-agent distance plot (two or more UAVs).
pub const DISTANCES_PNG: &str = "distances.png";
/// File name of the centroid-to-goal error plot (scenarios with a goal).
pub const GOAL_ERROR_PNG: &str = "goal_error.png";
/// File name of the orientation plot (scenarios with an orientation reference).
pub const ORIENTATION_PNG: &str = "orientation.png";
/// File name of the obstacle distance plot (scenarios with obstacles).
pub const OBSTACLES_PNG: &str = "obstacle_distances.png";
/// File name of the UGV-to-cluster plot (scenarios with UGVs and `clusters.csv`).
pub const UGV_CLUSTER_PNG: &str = "ugv_cluster.png";
/// File name of the safety plot: the closest pair of each kind against the
/// separation, and the filter's largest correction (runs whose
/// `trajectory.csv` has the `safe_*` columns).
pub const SAFETY_PNG: &str = "safety.png";

/// Width in pixels of the legend panel on the right of every plot.
const LEGEND_W: u32 = 230;
const FONT: &str = "sans-serif";

/// Colours of agents, pairs and series (the "tab10" palette: distinct on
/// white and for the common colour-vision deficiencies).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const GREY: RGBColor = RGBColor(110, 110, 110);
const LIGHT_GREY: RGBColor = RGBColor(200, 200, 200);
const OBSTACLE_FILL: RGBColor = RGBColor(170, 170, 170);
const SAFETY: RGBColor = RGBColor(200, 60, 60);

/// Renders every plot that applies to the run in `run_dir` and returns the
/// paths of the PNG files written, in the order of the file-name constants
/// above. Plots that do not apply (no goal, no obstacles, ...) are skipped.
///
/// Errors name the file that is missing or malformed.
pub fn render(run_dir: &Path) -> Result<Vec<PathBuf>> {
    render_with(run_dir, false)
}

/// [`render`] into a run's staged folder, whose data is complete but which
/// still holds the marker until the plots are drawn (`run_folder::Staged`).
pub(crate) fn render_staged(run_dir: &Path) -> Result<Vec<PathBuf>> {
    render_with(run_dir, true)
}

fn render_with(run_dir: &Path, staged: bool) -> Result<Vec<PathBuf>> {
    ensure_fonts()?;
    let run = RunData::load(run_dir, staged)?;
    let mut written = Vec::new();

    let path = run_dir.join(PATHS_PNG);
    plot_paths(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
    written.push(path);

    if run.uav_indices().len() >= 2 {
        let path = run_dir.join(DISTANCES_PNG);
        plot_distances(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run.goal.is_some() {
        let path = run_dir.join(GOAL_ERROR_PNG);
        plot_goal_error(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run.orientation.is_some() {
        let path = run_dir.join(ORIENTATION_PNG);
        plot_orientation(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if !run.obstacles.is_empty() && !run.uav_indices().is_empty() {
        let path = run_dir.join(OBSTACLES_PNG);
        plot_obstacles(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if !run.clusters.is_empty() && !run.ugv_indices().is_empty() {
        let path = run_dir.join(UGV_CLUSTER_PNG);
        plot_ugv_cluster(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    if run
        .agents
        .iter()
        .any(|a| a.safe.iter().any(Option::is_some))
    {
        let path = run_dir.join(SAFETY_PNG);
        plot_safety(&run, &path).with_context(|| format!("drawing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Registers DejaVu Sans (regular and bold) as plotters' "sans-serif"
/// family, once per process.
fn ensure_fonts() -> Result<()> {
    static FONTS: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| {
                    "the embedded DejaVu Sans regular font is not a valid TTF".to_string()
                })?;
            plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
                .map_err(|_| "the embedded DejaVu Sans bold font is not a valid TTF".to_string())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

mod data;
mod draw;
mod plots;
mod tracks;

use data::*;
use draw::*;
use plots::*;
use tracks::*;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_angles_within_half_a_turn_of_the_centre() {
        assert!((wrap_deg_around(350.0, 0.0) - (-10.0)).abs() < 1e-12);
        assert!((wrap_deg_around(-170.0, 180.0) - 190.0).abs() < 1e-12);
        assert!((wrap_deg_around(90.0, 90.0) - 90.0).abs() < 1e-12);
    }

    #[test]
    fn clip_line_cuts_a_diagonal_at_the_box_corners() {
        let seg = clip_line((0.0, 0.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)).unwrap();
        assert!((seg.0 .0 + 1.0).abs() < 1e-12 && (seg.0 .1 + 1.0).abs() < 1e-12);
        assert!((seg.1 .0 - 1.0).abs() < 1e-12 && (seg.1 .1 - 1.0).abs() < 1e-12);
        assert!(clip_line((0.0, 5.0), (1.0, 0.0), (-1.0, 1.0), (-1.0, 1.0)).is_none());
    }

    #[test]
    fn closest_pair_sweeps_to_the_true_minimum() {
        let mut pts = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(5.0, 0.0, 0.0),
            Vec3::new(0.1, 3.0, 0.0),
            Vec3::new(5.0, 0.3, 0.4),
        ];
        assert_eq!(closest_pair(&mut pts), Some(0.5));
        assert_eq!(closest_pair(&mut [Vec3::new(1.0, 2.0, 3.0)]), None);
    }

    #[test]
    fn step_lookup_takes_the_latest_entry_not_after_t() {
        let at = [(f64::NEG_INFINITY, Vec3::zeros()), (10.0, Vec3::x())];
        assert_eq!(step_lookup(&at, 9.99), Some(Vec3::zeros()));
        assert_eq!(step_lookup(&at, 10.0), Some(Vec3::x()));
    }

    #[test]
    fn sampled_ticks_keep_the_last_tick_and_respect_the_budget() {
        let ks: Vec<usize> = sampled(10_001, 2500).collect();
        assert_eq!(ks.first(), Some(&0));
        assert_eq!(ks.last(), Some(&10_000));
        assert!(ks.len() <= 2502, "{}", ks.len());
    }
}
