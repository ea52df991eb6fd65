//! The error type of `motion-core`.
//!
//! Every variant says where the problem is: the file, the line (for text formats), the JSON path (for
//! scenes and solve problems), the joint, frame, character or constraint at fault.

use std::path::PathBuf;

/// Everything that can go wrong while reading, validating or editing motion.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    /// A text file (BVH) is malformed at a given line.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The file (or `<memory>` for in-memory input).
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A binary or JSON-structured file (glTF, GLB) is malformed.
    #[error("{file}: {message}")]
    Format {
        /// The file.
        file: String,
        /// What is wrong, naming the accessor, buffer view, node or JSON path.
        message: String,
    },
    /// A scene or solve problem is invalid at a JSON path.
    #[error("{file}: {path}: {message}")]
    Json {
        /// The file.
        file: String,
        /// JSON path such as `constraints[3].frame`.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Data that is structurally inconsistent (a bug in a caller, or a reader's raw data that fails validation).
    #[error("invalid motion data: {0}")]
    Invalid(String),
    /// An operating-system error on a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The solver refused an edit. Its constraints are numbered as the solver's list has them;
    /// `ScenePaths::error` turns one into an error naming the scene's constraints instead.
    #[error(transparent)]
    Edit(#[from] crate::solver::laplacian::EditError),
}

impl MotionError {
    /// Shorthand for [`MotionError::Invalid`].
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::Invalid(message.into())
    }

    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

/// `text` with control characters (terminal escape sequences among them, and newlines) written as
/// `\u{..}` escapes, so that a joint, file or character name taken from a file cannot drive the terminal
/// it is printed on nor split an error across lines.
#[must_use]
pub fn escape_control(text: &str) -> String {
    if !text.chars().any(char::is_control) {
        return text.to_owned();
    }
    text.chars()
        .map(|c| {
            if c.is_control() {
                format!("\\u{{{:x}}}", u32::from(c))
            } else {
                c.to_string()
            }
        })
        .collect()
}
