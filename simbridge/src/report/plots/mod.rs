//! One file per plot.

mod distances;
mod goal_error;
mod obstacles;
mod orientation;
mod paths;
mod safety;
mod ugv_cluster;

pub(super) use distances::*;
pub(super) use goal_error::*;
pub(super) use obstacles::*;
pub(super) use orientation::*;
pub(super) use paths::*;
pub(super) use safety::*;
pub(super) use ugv_cluster::*;
