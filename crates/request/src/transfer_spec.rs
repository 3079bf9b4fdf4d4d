//! [`TransferSpec`]: a transfer function as a front end names it (a map, a file, its text or
//! control points), resolved into the engine's [`TransferFunction`].

use std::path::{Path, PathBuf};

use brickcast_render::{ControlPoint, TransferFunction, NAMED_MAPS};
use serde::{Deserialize, Serialize};

use crate::error::{Param, RequestError};

/// A transfer function as a front end names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransferSpec {
    /// A named map (`bone`) or, if no map has that name, a transfer-function file's path
    /// (what `--tf` and `tf=` take).
    Name(String),
    /// A transfer-function file's path.
    File(PathBuf),
    /// The text of a transfer-function file (docs/rendering.md § Transfer functions): portable
    /// to processes that cannot read the user's file.
    Text(String),
    /// Control points `[s, r, g, b, a]`, `s` in `[0, 1]` (Python's arrays and colormaps).
    Points(Vec<[f64; 5]>),
}

impl Default for TransferSpec {
    fn default() -> Self {
        TransferSpec::Name("linear".into())
    }
}

impl TransferSpec {
    /// The function, and the value range a file gives (if any).
    pub fn resolve(&self) -> Result<(TransferFunction, Option<[f64; 2]>), RequestError> {
        let bad = |what: String| RequestError::invalid(Param::Tf, self.shown(), what);
        match self {
            TransferSpec::Name(name) => {
                if let Some(tf) = TransferFunction::named(name) {
                    Ok((tf, None))
                } else if Path::new(name).exists() {
                    from_file(Path::new(name))
                } else {
                    Err(bad(format!(
                        "neither a named map ({}) nor an existing file",
                        NAMED_MAPS.join(", ")
                    )))
                }
            }
            TransferSpec::File(p) => from_file(p),
            TransferSpec::Text(t) => TransferFunction::parse(t).map_err(bad),
            TransferSpec::Points(rows) => {
                let points = rows
                    .iter()
                    .map(|&[s, r, g, b, a]| ControlPoint {
                        s,
                        opacity: a,
                        rgb: [r, g, b],
                    })
                    .collect();
                let tf = TransferFunction::from_points(points).map_err(bad)?;
                Ok((tf, None))
            }
        }
    }

    /// How the spec appears in an error message.
    fn shown(&self) -> String {
        match self {
            TransferSpec::Name(n) => format!("`{n}`"),
            TransferSpec::File(p) => format!("`{}`", p.display()),
            TransferSpec::Text(_) => "(text)".into(),
            TransferSpec::Points(p) => format!("({} points)", p.len()),
        }
    }
}

fn from_file(p: &Path) -> Result<(TransferFunction, Option<[f64; 2]>), RequestError> {
    TransferFunction::from_file(p)
        .map_err(|e| RequestError::Exec(brickcast_exec::ExecError::Render(e)))
}
