//! Why a mission command could not be built.

use flockmesh_schemas::IdError;

/// Why a mission command could not be built. Messages name the argument
/// (or file field) and the offending value.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// A vector argument is not three comma-separated finite numbers.
    #[error("{arg}: expected three comma-separated finite numbers x,y,z, got {value:?}")]
    BadVector {
        /// The argument or field, e.g. `--position`.
        arg: String,
        /// The value given.
        value: String,
    },
    /// A number is not finite or out of its range.
    #[error("{arg}: {value} is invalid: {why}")]
    BadNumber {
        /// The argument or field.
        arg: String,
        /// The value given.
        value: f64,
        /// What is wrong with it.
        why: &'static str,
    },
    /// A finite value past the protocol's physical bounds
    /// (`flockmesh_schemas::limits`): a goal at 1e160 m.
    #[error("{arg}: {value} is out of bounds: {why}")]
    OutOfBounds {
        /// The argument or field.
        arg: String,
        /// The value given.
        value: String,
        /// The bound it breaks, named.
        why: String,
    },
    /// An id is not a valid agent or obstacle id.
    #[error("{arg}: {source}")]
    BadId {
        /// The argument or field.
        arg: String,
        /// Why the id is refused.
        source: IdError,
    },
    /// A file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A file is not valid TOML of the expected shape.
    #[error("parsing {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The TOML error, with its location.
        message: String,
    },
    /// Waypoint times do not start at `>= 0` or do not strictly increase.
    #[error("waypoints[{index}].t_s: {t_s} must be >= 0 and greater than the previous waypoint's")]
    WaypointOrder {
        /// Index in the file.
        index: usize,
        /// Its time.
        t_s: f64,
    },
    /// A waypoint file with no waypoints.
    #[error("{path}: no [[waypoints]] entries")]
    NoWaypoints {
        /// The file.
        path: String,
    },
    /// An obstacle entry lacks a field its kind needs.
    #[error("obstacles[{index}] ({id}): kind {kind:?} needs field {field:?}")]
    MissingField {
        /// Index in the file.
        index: usize,
        /// The obstacle id.
        id: String,
        /// The kind.
        kind: String,
        /// The missing field.
        field: &'static str,
    },
    /// An obstacle entry has a field its kind does not use.
    #[error("obstacles[{index}] ({id}): kind {kind:?} does not take field {field:?}")]
    ExtraField {
        /// Index in the file.
        index: usize,
        /// The obstacle id.
        id: String,
        /// The kind.
        kind: String,
        /// The field given.
        field: &'static str,
    },
    /// Two obstacles with the same id in one set.
    #[error("obstacles: id {id:?} appears twice")]
    DuplicateObstacle {
        /// The id.
        id: String,
    },
    /// An id list flag given with no id (`--ids ""`).
    #[error("{arg}: empty; name at least one id, or leave the flag out for the whole fleet")]
    EmptyIds {
        /// The flag.
        arg: String,
    },
    /// The same id twice in one list.
    #[error("{arg}: id {id:?} is given twice")]
    DuplicateId {
        /// The flag.
        arg: String,
        /// The id.
        id: String,
    },
    /// More ids than the wire carries.
    #[error("{arg}: {count} ids, at most {max} allowed")]
    TooManyIds {
        /// The flag.
        arg: String,
        /// How many were given.
        count: usize,
        /// The bound.
        max: usize,
    },
    /// `obstacles remove --id` names an obstacle the fleet does not hold.
    #[error("--id: no obstacle {id:?} in the current set (holds: {held:?})")]
    NoSuchObstacle {
        /// The id asked for.
        id: String,
        /// The ids the set holds.
        held: Vec<String>,
    },
}
