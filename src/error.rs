//! The library's one error type: every failure a user can cause, with what, where and what is allowed.

use std::path::PathBuf;

/// Everything that can go wrong in rangesim, carrying what a user needs to fix it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A file exists but its content is malformed (mesh, scene, rays file…).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the element (mesh, accessor, line) where possible.
        message: String,
    },
    /// A configuration value is missing, mistyped or out of range.
    #[error("{path}: `{key}`: {message}")]
    Config {
        /// The scene file (or `<command line>`).
        path: PathBuf,
        /// Dotted key, e.g. `sensor[0].hfov_deg`.
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The scene has no geometry a ray could hit.
    #[error("{0}: the scene has no triangles")]
    EmptyScene(PathBuf),
    /// No wgpu adapter could be found or opened.
    #[error("{0}")]
    NoAdapter(String),
    /// A WGSL shader failed to parse or validate (naga's rendered message).
    #[error("shader {name}: {message}")]
    Shader {
        /// Shader file name.
        name: String,
        /// naga's rendered diagnostic.
        message: String,
    },
    /// The GPU failed at run time (device lost, out of memory, map failure).
    #[error("GPU: {0}")]
    Gpu(String),
    /// The work does not fit the device or the implementation (stack depth, buffer limits).
    #[error("{0}")]
    Limit(String),
    /// A value a caller gave through the API (Python's arguments, not a file) is not allowed:
    /// what it is and what is allowed.
    #[error("{0}")]
    Argument(String),
}

/// Shorthand result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    /// A malformed-file error on `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), message: message.into() }
    }
    /// A configuration error at `key` in `path`.
    pub fn config(path: impl Into<PathBuf>, key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Config { path: path.into(), key: key.into(), message: message.into() }
    }
}
