//! The metadata half of Zarr input: which array of a directory is the image (an OME-Zarr
//! multiscale level, or a plain array), its axes (`axes`, else the defaults), their scale and
//! translation, and which array axes are x, y, z and which are fixed (channel, time).

use std::path::{Path, PathBuf};

use brickcast_store::InputError;
use serde_json::Value;

use super::bounded::MAX_METADATA_BYTES;
use super::{format_err, unsupported};
use crate::InputOptions;

/// What an array axis is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum AxisKind {
    Space,
    Channel,
    Time,
    /// Any other type (or none given): allowed only with one element.
    Other,
}

#[derive(Clone, Debug)]
pub(super) struct Axis {
    pub(super) name: String,
    pub(super) kind: AxisKind,
}

impl Axis {
    pub(super) fn from_name(name: &str) -> Axis {
        let kind = match name.to_ascii_lowercase().as_str() {
            "x" | "y" | "z" => AxisKind::Space,
            "c" | "channel" => AxisKind::Channel,
            "t" | "time" => AxisKind::Time,
            _ => AxisKind::Other,
        };
        Axis {
            name: name.to_string(),
            kind,
        }
    }
}

/// The image's metadata as this reader needs it: where the chosen array is, its axes, and
/// per axis its scale and translation.
pub(super) struct Image {
    /// The directory (or URL) the array paths are relative to (the zarrs store root).
    pub(super) root: PathBuf,
    /// The array's path inside the store (`/0`, or `/` for a plain array).
    pub(super) array_path: String,
    /// How many datasets (levels) the multiscale image has (1 for a plain array).
    pub(super) datasets: usize,
    pub(super) axes: Option<Vec<Axis>>,
    pub(super) scale: Option<Vec<f64>>,
    pub(super) translation: Option<Vec<f64>>,
}

/// Where metadata files come from: a directory, or the URL of an image served over HTTP.
/// Keys are `/`-separated paths relative to the image's root (`zarr.json`, `0/.zarray`).
pub(super) trait MetaKeys {
    /// The bytes of `key`, `None` when there is no such file; an error when it is not a
    /// regular file or holds more than [`MAX_METADATA_BYTES`].
    fn read(&self, key: &str) -> Result<Option<Vec<u8>>, InputError>;
    /// Whether `key` exists (as anything).
    fn exists(&self, key: &str) -> Result<bool, InputError> {
        Ok(self.read(key)?.is_some())
    }
    /// The file or URL of `key` (of the root itself for `""`), for messages.
    fn path(&self, key: &str) -> PathBuf;
}

/// The metadata files of a directory.
pub(super) struct DirKeys<'a>(pub(super) &'a Path);

impl MetaKeys for DirKeys<'_> {
    fn read(&self, key: &str) -> Result<Option<Vec<u8>>, InputError> {
        let path = self.path(key);
        let m = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(InputError::Io { path, source: e }),
        };
        if !m.is_file() {
            return Err(format_err(&path, "is not a regular file"));
        }
        if m.len() > MAX_METADATA_BYTES {
            return Err(too_large(&path, m.len()));
        }
        std::fs::read(&path)
            .map(Some)
            .map_err(|e| InputError::Io { path, source: e })
    }
    fn exists(&self, key: &str) -> Result<bool, InputError> {
        Ok(self.path(key).exists())
    }
    fn path(&self, key: &str) -> PathBuf {
        let key = key.trim_end_matches('/');
        if key.is_empty() {
            self.0.to_path_buf()
        } else {
            self.0.join(key)
        }
    }
}

/// The error of a metadata file of `len` bytes, more than [`MAX_METADATA_BYTES`].
pub(super) fn too_large(path: &Path, len: u64) -> InputError {
    format_err(
        path,
        format!(
            "holds {len} bytes, more than the {} MiB a metadata file may",
            MAX_METADATA_BYTES >> 20
        ),
    )
}

/// The JSON of metadata file `key`, `None` when there is none.
fn read_json(keys: &dyn MetaKeys, key: &str) -> Result<Option<Value>, InputError> {
    let Some(bytes) = keys.read(key)? else {
        return Ok(None);
    };
    let path = keys.path(key);
    let text = String::from_utf8(bytes).map_err(|_| format_err(&path, "is not UTF-8 text"))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| format_err(&path, format!("invalid JSON: {e}")))
}

