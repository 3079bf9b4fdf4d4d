//! Helpers for the end-to-end tests of the `brickcast` binary: running it with readable
//! failures, checking the error contract, editing stores byte by byte, writing small input
//! volumes in every supported format, and decoding the outputs (PNG, .npy).

#![allow(dead_code)]

use std::collections::BTreeSet;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};

use brickcast_store::input::ByteOrder;
use brickcast_testkit::{RawVolume, Rng};

/// The binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_brickcast")
}

/// A path as a command-line argument (the temporary directories are plain UTF-8).
pub fn s(p: &Path) -> String {
    p.to_str().expect("UTF-8 path").to_string()
}

/// What one run of the binary did.
pub struct Out {
    pub args: Vec<String>,
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl fmt::Display for Out {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let quoted: Vec<String> = self
            .args
            .iter()
            .map(|a| {
                if a.is_empty() || a.contains([' ', '\'', '"']) {
                    format!("'{a}'")
                } else {
                    a.clone()
                }
            })
            .collect();
        writeln!(f, "command: brickcast {}", quoted.join(" "))?;
        writeln!(f, "exit:    {:?} ({})", self.status.code(), self.status)?;
        writeln!(f, "stdout:\n{}", indent(&self.stdout))?;
        write!(f, "stderr:\n{}", indent(&self.stderr))
    }
}

