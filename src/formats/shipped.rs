//! The files the command line reads by default, compiled in: the default subject, its truth
//! subjects, the leg's URDF and the engine check's scene. A path to one of them (relative to
//! the repository's root, as the defaults name them) that does not exist under the working
//! directory reads the compiled-in copy, so `fesknee pipeline` runs from any folder; a file
//! that is there is always read from disk.

use std::path::{Component, Path};

/// The default subject: nominal values and search ranges.
pub const SUBJECT: &str = "scenes/subjects/s1.toml";
/// The default truth subject of the synthetic experiments.
pub const TRUTH: &str = "scenes/subjects/s1-truth.toml";
/// The default truth subject of a synthetic session (its muscle tiring).
pub const SESSION_TRUTH: &str = "scenes/subjects/s1-session-truth.toml";
/// The leg.
pub const URDF: &str = "urdf/leg.urdf";
/// The engine check's scene (a free swing), which names [`SUBJECT`] and [`URDF`].
pub const SCENE: &str = "scenes/pendulum.toml";

/// Each shipped file: its path from the repository's root and its text.
const FILES: [(&str, &str); 5] = [
    (SUBJECT, include_str!("../../scenes/subjects/s1.toml")),
    (TRUTH, include_str!("../../scenes/subjects/s1-truth.toml")),
    (
        SESSION_TRUTH,
        include_str!("../../scenes/subjects/s1-session-truth.toml"),
    ),
    (URDF, include_str!("../../urdf/leg.urdf")),
    (SCENE, include_str!("../../scenes/pendulum.toml")),
];

/// The text of the file at `path`; where there is no such file and `path` names a shipped
/// one (`.` and `..` taken as written: `scenes/../urdf/leg.urdf` is [`URDF`]), its
/// compiled-in copy; else the error reading it.
pub fn read(path: &Path) -> std::io::Result<String> {
    match std::fs::read_to_string(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            compiled_in(path).map(str::to_string).ok_or(e)
        }
        read => read,
    }
}

/// The compiled-in copy of the shipped file `path` names, if it names one.
fn compiled_in(path: &Path) -> Option<&'static str> {
    let mut parts: Vec<&str> = Vec::new();
    for component in path.components() {
        match component {
            Component::CurDir => {}
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::Normal(part) => parts.push(part.to_str()?),
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    let name = parts.join("/");
    FILES
        .iter()
        .find(|(p, _)| *p == name)
        .map(|(_, text)| *text)
}