/// Reads the group or array metadata at `dir` and finds the array of `level`.
pub(super) fn find_image(dir: &Path, level: u32) -> Result<Image, InputError> {
    find_image_in(&DirKeys(dir), "", level)
}

/// Reads the group or array metadata under `prefix` (`""` or ending in `/`) of `keys` and
/// finds the array of `level`.
pub(super) fn find_image_in(
    keys: &dyn MetaKeys,
    prefix: &str,
    level: u32,
) -> Result<Image, InputError> {
    let v3 = format!("{prefix}zarr.json");
    if let Some(meta) = read_json(keys, &v3)? {
        let v3 = keys.path(&v3);
        let node = meta.get("node_type").and_then(Value::as_str).unwrap_or("");
        match node {
            "array" => return Ok(plain_array(keys.path(prefix))),
            "group" => {}
            _ => {
                return Err(format_err(
                    &v3,
                    "no `node_type` of `array` or `group` (not Zarr v3 metadata)",
                ));
            }
        }
        let attrs = meta.get("attributes").cloned().unwrap_or(Value::Null);
        // NGFF 0.5 keeps its metadata under `ome`; accept 0.4-style top-level keys too.
        let ome = attrs.get("ome").cloned().unwrap_or_else(|| attrs.clone());
        return image_from_attrs(keys, prefix, &v3, &ome, level, |d| {
            keys.exists(&format!("{d}zarr.json"))
        });
    }
    if keys.exists(&format!("{prefix}.zarray"))? {
        return Ok(plain_array(keys.path(prefix)));
    }
    let zattrs = format!("{prefix}.zattrs");
    if let Some(attrs) = read_json(keys, &zattrs)? {
        return image_from_attrs(keys, prefix, &keys.path(&zattrs), &attrs, level, |d| {
            Ok(keys.exists(&format!("{d}.zattrs"))? || keys.exists(&format!("{d}.zgroup"))?)
        });
    }
    let zgroup = format!("{prefix}.zgroup");
    if keys.exists(&zgroup)? {
        return Err(format_err(
            &keys.path(&zgroup),
            "a Zarr v2 group without .zattrs: no OME multiscales metadata (give the array's \
             directory to read a plain array)",
        ));
    }
    Err(format_err(
        &keys.path(prefix),
        "no zarr.json, .zarray, .zattrs or .zgroup: not a Zarr array or group",
    ))
}

pub(super) fn plain_array(root: PathBuf) -> Image {
    Image {
        root,
        array_path: "/".into(),
        datasets: 1,
        axes: None,
        scale: None,
        translation: None,
    }
}

