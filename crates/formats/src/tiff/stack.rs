//! A stack of single-slice TIFF files: a directory of `.tif`/`.tiff` files or a glob pattern,
//! one z-slice per file in natural sort order (`slice_2` before `slice_10`).
//!
//! No slice goes missing silently: in a directory, every entry with a `.tif`/`.tiff` name,
//! and for a pattern every match, must be a readable regular file (after following symbolic
//! links). A dangling link, a FIFO, a socket, a device or a directory among them is an error
//! naming it, as is a file that cannot be opened; entries of other names in a directory are
//! not slices and are ignored.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use brickcast_store::sample::{SampleType, Scaling};
use brickcast_store::{
    Converted, GeometryError, InputError, SampleMeta, SampleSource, VolumeMeta, VolumeSource,
    MAX_DIM,
};

use super::{
    check_bytes, check_regular, format_err, image_metadata, open_decoder, page_layout, read_page,
    rounding, spacing, Layout,
};
use crate::InputOptions;

/// Compares two names the way people count: runs of digits by their value (`2` < `10`), the
/// rest character by character; names equal that way (`a01`, `a1`) by their bytes.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (x, y) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < x.len() && j < y.len() {
        if x[i].is_ascii_digit() && y[j].is_ascii_digit() {
            let (si, sj) = (i, j);
            while i < x.len() && x[i].is_ascii_digit() {
                i += 1;
            }
            while j < y.len() && y[j].is_ascii_digit() {
                j += 1;
            }
            let trim = |d: &[u8]| {
                let k = d.iter().position(|&c| c != b'0').unwrap_or(d.len());
                d[k..].to_vec()
            };
            let (na, nb) = (trim(&x[si..i]), trim(&y[sj..j]));
            match na.len().cmp(&nb.len()).then_with(|| na.cmp(&nb)) {
                Ordering::Equal => {}
                o => return o,
            }
        } else {
            match x[i].cmp(&y[j]) {
                Ordering::Equal => {}
                o => return o,
            }
            i += 1;
            j += 1;
        }
    }
    (x.len() - i).cmp(&(y.len() - j)).then_with(|| x.cmp(y))
}

fn is_tiff_name(p: &Path) -> bool {
    let n = p
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    n.ends_with(".tif") || n.ends_with(".tiff")
}

/// The files of the stack, in natural order.
fn stack_files(path: &Path) -> Result<Vec<PathBuf>, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut files = Vec::new();
    if path.is_dir() {
        for e in std::fs::read_dir(path).map_err(io)? {
            let p = e.map_err(io)?.path();
            if is_tiff_name(&p) {
                check_regular(&p)?;
                files.push(p);
            }
        }
        if files.is_empty() {
            return Err(format_err(path, "directory holds no .tif or .tiff files"));
        }
    } else {
        let pattern = path.to_string_lossy();
        let paths = glob::glob(&pattern)
            .map_err(|e| format_err(path, format!("not a valid glob pattern: {e}")))?;
        for p in paths {
            let p = p.map_err(|e| {
                let at = e.path().to_path_buf();
                InputError::Io {
                    path: at,
                    source: e.into(),
                }
            })?;
            check_regular(&p)?;
            files.push(p);
        }
        if files.is_empty() {
            return Err(format_err(path, "the pattern matches no files"));
        }
    }
    files.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    if files.len() as u64 > MAX_DIM {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::TooLarge(files.len() as u64),
        });
    }
    Ok(files)
}

/// The slices of a stack as raw samples, before conversion: one file decoded per slice.
pub struct StackPages {
    files: Vec<PathBuf>,
    meta: SampleMeta,
    layout: Layout,
    next: usize,
    scratch: Vec<u8>,
}

/// A stack of single-slice TIFF files converted to stored voxels by the rule of
/// [`brickcast_store::sample`].
pub struct TiffStackSource {
    files: Vec<PathBuf>,
    inner: Converted<StackPages>,
}

