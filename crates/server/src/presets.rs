//! Transfer-function presets: the named maps and the files given with `--tf`, scaled by the
//! viewer's opacity factor. A scaled function is built from the text of a transfer-function
//! file, so that the file the copied command writes gives the same function, bit for bit.

use std::path::{Path, PathBuf};

use brickcast_render::{RenderError, TransferFunction, NAMED_MAPS};
use brickcast_request::TransferSpec;

use crate::error::ServerError;

pub use brickcast_request::MAX_OPACITY_SCALE;

/// One preset.
#[derive(Clone, Debug)]
pub struct Preset {
    /// What the page shows and sends: a map's name, or the file's name.
    pub name: String,
    /// The function at opacity factor 1.
    pub transfer: TransferFunction,
    /// The file's `range` line, if any (a file preset).
    pub range: Option<[f64; 2]>,
    /// `--tf` for the command line: the map's name or the file's absolute path.
    pub arg: String,
    /// A file preset's text, read once at start (frames are built from it, never from the
    /// file again, so a file changed while the server runs changes nothing).
    pub text: Option<String>,
}

impl Preset {
    /// The preset as the request layer names a transfer function.
    pub fn spec(&self) -> TransferSpec {
        match &self.text {
            Some(t) => TransferSpec::Text(t.clone()),
            None => TransferSpec::Name(self.arg.clone()),
        }
    }
}

/// The named maps, then one preset per file (absolute paths, so the command line works from
/// any directory).
pub fn presets(files: &[PathBuf]) -> Result<Vec<Preset>, ServerError> {
    let mut out: Vec<Preset> = NAMED_MAPS
        .iter()
        .filter_map(|&n| {
            TransferFunction::named(n).map(|transfer| Preset {
                name: n.to_string(),
                transfer,
                range: None,
                arg: n.to_string(),
                text: None,
            })
        })
        .collect();
    for f in files {
        let text = TransferFunction::read_file(f)?;
        let (transfer, range) =
            TransferFunction::parse(&text).map_err(|what| RenderError::TransferFile {
                path: f.clone(),
                what,
            })?;
        let abs = std::fs::canonicalize(f).unwrap_or_else(|_| f.clone());
        let mut name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| f.display().to_string());
        while out.iter().any(|p| p.name == name) {
            name.push('\'');
        }
        out.push(Preset {
            name,
            transfer,
            range,
            arg: abs.display().to_string(),
            text: Some(text),
        });
    }
    Ok(out)
}

/// Whether `p` looks like a path the shell needs no quotes for.
fn plain(p: &str) -> bool {
    !p.is_empty()
        && p.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"/._-+,:=@%".contains(&b))
}

/// `s` quoted for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    if plain(s) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The absolute form of a store path for the command line.
pub fn absolute(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting() {
        assert_eq!(shell_quote("/a/b.bcs"), "/a/b.bcs");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote("$(rm)"), "'$(rm)'");
    }
}