/// The image of a group's (OME) attributes `attrs`, read from `file`, the group being at
/// `prefix` of `keys`.
pub(super) fn image_from_attrs(
    keys: &dyn MetaKeys,
    prefix: &str,
    file: &Path,
    attrs: &Value,
    level: u32,
    is_group: impl Fn(&str) -> Result<bool, InputError>,
) -> Result<Image, InputError> {
    let Some(multiscales) = attrs.get("multiscales") else {
        // bioformats2raw: the images are groups 0, 1, … of a group without multiscales.
        let sub = format!("{prefix}0/");
        if attrs.get("bioformats2raw.layout").is_some() && is_group(&sub)? {
            return find_image_in(keys, &sub, level);
        }
        return Err(format_err(
            file,
            "a Zarr group without OME multiscales metadata (no `multiscales`; give the array's \
             directory to read a plain array)",
        ));
    };
    let ms = multiscales
        .as_array()
        .and_then(|a| a.first())
        .and_then(Value::as_object)
        .ok_or_else(|| format_err(file, "`multiscales` is not a list of objects"))?;
    let axes = match ms.get("axes") {
        None => None,
        Some(Value::Array(list)) => Some(
            list.iter()
                .enumerate()
                .map(|(i, a)| parse_axis(file, i, a))
                .collect::<Result<Vec<_>, _>>()?,
        ),
        Some(_) => return Err(format_err(file, "multiscales `axes` is not a list")),
    };
    let datasets = ms
        .get("datasets")
        .and_then(Value::as_array)
        .ok_or_else(|| format_err(file, "multiscales has no `datasets` list"))?;
    if datasets.is_empty() {
        return Err(format_err(file, "multiscales `datasets` is empty"));
    }
    let n = datasets.len();
    let ds = datasets.get(level as usize).ok_or_else(|| {
        format_err(
            file,
            format!(
                "--zarr-level {level}: the image has {n} level{} (0..={})",
                if n == 1 { "" } else { "s" },
                n - 1
            ),
        )
    })?;
    let path = ds
        .get("path")
        .and_then(Value::as_str)
        .ok_or_else(|| format_err(file, format!("dataset {level} has no `path`")))?;
    if path.is_empty()
        || path
            .split('/')
            .any(|p| p == ".." || p == "." || p.is_empty())
    {
        return Err(format_err(
            file,
            format!("dataset {level}: path `{path}` is not a relative path inside the group"),
        ));
    }
    let ndim = axes.as_ref().map(Vec::len);
    let (mut scale, mut translation) = transforms(
        file,
        &format!("dataset {level}"),
        ds.get("coordinateTransformations"),
        ndim,
    )?;
    // Transformations of the whole multiscale apply after the dataset's.
    let (ms_scale, ms_trans) = transforms(
        file,
        "multiscales",
        ms.get("coordinateTransformations"),
        ndim,
    )?;
    if ms_scale.is_some() || ms_trans.is_some() {
        let n = scale
            .as_ref()
            .or(translation.as_ref())
            .or(ms_scale.as_ref())
            .or(ms_trans.as_ref())
            .map_or(0, Vec::len);
        let s0 = scale.unwrap_or_else(|| vec![1.0; n]);
        let t0 = translation.unwrap_or_else(|| vec![0.0; n]);
        let s1 = ms_scale.unwrap_or_else(|| vec![1.0; n]);
        let t1 = ms_trans.unwrap_or_else(|| vec![0.0; n]);
        if [s0.len(), t0.len(), s1.len(), t1.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(format_err(
                file,
                "coordinateTransformations of different lengths",
            ));
        }
        scale = Some((0..n).map(|i| s0[i] * s1[i]).collect());
        translation = Some((0..n).map(|i| t0[i] * s1[i] + t1[i]).collect());
    }
    Ok(Image {
        root: keys.path(prefix),
        array_path: format!("/{path}"),
        datasets: n,
        axes,
        scale,
        translation,
    })
}

pub(super) fn parse_axis(file: &Path, i: usize, a: &Value) -> Result<Axis, InputError> {
    match a {
        // NGFF 0.3: axes are names.
        Value::String(s) => Ok(Axis::from_name(s)),
        Value::Object(o) => {
            let name = o
                .get("name")
                .and_then(Value::as_str)
                .ok_or_else(|| format_err(file, format!("axis {i} has no `name`")))?;
            let kind = match o.get("type").and_then(Value::as_str) {
                Some("space") => AxisKind::Space,
                Some("channel") => AxisKind::Channel,
                Some("time") => AxisKind::Time,
                Some(_) => AxisKind::Other,
                None => Axis::from_name(name).kind,
            };
            Ok(Axis {
                name: name.to_string(),
                kind,
            })
        }
        _ => Err(format_err(
            file,
            format!("axis {i} is neither a name nor an object"),
        )),
    }
}

type Transforms = (Option<Vec<f64>>, Option<Vec<f64>>);