fn indent(text: &str) -> String {
    if text.is_empty() {
        return "    (empty)".into();
    }
    text.lines()
        .map(|l| format!("    | {}", l.escape_debug()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Runs `brickcast ARGS` with stdout and stderr piped.
pub fn run<S: AsRef<str>>(args: &[S]) -> Out {
    let args: Vec<String> = args.iter().map(|a| a.as_ref().to_string()).collect();
    let out = Command::new(bin())
        .args(&args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin()));
    Out {
        args,
        status: out.status,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs and requires success (exit 0, nothing that looks like a panic).
pub fn run_ok<S: AsRef<str>>(args: &[S]) -> Out {
    let out = run(args);
    assert!(
        out.status.success() && !out.stderr.contains("panicked"),
        "expected success\n{out}"
    );
    out
}

/// Lines a failing command may print on stderr before its error line: the informational
/// summary `convert` prints once the input header has been read, and the notes of an input
/// reader (files of a DICOM directory it ignored).
const INFO_PREFIXES: &[&str] = &["converting ", "note: "];

/// Checks the error contract of a failing command and returns its error line: a non-zero exit
/// that is not a panic (101) or a signal, no "panicked" anywhere, exactly one line starting
/// with `brickcast: error:` which is the last line of stderr, nothing else on stderr except the
/// informational lines of [`INFO_PREFIXES`], and the error line contains every one of `want`
/// (ASCII case-insensitively).
pub fn check_failure(out: &Out, want: &[&str]) -> Result<String, String> {
    let fail = |why: String| Err(format!("{why}\n{out}"));
    match out.status.code() {
        Some(0) => return fail("expected a failure, got exit 0".into()),
        Some(101) => return fail("exit code 101 (a panic)".into()),
        None => return fail("killed by a signal".into()),
        Some(_) => {}
    }
    if out.stderr.contains("panicked") {
        return fail("stderr mentions a panic".into());
    }
    let lines: Vec<&str> = out.stderr.lines().collect();
    let errors: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with("brickcast: error:"))
        .collect();
    if errors.len() != 1 {
        return fail(format!(
            "expected exactly one `brickcast: error:` line on stderr, found {}",
            errors.len()
        ));
    }
    let line = lines.last().copied().unwrap_or_default();
    if !line.starts_with("brickcast: error:") {
        return fail("the error line is not the last line of stderr".into());
    }
    if !out.stderr.ends_with('\n') || out.stderr.ends_with("\n\n") {
        return fail("stderr must end with the error line and one newline".into());
    }
    for other in &lines[..lines.len() - 1] {
        if !INFO_PREFIXES.iter().any(|p| other.starts_with(p)) {
            return fail(format!(
                "unexpected stderr line besides the error: {other:?}"
            ));
        }
    }
    let lower = line.to_ascii_lowercase();
    for w in want {
        if !lower.contains(&w.to_ascii_lowercase()) {
            return fail(format!("the error line does not mention {w:?}"));
        }
    }
    Ok(line.to_string())
}

/// Every entry of `dir`, recursively, as relative paths (hidden files included).
pub fn entries(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            out.insert(s(p.strip_prefix(root).expect("below root")));
            if p.is_dir() {
                walk(root, &p, out);
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

/// Collects failures of a data-driven test and panics once with all of them.
#[derive(Default)]
pub struct Failures(Vec<String>);

impl Failures {
    pub fn check(&mut self, case: &str, r: Result<(), String>) {
        if let Err(e) = r {
            self.0.push(format!("--- case `{case}`:\n{e}"));
        }
    }
    pub fn finish(self, cases: usize) {
        if !self.0.is_empty() {
            panic!(
                "{} of {cases} cases failed:\n\n{}",
                self.0.len(),
                self.0.join("\n\n")
            );
        }
    }
}

// ---- stores ----

pub const HEADER: usize = 256;
pub const ENTRY: usize = 40;

pub fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}
pub fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}
pub fn put_u64(b: &mut [u8], o: usize, v: u64) {
    b[o..o + 8].copy_from_slice(&v.to_le_bytes());
}
pub fn put_u32(b: &mut [u8], o: usize, v: u32) {
    b[o..o + 4].copy_from_slice(&v.to_le_bytes());
}

/// Brick count recorded in a store header.
pub fn brick_count(b: &[u8]) -> usize {
    u64_at(b, 112) as usize
}

/// Byte offset of the brick index (header bytes 120..128: after the header and, in a
/// version-2 store, the level table).
pub fn index_at(b: &[u8]) -> usize {
    u64_at(b, 120) as usize
}

/// Byte offset of index entry `i` (level 0's bricks come first).
pub fn entry_at(b: &[u8], i: usize) -> usize {
    index_at(b) + i * ENTRY
}

/// Recomputes the index CRC (header bytes 144..148) and then the header CRC (252..256).
pub fn reseal(b: &mut [u8]) {
    let n = brick_count(b);
    let at = index_at(b);
    let crc = crc32fast::hash(&b[at..at + n * ENTRY]);
    put_u32(b, 144, crc);
    reseal_header(b);
}

/// Recomputes only the header CRC (bytes 252..256, over 0..252).
pub fn reseal_header(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[..252]);
    put_u32(b, 252, crc);
}

/// `generate`s a phantom store.
pub fn generate(path: &Path, dims: [u64; 3], brick: u32) {
    run_ok(&[
        "generate",
        "-o",
        &s(path),
        "--dims",
        &format!("{},{},{}", dims[0], dims[1], dims[2]),
        "--brick",
        &brick.to_string(),
    ]);
}

/// `info --json` as a JSON value.
pub fn info_json(path: &Path) -> serde_json::Value {
    let out = run_ok(&["info", "--json", &s(path)]);
    serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("info --json is not JSON: {e}\n{out}"))
}

// ---- input volumes ----

/// How a test volume file stores its data.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Raw,
    Gzip,
}

/// The byte order of a test volume file's voxels.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    Little,
    Big,
}

/// A small u16 volume: a smooth blob plus a ramp, so that renders are not trivial.
pub struct Volume {
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub voxels: RawVolume,
}

impl Volume {
    pub fn blob(dims: [usize; 3], spacing: [f64; 3]) -> Volume {
        let c = dims.map(|d| (d as f64 - 1.0) / 2.0);
        let voxels = RawVolume::from_fn(dims.map(|d| d as u64), |[x, y, z]| {
            let p = [x as f64, y as f64, z as f64];
            let r2: f64 = (0..3).map(|a| ((p[a] - c[a]) / (c[a] + 1.0)).powi(2)).sum();
            let blob = (3000.0 * (1.0 - r2)).max(0.0);
            let ramp = ((x * 13 + y * 7 + z * 29) % 300) as f64;
            (blob + ramp) as u16
        })
        .with_spacing(spacing);
        Volume {
            dims,
            spacing,
            voxels,
        }
    }

