//! The product law's way past obstacles (`law = "flockmesh"`): the
//! navigation target is routed around a sphere that blocks the straight
//! path, so a flock slides round it instead of stopping in front of it.
//!
//! Why: the thesis's γ pulls straight at the goal and its β pushes straight
//! away from the obstacle; where the two are opposed (an obstacle on the
//! path) they cancel and the flock stops (thesis §6.1.4.2, its local
//! minimum). The safety filter makes that worse, not better: it removes the
//! approaching part of the command and leaves nothing, so a robot heading
//! at the centre of a sphere waits in front of it until noise pushes it to
//! one side (docs/product-law.md has the measurement).
//!
//! The rule, pure and memoryless, evaluated at the point the law navigates
//! (the centre of what the robot sees):
//! - a sphere *blocks* when the segment from that point to the goal passes
//!   within `R = radius + margin` of its centre (the caller's margin covers
//!   the obstacle distance `d_obs` and the spread of the robots it steers),
//!   the goal itself is outside that ball, and the sphere lies ahead; the
//!   first blocking sphere along the segment is the one routed around;
//! - the waypoint lies along the tangent from the point to the inflated
//!   circle, on the side the goal is on (in the plane of the point, the
//!   centre and the goal), at the goal's distance, so the pull keeps its
//!   strength and only turns; inside the inflated ball the direction is the
//!   circle's tangent;
//! - exactly head-on the plane is undefined: the robot passes with the
//!   obstacle on its right (turns left about `+z`), a fixed rule so that
//!   robots that see the same picture choose the same side.
//!
//! The target is continuous where the path stops being blocked (at grazing
//! the tangent is the goal's direction), so nothing jumps when the goal
//! comes into view. It is discontinuous only exactly head-on, where a robot
//! that has started round one side keeps going (moving sideways moves the
//! goal line further to that side).
//!
//! Walls are not routed around (an infinite plane has no way round), and a
//! cluster of overlapping spheres is routed one sphere at a time: this is a
//! local planner, not a global one.

use super::terms::CoreInput;
use super::{Gains, Obstacle, Vec3};
use serde::Serialize;

/// Where navigation was routed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Route {
    /// Index of the sphere routed around, in the obstacle list.
    pub obstacle: usize,
    /// The target navigation used instead of the goal (m).
    pub waypoint: Vec3,
}

/// The waypoint that takes `from` around the first sphere of `obstacles`
/// blocking its straight path to `goal`, or `None` when nothing blocks.
pub fn around(from: &Vec3, goal: &Vec3, obstacles: &[Obstacle], margin: f64) -> Option<Route> {
    let to_goal = goal - from;
    let length = to_goal.norm();
    if length <= 0.0 {
        return None;
    }
    let ahead = to_goal / length;
    // The first blocking sphere along the path (ties: the lower index).
    let mut first: Option<(f64, usize, Vec3, f64)> = None;
    for (index, obstacle) in obstacles.iter().enumerate() {
        let Obstacle::Sphere { centre, radius } = obstacle else {
            continue;
        };
        let inflated = radius + margin;
        let to_centre = centre - from;
        let along = to_centre.dot(&ahead);
        let off_path = (to_centre - along * ahead).norm();
        let blocks = along > 0.0
            && along < length
            && off_path < inflated
            && (goal - centre).norm() > inflated;
        if blocks && first.is_none_or(|(a, ..)| along < a) {
            first = Some((along, index, to_centre, inflated));
        }
    }
    let (_, obstacle, to_centre, inflated) = first?;
    let distance = to_centre.norm();
    let towards = to_centre / distance;
    // The side: the goal's direction with its part towards the centre
    // removed; exactly head-on, left about +z (or +x for a vertical path).
    let mut side = ahead - ahead.dot(&towards) * towards;
    if side.norm() < 1e-9 {
        side = Vec3::z().cross(&towards);
        if side.norm() < 1e-9 {
            side = Vec3::x();
        }
    }
    let side = side.normalize();
    let direction = if distance > inflated {
        let sin = inflated / distance;
        let cos = (1.0 - sin * sin).sqrt();
        cos * towards + sin * side
    } else {
        side
    };
    Some(Route {
        obstacle,
        waypoint: from + direction * length,
    })
}