/// The scale and translation of a `coordinateTransformations` list (each `None` when absent).
pub(super) fn transforms(
    file: &Path,
    whose: &str,
    list: Option<&Value>,
    ndim: Option<usize>,
) -> Result<Transforms, InputError> {
    let Some(list) = list else {
        return Ok((None, None));
    };
    let list = list.as_array().ok_or_else(|| {
        format_err(
            file,
            format!("{whose}: coordinateTransformations is not a list"),
        )
    })?;
    let (mut scale, mut translation) = (None, None);
    for t in list {
        let ty = t.get("type").and_then(Value::as_str).unwrap_or("");
        let numbers = |key: &str| -> Result<Vec<f64>, InputError> {
            if t.get("path").is_some() {
                return Err(unsupported(
                    file,
                    format!("{whose}: a {ty} transformation stored in a file (`path`)"),
                ));
            }
            let v = t.get(key).and_then(Value::as_array).ok_or_else(|| {
                format_err(
                    file,
                    format!("{whose}: {ty} transformation has no `{key}` list"),
                )
            })?;
            let v: Vec<f64> = v
                .iter()
                .map(|x| x.as_f64().filter(|f| f.is_finite()))
                .collect::<Option<_>>()
                .ok_or_else(|| format_err(file, format!("{whose}: `{key}` holds a non-number")))?;
            if let Some(n) = ndim {
                if v.len() != n {
                    return Err(format_err(
                        file,
                        format!("{whose}: `{key}` has {} values for {n} axes", v.len()),
                    ));
                }
            }
            Ok(v)
        };
        match ty {
            "scale" if scale.is_none() => scale = Some(numbers("scale")?),
            "translation" if translation.is_none() => translation = Some(numbers("translation")?),
            "identity" => {}
            "scale" | "translation" => {
                return Err(format_err(
                    file,
                    format!("{whose}: more than one {ty} transformation"),
                ));
            }
            other => {
                return Err(unsupported(
                    file,
                    format!("{whose}: coordinate transformation of type `{other}`"),
                ));
            }
        }
    }
    Ok((scale, translation))
}

/// Where brickcast's x, y and z are among the array's axes, and the index read on each of the
/// others.
pub(super) struct Layout {
    /// Array axis of x, y, z.
    pub(super) xyz: [usize; 3],
    /// For every array axis: `Some(i)` for a fixed index (channel, time, a length-1 axis).
    pub(super) fixed: Vec<Option<u64>>,
}

pub(super) fn layout(
    meta_path: &Path,
    shape: &[u64],
    axes: &[Axis],
    opts: &InputOptions,
) -> Result<Layout, InputError> {
    let names = axes
        .iter()
        .map(|a| a.name.as_str())
        .collect::<Vec<_>>()
        .join(",");
    if axes.len() != shape.len() {
        return Err(format_err(
            meta_path,
            format!(
                "the array has {} dimensions but the metadata names {} axes ({names})",
                shape.len(),
                axes.len()
            ),
        ));
    }
    let space: Vec<usize> = (0..axes.len())
        .filter(|&i| axes[i].kind == AxisKind::Space)
        .collect();
    if space.len() != 3 {
        return Err(unsupported(
            meta_path,
            format!(
                "{} spatial axes ({names}): brickcast reads volumes of 3 (z, y, x)",
                space.len()
            ),
        ));
    }
    let by_name = |n: &str| {
        space
            .iter()
            .copied()
            .find(|&i| axes[i].name.eq_ignore_ascii_case(n))
    };
    let xyz = match (by_name("x"), by_name("y"), by_name("z")) {
        (Some(x), Some(y), Some(z)) => [x, y, z],
        _ => [space[2], space[1], space[0]],
    };
    let mut fixed = vec![None; axes.len()];
    let mut pick = |kind: AxisKind, flag: &str, given: Option<u64>, what: &str| {
        let found: Vec<usize> = (0..axes.len()).filter(|&i| axes[i].kind == kind).collect();
        if found.len() > 1 {
            return Err(unsupported(
                meta_path,
                format!("{} {what} axes ({names})", found.len()),
            ));
        }
        match (found.first(), given) {
            (None, Some(g)) => Err(format_err(
                meta_path,
                format!("{flag} {g}: the array has no {what} axis (axes {names})"),
            )),
            (None, None) => Ok(()),
            (Some(&i), g) => {
                let g = g.unwrap_or(0);
                if g >= shape[i] {
                    return Err(format_err(
                        meta_path,
                        format!(
                            "{flag} {g}: {what} axis `{}` has {} (0..={})",
                            axes[i].name,
                            shape[i],
                            shape[i].saturating_sub(1)
                        ),
                    ));
                }
                fixed[i] = Some(g);
                Ok(())
            }
        }
    };
    pick(AxisKind::Channel, "--channel", opts.channel, "channel")?;
    pick(AxisKind::Time, "--time", opts.time, "time")?;
    for (i, a) in axes.iter().enumerate() {
        if a.kind == AxisKind::Other {
            if shape[i] != 1 {
                return Err(unsupported(
                    meta_path,
                    format!(
                        "axis `{}` ({} elements) is neither space, channel nor time",
                        a.name, shape[i]
                    ),
                ));
            }
            fixed[i] = Some(0);
        }
    }
    Ok(Layout { xyz, fixed })
}