    /// The largest voxel value.
    pub fn max(&self) -> f64 {
        self.voxels.values().into_iter().fold(f64::MIN, f64::max)
    }

    pub fn dims_arg(&self) -> String {
        format!("{},{},{}", self.dims[0], self.dims[1], self.dims[2])
    }
    pub fn spacing_arg(&self) -> String {
        format!(
            "{},{},{}",
            self.spacing[0], self.spacing[1], self.spacing[2]
        )
    }
    fn dims_ws(&self) -> String {
        format!("{} {} {}", self.dims[0], self.dims[1], self.dims[2])
    }
    fn spacing_ws(&self) -> String {
        format!(
            "{} {} {}",
            self.spacing[0], self.spacing[1], self.spacing[2]
        )
    }

    pub fn bytes_le(&self) -> Vec<u8> {
        self.voxels.bytes.clone()
    }
    pub fn bytes_be(&self) -> Vec<u8> {
        self.voxels.bytes_in(ByteOrder::Big)
    }

    /// Attached-header NRRD with the data in `encoding` and voxels in `endian` byte order.
    pub fn nrrd(&self, encoding: Encoding, endian: Endian) -> Vec<u8> {
        let gzip = encoding == Encoding::Gzip;
        let big = endian == Endian::Big;
        let mut out = format!(
            "NRRD0004\n# written by the brickcast CLI tests\ntype: ushort\ndimension: 3\n\
             sizes: {}\nspacings: {}\nendian: {}\nencoding: {}\n\n",
            self.dims_ws(),
            self.spacing_ws(),
            if big { "big" } else { "little" },
            if gzip { "gzip" } else { "raw" }
        )
        .into_bytes();
        let data = if big {
            self.bytes_be()
        } else {
            self.bytes_le()
        };
        if gzip {
            out.extend(gzip_bytes(&data));
        } else {
            out.extend(data);
        }
        out
    }

    /// Detached NRRD header naming `data_file` (little-endian raw).
    pub fn nhdr(&self, data_file: &str) -> String {
        format!(
            "NRRD0004\ntype: ushort\ndimension: 3\nsizes: {}\nspacings: {}\n\
             endian: little\nencoding: raw\ndata file: {data_file}\n",
            self.dims_ws(),
            self.spacing_ws()
        )
    }

    /// MetaImage header: `.mhd` naming `data_file`, or `.mha` with the data attached (`None`).
    pub fn metaimage(&self, data_file: Option<&str>) -> Vec<u8> {
        let mut out = format!(
            "ObjectType = Image\nNDims = 3\nDimSize = {}\nElementSpacing = {}\n\
             ElementType = MET_USHORT\nElementByteOrderMSB = False\nElementDataFile = {}\n",
            self.dims_ws(),
            self.spacing_ws(),
            data_file.unwrap_or("LOCAL")
        )
        .into_bytes();
        if data_file.is_none() {
            out.extend(self.bytes_le());
        }
        out
    }

    /// Single-file NIfTI-1 (`.nii`), little-endian uint16, no scaling, no qform/sform.
    pub fn nifti(&self) -> Vec<u8> {
        let mut h = nifti_header(self.dims, 512, 16, self.spacing);
        h.extend(self.bytes_le());
        h
    }
}

/// A 352-byte NIfTI-1 header plus empty extension for `dims` of `datatype` (`bitpix` bits).
pub fn nifti_header(dims: [usize; 3], datatype: i16, bitpix: i16, spacing: [f64; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [
        3,
        dims[0] as i16,
        dims[1] as i16,
        dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dim.iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&datatype.to_le_bytes());
    h[72..74].copy_from_slice(&bitpix.to_le_bytes());
    let pixdim: [f32; 8] = [
        1.0,
        spacing[0] as f32,
        spacing[1] as f32,
        spacing[2] as f32,
        1.0,
        1.0,
        1.0,
        1.0,
    ];
    for (i, p) in pixdim.iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    h[112..116].copy_from_slice(&1f32.to_le_bytes()); // scl_slope
    h[123] = 10; // xyzt_units: mm, s
    h[344..348].copy_from_slice(b"n+1\0");
    h
}

pub fn gzip_bytes(data: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(data).unwrap();
    enc.finish().unwrap()
}

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    p
}