/// The product law's route for the robot of `input` navigating `centre`
/// (the centroid of it and its neighbours in range) to `goal`: the margin
/// is `d_obs` plus the spread of those robots about `centre`, so the whole
/// group it sees clears the sphere by `d_obs`.
pub(crate) fn for_flock(
    gains: &Gains,
    input: &CoreInput,
    centre: &Vec3,
    goal: &Vec3,
) -> Option<Route> {
    if input.obstacles.is_empty() {
        return None;
    }
    // The farthest of the robots seen from the centre (squared distances,
    // one root).
    let r2 = gains.r * gains.r;
    let spread = input
        .neighbours
        .iter()
        .filter(|n| *n.id != *input.id && (n.q - input.q).norm_squared() < r2)
        .map(|n| (n.q - centre).norm_squared())
        .fold((input.q - centre).norm_squared(), f64::max)
        .sqrt();
    around(centre, goal, input.obstacles, gains.d_obs + spread)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: f64, y: f64, radius: f64) -> Obstacle {
        Obstacle::Sphere {
            centre: Vec3::new(x, y, 1.0),
            radius,
        }
    }

    fn at(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 1.0)
    }

    #[test]
    fn a_clear_path_is_not_routed() {
        // Beside the path, behind the robot, beyond the goal, around the goal.
        let from = at(-2.0, 0.0);
        let goal = at(2.0, 0.0);
        for o in [
            sphere(0.0, 1.0, 0.25),
            sphere(-3.0, 0.0, 0.25),
            sphere(3.0, 0.0, 0.25),
            sphere(2.0, 0.0, 0.25),
        ] {
            assert_eq!(
                around(&from, &goal, std::slice::from_ref(&o), 0.3),
                None,
                "{o:?}"
            );
        }
        let wall = Obstacle::Wall {
            point: at(0.0, 0.0),
            normal: Vec3::x(),
        };
        assert_eq!(around(&from, &goal, &[wall], 0.3), None);
    }

    #[test]
    fn head_on_the_waypoint_is_the_left_tangent_at_the_goals_distance() {
        let from = at(-2.0, 0.0);
        let goal = at(2.0, 0.0);
        let r = around(&from, &goal, &[sphere(0.0, 0.0, 0.25)], 0.75).unwrap();
        assert_eq!(r.obstacle, 0);
        // Inflated radius 1 at distance 2: 30° to the left, length 4.
        let expected = from + 4.0 * Vec3::new(30f64.to_radians().cos(), 0.5, 0.0);
        assert!((r.waypoint - expected).norm() < 1e-12, "{:?}", r.waypoint);
    }

    #[test]
    fn the_side_is_the_goals_and_the_first_sphere_on_the_path_wins() {
        let from = at(-2.0, 0.0);
        let goal = at(2.0, -0.1);
        let spheres = [sphere(1.0, 0.0, 0.25), sphere(0.0, 0.05, 0.25)];
        let r = around(&from, &goal, &spheres, 0.3).unwrap();
        assert_eq!(r.obstacle, 1);
        // The goal line passes below the sphere's centre: round the right.
        assert!(r.waypoint.y < 0.0, "{:?}", r.waypoint);
        assert!(((r.waypoint - from).norm() - (goal - from).norm()).abs() < 1e-12);
    }

    #[test]
    fn the_waypoint_is_the_goal_direction_where_the_path_grazes() {
        // Just blocked: the detour is a hair off the goal's direction.
        let from = at(-2.0, 0.0);
        let goal = at(2.0, 0.0);
        let r = around(&from, &goal, &[sphere(0.0, 0.549_999, 0.25)], 0.3).unwrap();
        let turn = (r.waypoint - from)
            .normalize()
            .angle(&(goal - from).normalize());
        assert!(turn < 1e-3, "{turn}");
        assert!(r.waypoint.y < 0.0);
    }

    #[test]
    fn inside_the_inflated_ball_the_direction_is_the_tangent() {
        let from = at(-0.5, 0.0);
        let goal = at(2.0, 0.1);
        let r = around(&from, &goal, &[sphere(0.0, 0.0, 0.25)], 0.5).unwrap();
        let dir = (r.waypoint - from).normalize();
        assert!(
            dir.x.abs() < 1e-12 && (dir.y - 1.0).abs() < 1e-12,
            "{dir:?}"
        );
    }
}
