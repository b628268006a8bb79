//! Why a scenario file was refused.
//!
//! Every message starts with the file, then names the field by its path in
//! the file (`agents[2].id`, `ugv.d_ugv`, `gains.uav.h_alpha`) and the value
//! that was refused, so a user can fix the file without reading code.

use flockmesh_agent::law::ParamError;

/// A scenario file that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {error}")]
    Read {
        /// The file as given.
        file: String,
        /// The IO error.
        error: std::io::Error,
    },
    /// TOML syntax, a type mismatch, an unknown key or a missing key.
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The file as given.
        file: String,
        /// 1-based line of the offending text (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A field holds a value it may not.
    #[error("{file}: {field} = {value}: {reason}")]
    Invalid {
        /// The file as given.
        file: String,
        /// Path of the field, e.g. `agents[2].id`.
        field: String,
        /// The refused value as written (strings quoted).
        value: String,
        /// What the value must satisfy.
        reason: String,
    },
    /// A table or field is missing, or present where it may not be.
    #[error("{file}: {field}: {reason}")]
    Structure {
        /// Path of the table or field, e.g. `ugv`.
        file: String,
        /// Path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A gain refused by `flockmesh_agent`'s `GainsConfig::resolve`.
    #[error("{file}: gains.{kind}.{error}")]
    Gains {
        /// The file as given.
        file: String,
        /// `uav` or `ugv`.
        kind: &'static str,
        /// The agent crate's error (`field = value: requirement`).
        error: ParamError,
    },
}

impl ScenarioError {
    /// The path of the field the error is about, when there is one
    /// (`agents[2].id`, `gains.uav.h_alpha`).
    pub fn field(&self) -> Option<String> {
        match self {
            ScenarioError::Invalid { field, .. } | ScenarioError::Structure { field, .. } => {
                Some(field.clone())
            }
            ScenarioError::Gains { kind, error, .. } => {
                let ParamError::Invalid { field, .. } = error;
                Some(format!("gains.{kind}.{field}"))
            }
            ScenarioError::Read { .. } | ScenarioError::Syntax { .. } => None,
        }
    }
}