/// Deterministic pseudo-random bytes (the testkit's generator), for "not a store" inputs.
pub fn noise(n: usize, seed: u64) -> Vec<u8> {
    Rng::new(seed).bytes(n)
}

// ---- outputs ----

/// A decoded 8-bit PNG.
pub struct Png {
    pub width: u32,
    pub height: u32,
    pub color: png::ColorType,
    pub pixels: Vec<u8>,
}

pub fn read_png(path: &Path) -> Png {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder
        .read_info()
        .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: PNG does not decode: {e}", path.display()));
    assert_eq!(
        info.bit_depth,
        png::BitDepth::Eight,
        "{}: bit depth",
        path.display()
    );
    buf.truncate(info.buffer_size());
    Png {
        width: info.width,
        height: info.height,
        color: info.color_type,
        pixels: buf,
    }
}

/// A parsed `.npy` file: `<f4` data of `shape`.
pub struct Npy {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// Parses a version-1 `.npy` file, checking magic, header alignment, dtype, order and that the
/// data length matches the shape exactly.
pub fn read_npy(path: &Path) -> Npy {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let what = path.display();
    assert!(b.len() >= 10, "{what}: too short for .npy");
    assert_eq!(&b[..6], b"\x93NUMPY", "{what}: magic");
    assert_eq!(b[6], 1, "{what}: major version");
    let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
    let start = 10 + hlen;
    assert!(b.len() >= start, "{what}: header longer than the file");
    assert_eq!(start % 64, 0, "{what}: data not 64-byte aligned");
    let header = std::str::from_utf8(&b[10..start]).expect("ASCII header");
    assert!(
        header.ends_with('\n'),
        "{what}: header must end in a newline"
    );
    assert!(
        header.contains("'descr': '<f4'"),
        "{what}: dtype in {header:?}"
    );
    assert!(
        header.contains("'fortran_order': False"),
        "{what}: order in {header:?}"
    );
    let shape_at = header.find("'shape': (").expect("shape") + "'shape': (".len();
    let shape_end = shape_at + header[shape_at..].find(')').expect("shape end");
    let shape: Vec<usize> = header[shape_at..shape_end]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().expect("shape number"))
        .collect();
    let count: usize = shape.iter().product();
    assert_eq!(
        b.len() - start,
        count * 4,
        "{what}: data length for shape {shape:?}"
    );
    let data = b[start..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Npy { shape, data }
}

// ---- cases: a temporary directory per case, the error contract of a failing command that
// must leave nothing behind, conversions and renders with the options the tests share ----

/// Options that keep renders small and fast.
pub const SMALL: [&str; 2] = ["--size", "24x20"];

/// A fresh temporary directory with `in/` (inputs) and `out/` (outputs) below it.
pub struct Case {
    _tmp: tempfile::TempDir,
    pub input: PathBuf,
    pub output: PathBuf,
}

impl Case {
    pub fn new() -> Case {
        let tmp = tempfile::tempdir().expect("tempdir");
        let input = tmp.path().join("in");
        let output = tmp.path().join("out");
        std::fs::create_dir(&input).unwrap();
        std::fs::create_dir(&output).unwrap();
        Case {
            _tmp: tmp,
            input,
            output,
        }
    }
    pub fn out(&self, name: &str) -> PathBuf {
        self.output.join(name)
    }
}

/// Runs a command that must fail cleanly and must leave `out/` empty and `in/` as it was.
pub fn expect_clean_failure(c: &Case, args: &[String], want: &[&str]) -> Result<(), String> {
    let before = entries(&c.input);
    let out = run(args);
    check_failure(&out, want)?;
    let left = entries(&c.output);
    if !left.is_empty() {
        return Err(format!(
            "the failed command left outputs behind: {left:?}\n{out}"
        ));
    }
    let after = entries(&c.input);
    if after != before {
        let new: Vec<_> = after.difference(&before).collect();
        let gone: Vec<_> = before.difference(&after).collect();
        return Err(format!(
            "the failed command changed the input directory (new {new:?}, gone {gone:?})\n{out}"
        ));
    }
    Ok(())
}

pub fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|a| a.to_string()).collect()
}

