//! The context of a scene-file error: the file and the key path being read.

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::{Error, Result};

/// Context for config errors: the file and the key path under construction.
#[derive(Debug, Clone)]
pub struct Ctx<'a> {
    /// The scene file (or what stands for it: `<string>` for a scene given as text).
    pub path: &'a Path,
    /// The folder its relative paths resolve against (the file's own, or a given one).
    pub dir: &'a Path,
    /// Dotted key prefix, e.g. `sensor[0]`.
    pub key: String,
}

impl<'a> Ctx<'a> {
    /// A context for the file `path` at the top level, its relative paths resolving against
    /// the file's folder.
    pub fn new(path: &'a Path) -> Self {
        Ctx { path, dir: path.parent().unwrap_or(Path::new(".")), key: String::new() }
    }
    /// A context for `path`, its relative paths resolving against `dir`.
    pub fn in_dir(path: &'a Path, dir: &'a Path) -> Self {
        Ctx { path, dir, key: String::new() }
    }
    /// Child context `prefix.key`.
    pub fn at(&self, key: &str) -> Ctx<'a> {
        let key = match (self.key.is_empty(), key.starts_with('[')) {
            (true, _) => key.to_string(),
            (false, true) => format!("{}{key}", self.key),
            (false, false) => format!("{}.{key}", self.key),
        };
        Ctx { path: self.path, dir: self.dir, key }
    }
    /// An error at this context's key (or at `key` below it when non-empty).
    pub fn err(&self, key: &str, message: impl Into<String>) -> Error {
        let key = if key.is_empty() { self.key.clone() } else { self.at(key).key };
        Error::config(self.path, key, message)
    }
    /// Deserializes `value` into `T`, naming the failing field in the error.
    pub fn parse<T: DeserializeOwned>(&self, value: toml::Value) -> Result<T> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let inner = e.path().to_string();
            let key = if inner == "." || inner.is_empty() { String::new() } else { inner };
            self.err(&key, e.into_inner().to_string())
        })
    }
    /// Checks that `v` is finite and within `lo..=hi`.
    pub fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.err(key, format!("{v} is out of range: allowed {lo} to {hi}")))
        }
    }
}
