//! Transfer-function presets: the named maps and the files given with `--tf`, scaled by the
//! viewer's opacity factor. A scaled function is built from the text of a transfer-function
//! file, so that the file the copied command writes gives the same function, bit for bit.

use std::path::{Path, PathBuf};

use brickcast_render::{ControlPoint, TransferFunction, NAMED_MAPS};

use crate::error::ServerError;

/// The largest opacity factor a client may ask for.
pub const MAX_OPACITY_SCALE: f64 = 64.0;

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
            })
        })
        .collect();
    for f in files {
        let (transfer, range) = TransferFunction::from_file(f)?;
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
        });
    }
    Ok(out)
}

/// The control points of `tf` (the linear map as its two end points).
fn points_of(tf: &TransferFunction) -> Vec<ControlPoint> {
    match tf {
        TransferFunction::Linear => vec![
            ControlPoint {
                s: 0.0,
                opacity: 0.0,
                rgb: [0.0; 3],
            },
            ControlPoint {
                s: 1.0,
                opacity: 1.0,
                rgb: [1.0; 3],
            },
        ],
        TransferFunction::Points { points, .. } => points.clone(),
    }
}

/// The text of a transfer-function file for `tf` with every opacity multiplied by `k` and
/// clamped to 1 (a point is added where the scaled opacity crosses 1, so the function stays
/// piecewise linear). Numbers are printed with the shortest digits that read back exactly.
pub fn scaled_text(tf: &TransferFunction, k: f64) -> String {
    let pts = points_of(tf);
    let mut out: Vec<ControlPoint> = Vec::new();
    let clamp = |v: f64| v.clamp(0.0, 1.0);
    for (i, p) in pts.iter().enumerate() {
        let a = p.opacity * k;
        out.push(ControlPoint {
            opacity: clamp(a),
            ..*p
        });
        if let Some(q) = pts.get(i + 1) {
            let b = q.opacity * k;
            if (a < 1.0 && b > 1.0) || (a > 1.0 && b < 1.0) {
                let t = (1.0 - a) / (b - a);
                let s = (p.s + t * (q.s - p.s)).clamp(p.s, q.s);
                let rgb = std::array::from_fn(|c| clamp(p.rgb[c] + t * (q.rgb[c] - p.rgb[c])));
                out.push(ControlPoint {
                    s,
                    opacity: 1.0,
                    rgb,
                });
            }
        }
    }
    let mut text = String::new();
    for p in out {
        text += &format!(
            "{:?} {:?} {:?} {:?} {:?}\n",
            p.s, p.opacity, p.rgb[0], p.rgb[1], p.rgb[2]
        );
    }
    text
}

/// The function a preset gives at opacity factor `k`, and the file text that gives it (`None`
/// at `k = 1`: the preset itself).
pub fn scaled(preset: &Preset, k: f64) -> Result<(TransferFunction, Option<String>), String> {
    if k == 1.0 {
        return Ok((preset.transfer.clone(), None));
    }
    let text = scaled_text(&preset.transfer, k);
    let (tf, _) = TransferFunction::parse(&text)?;
    Ok((tf, Some(text)))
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
    fn scaling_clamps_at_one_with_a_crossing_point_and_reads_back_exactly() {
        let tf = TransferFunction::Linear;
        let text = scaled_text(&tf, 2.0);
        assert_eq!(
            text,
            "0.0 0.0 0.0 0.0 0.0\n0.5 1.0 0.5 0.5 0.5\n1.0 1.0 1.0 1.0 1.0\n"
        );
        let (parsed, _) = TransferFunction::parse(&text).unwrap();
        assert_eq!(parsed.eval(0.25).0, 0.5);
        assert_eq!(parsed.eval(0.75).0, 1.0);
        let bone = TransferFunction::named("bone").unwrap();
        let third = 1.0 / 3.0;
        let text = scaled_text(&bone, third);
        let (parsed, _) = TransferFunction::parse(&text).unwrap();
        for s in [0.0, 0.2, 0.5, 0.9, 1.0] {
            let want = bone.eval(s).0 * third;
            assert!((parsed.eval(s).0 - want).abs() < 1e-12, "{s}");
        }
        // The scaled function is exactly what the file text gives.
        let preset = &presets(&[]).unwrap()[3];
        let (tf, file) = scaled(preset, 0.7).unwrap();
        assert_eq!(TransferFunction::parse(&file.unwrap()).unwrap().0, tf);
        assert!(scaled(preset, 1.0).unwrap().1.is_none());
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(shell_quote("/a/b.bcs"), "/a/b.bcs");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote("$(rm)"), "'$(rm)'");
    }
}