/// A render of `input` into `out/` with every optional output requested.
pub fn render_all_outputs(c: &Case, input: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = strings(&["render", &s(input), "-o", &s(&c.out("img.png"))]);
    if !extra.contains(&"--size") {
        a.extend(strings(&SMALL));
    }
    a.extend(strings(&[
        "--out-npy",
        &s(&c.out("img.npy")),
        "--stats-json",
        &s(&c.out("stats.json")),
    ]));
    a.extend(strings(extra));
    a
}

/// Execution modes and prefetch settings; every one must give the same image and errors.
pub const MODES: [&[&str]; 6] = [
    &["--mode", "conventional"],
    &["--mode", "data"],
    &["--mode", "data", "--prefetch", "rays", "--readers", "1"],
    &["--mode", "data", "--memory", "16KiB", "--group", "2"],
    &["--mode", "program"],
    &[
        "--mode",
        "program",
        "--prefetch",
        "rays",
        "--memory",
        "16KiB",
    ],
];

pub fn json_f64(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key)
        .and_then(|x| x.as_f64())
        .unwrap_or_else(|| panic!("`{key}` missing or not a number in {v:#}"))
}

pub fn json_u64(v: &serde_json::Value, key: &str) -> u64 {
    v.get(key)
        .and_then(|x| x.as_u64())
        .unwrap_or_else(|| panic!("`{key}` missing or not an unsigned integer in {v:#}"))
}

pub fn convert_to(input: &Path, output: &Path, extra: &[String]) {
    let mut args = strings(&["convert", &s(input), "-o", &s(output), "--brick", "8"]);
    args.extend_from_slice(extra);
    let out = run_ok(&args);
    assert!(output.is_file(), "convert wrote no store\n{out}");
}

pub fn render_to(input: &Path, output: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = strings(&[
        "render",
        &s(input),
        "-o",
        &s(output),
        "--size",
        "32x28",
        "--view",
        "1,0.3,-0.8",
        "--tf",
        "bone",
    ]);
    args.extend(strings(extra));
    run_ok(&args);
    std::fs::read(output).unwrap()
}

/// An OME-Zarr 0.4 image (Zarr v2, uncompressed, one chunk) of axes c, z, y, x holding `vols`.
pub fn ome_zarr_channels(dir: &Path, vols: &[&Volume]) -> PathBuf {
    let root = dir.join("cells.ome.zarr");
    let [nx, ny, nz] = vols[0].dims;
    std::fs::create_dir_all(root.join("0")).unwrap();
    std::fs::write(root.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    let attrs = serde_json::json!({"multiscales": [{"version": "0.4",
        "axes": [{"name": "c", "type": "channel"}, {"name": "z", "type": "space"},
                 {"name": "y", "type": "space"}, {"name": "x", "type": "space"}],
        "datasets": [{"path": "0", "coordinateTransformations":
            [{"type": "scale", "scale": [1.0, 1.5, 1.0, 1.0]}]}]}]});
    std::fs::write(root.join(".zattrs"), attrs.to_string()).unwrap();
    let c = vols.len();
    let zarray = serde_json::json!({"zarr_format": 2, "shape": [c, nz, ny, nx],
        "chunks": [c, nz, ny, nx], "dtype": "<u2", "compressor": null, "fill_value": 0,
        "order": "C", "filters": null});
    std::fs::write(root.join("0/.zarray"), zarray.to_string()).unwrap();
    let bytes: Vec<u8> = vols.iter().flat_map(|v| v.bytes_le()).collect();
    std::fs::write(root.join("0/0.0.0.0"), bytes).unwrap();
    root
}