impl TiffStackSource {
    /// The files, in the order they become z-slices.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The type of the files' samples (before conversion).
    pub fn sample_type(&self) -> SampleType {
        self.inner.conversion().from
    }
}

/// Opens a directory of single-slice TIFF files, or the files a glob pattern matches: every
/// file must hold one page, all of the same size and type (the first that does not is named).
pub fn open_tiff_stack(path: &Path, opts: &InputOptions) -> Result<TiffStackSource, InputError> {
    let rounding = rounding(opts);
    let files = stack_files(path)?;
    let inner = Converted::open(
        path,
        || open_pages(path, files.clone(), opts),
        Scaling::IDENTITY,
        rounding,
    )?;
    Ok(TiffStackSource { files, inner })
}

fn open_pages(
    path: &Path,
    files: Vec<PathBuf>,
    opts: &InputOptions,
) -> Result<StackPages, InputError> {
    let mut first: Option<Layout> = None;
    let mut phys = None;
    for f in &files {
        let mut dec = open_decoder(f)?;
        let l = page_layout(&mut dec, f, None)?;
        if dec.more_images() {
            return Err(format_err(
                f,
                "holds more than one page; a stack takes single-slice files (convert a multi-page \
                 TIFF by naming the file itself)",
            ));
        }
        match first {
            None => {
                first = Some(l);
                phys = image_metadata(&mut dec, f)?.map(|o| o.spacing);
            }
            Some(want) if want != l => {
                return Err(format_err(
                    f,
                    format!(
                        "slice is {l} but {} is {want}: every slice must have the same size and \
                         type",
                        files[0].display()
                    ),
                ));
            }
            Some(_) => {}
        }
    }
    let layout = first.ok_or_else(|| format_err(path, "no TIFF files"))?;
    let meta = SampleMeta {
        dims: [
            layout.width as u64,
            layout.height as u64,
            files.len() as u64,
        ],
        sample: layout.sample.sample(),
        spacing: spacing(path, phys, opts)?,
        origin: [0.0; 3],
    };
    check_bytes(path, &meta)?;
    Ok(StackPages {
        files,
        meta,
        layout,
        next: 0,
        scratch: Vec::new(),
    })
}

impl SampleSource for StackPages {
    fn sample_meta(&self) -> &SampleMeta {
        &self.meta
    }

    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let Some(f) = self.files.get(self.next) else {
            return Err(format_err(
                self.files
                    .last()
                    .map(PathBuf::as_path)
                    .unwrap_or(Path::new("")),
                "read past the last slice",
            ));
        };
        let mut dec = open_decoder(f)?;
        let l = page_layout(&mut dec, f, None)?;
        if l != self.layout {
            return Err(format_err(
                f,
                format!(
                    "slice is now {l}, not {}: the file changed while the stack was read",
                    self.layout
                ),
            ));
        }
        read_page(&mut dec, self.layout, buf, &mut self.scratch, f, None)?;
        self.next += 1;
        Ok(())
    }
}

impl VolumeSource for TiffStackSource {
    fn meta(&self) -> &VolumeMeta {
        self.inner.meta()
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        self.inner.read_slice(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::natural_cmp;

    #[test]
    fn natural_order() {
        let mut v = vec![
            "slice_10.tif",
            "slice_2.tif",
            "slice_1.tif",
            "slice_02.tif",
            "a.tif",
            "slice_100.tif",
            "slice_9b.tif",
            "slice_9a.tif",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.tif",
                "slice_1.tif",
                "slice_02.tif",
                "slice_2.tif",
                "slice_9a.tif",
                "slice_9b.tif",
                "slice_10.tif",
                "slice_100.tif"
            ]
        );
        // Numbers beyond u64 compare by their digits.
        assert_eq!(
            natural_cmp("x99999999999999999999999", "x100000000000000000000000"),
            std::cmp::Ordering::Less
        );
    }
}
