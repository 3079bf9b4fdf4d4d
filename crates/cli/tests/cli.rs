//! End-to-end tests of the `brickcast` binary: the error contract on malformed inputs and bad
//! options (one `brickcast: error:` line naming the file and the problem, a non-zero exit, no
//! panic, no output or hidden temporary file left behind), and the working paths (generate,
//! info, render, convert from every input format, demo), checked through the files they write.

mod common;

use std::path::{Path, PathBuf};

use brickcast_testkit::shared_files_or_skip;
use common::*;

/// Options that keep renders small and fast.
const SMALL: [&str; 2] = ["--size", "24x20"];

/// A fresh temporary directory with `in/` (inputs) and `out/` (outputs) below it.
struct Case {
    _tmp: tempfile::TempDir,
    input: PathBuf,
    output: PathBuf,
}

impl Case {
    fn new() -> Case {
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
    fn out(&self, name: &str) -> PathBuf {
        self.output.join(name)
    }
}

/// Runs a command that must fail cleanly and must leave `out/` empty and `in/` as it was.
fn expect_clean_failure(c: &Case, args: &[String], want: &[&str]) -> Result<(), String> {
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

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|a| a.to_string()).collect()
}

/// A render of `input` into `out/` with every optional output requested.
fn render_all_outputs(c: &Case, input: &Path, extra: &[&str]) -> Vec<String> {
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

// ---------------------------------------------------------------------------------------------
// Malformed inputs
// ---------------------------------------------------------------------------------------------

/// A reference store generated once per test that needs one: 5×5×3 = 75 bricks of 8³.
fn reference_store(dir: &Path) -> Vec<u8> {
    let p = dir.join("reference.bcs");
    generate(&p, [40, 33, 20], 8);
    let b = std::fs::read(&p).unwrap();
    std::fs::remove_file(&p).unwrap();
    b
}

type Edit = Box<dyn Fn(&[u8]) -> Vec<u8>>;

/// Every way a store file can be broken, with what the error must say (besides the path).
fn broken_stores() -> Vec<(&'static str, Edit, Vec<&'static str>)> {
    fn edit(f: impl Fn(&mut Vec<u8>) + 'static) -> Edit {
        Box::new(move |b: &[u8]| {
            let mut v = b.to_vec();
            f(&mut v);
            v
        })
    }
    let data_offset = |b: &[u8]| u64_at(b, 128) as usize;
    vec![
        (
            "random bytes",
            Box::new(|_: &[u8]| noise(5000, 7)) as Edit,
            vec!["not a brickcast store"],
        ),
        (
            "empty file",
            Box::new(|_: &[u8]| Vec::new()),
            vec!["not a brickcast store"],
        ),
        (
            "three bytes of magic",
            Box::new(|_: &[u8]| b"BRI".to_vec()),
            vec!["not a brickcast store"],
        ),
        (
            "another format version",
            // Version is checked before the header CRC, so no resealing is needed.
            edit(|b| put_u32(b, 8, 3)),
            vec!["version 3", "not supported"],
        ),
        (
            "another format version, resealed",
            edit(|b| {
                put_u32(b, 8, 7);
                reseal_header(b);
            }),
            vec!["version 7"],
        ),
        (
            "truncated inside the header",
            edit(|b| b.truncate(100)),
            vec!["truncated", "header"],
        ),
        (
            "truncated right after the magic",
            edit(|b| b.truncate(8)),
            vec!["truncated", "header"],
        ),
        (
            "truncated inside the index",
            edit(|b| {
                let at = entry_at(b, 10) + 3;
                b.truncate(at)
            }),
            vec!["truncated", "index"],
        ),
        (
            "truncated inside the data",
            edit(move |b| {
                let at = data_offset(b) + 1000;
                b.truncate(at)
            }),
            vec!["truncated", "data"],
        ),
        (
            "last byte missing",
            edit(|b| {
                b.pop();
            }),
            vec!["truncated", "data"],
        ),
        (
            "trailing garbage",
            edit(|b| b.extend_from_slice(b"trailing")),
            vec!["8 unexpected bytes"],
        ),
        (
            "header checksum mismatch",
            edit(|b| b[50] ^= 0x10),
            vec!["header checksum"],
        ),
        (
            "index checksum mismatch",
            edit(|b| {
                let at = entry_at(b, 4) + 20;
                b[at] ^= 0x01
            }),
            vec!["index checksum"],
        ),
        (
            "index entry outside the file",
            edit(|b| {
                let at = entry_at(b, 3);
                put_u64(b, at, 1_000_000_000);
                reseal(b);
            }),
            vec!["brick 3", "outside the file", "offset 1000000000"],
        ),
        (
            "index entry whose end overflows",
            edit(|b| {
                let at = entry_at(b, 5) + 8;
                put_u64(b, at, u64::MAX - 10);
                reseal(b);
            }),
            vec!["brick 5", "outside the file"],
        ),
        (
            "index entry with the wrong length",
            edit(|b| {
                let at = entry_at(b, 2) + 8;
                let l = u64_at(b, at);
                put_u64(b, at, l - 1);
                reseal(b);
            }),
            vec!["brick 2", "length"],
        ),
        (
            "dims whose product overflows",
            edit(|b| {
                for o in [16, 24, 32] {
                    put_u64(b, o, 1 << 40);
                }
                reseal_header(b);
            }),
            vec!["invalid header", "overflow"],
        ),
        (
            "dims just past u64",
            edit(|b| {
                put_u64(b, 16, 1 << 32);
                put_u64(b, 24, 1 << 32);
                put_u64(b, 32, 2);
                reseal_header(b);
            }),
            vec!["invalid header"],
        ),
        (
            "zero dimension",
            edit(|b| {
                put_u64(b, 24, 0);
                reseal_header(b);
            }),
            vec!["invalid header", "dimension"],
        ),
        (
            "unknown voxel type",
            edit(|b| {
                b[40] = 99;
                reseal_header(b);
            }),
            vec!["invalid header", "voxel type"],
        ),
        (
            "brick size zero",
            edit(|b| {
                put_u32(b, 44, 0);
                reseal_header(b);
            }),
            vec!["invalid header", "brick size"],
        ),
        (
            "brick count disagrees with the geometry",
            edit(|b| {
                put_u64(b, 112, 74);
                reseal(b);
            }),
            vec!["invalid header", "brick count"],
        ),
        (
            "NaN spacing",
            edit(|b| {
                b[56..64].copy_from_slice(&f64::NAN.to_le_bytes());
                reseal_header(b);
            }),
            vec!["invalid header", "spacing"],
        ),
    ]
}

#[test]
fn malformed_stores_fail_cleanly_in_info_and_render() {
    let setup = tempfile::tempdir().unwrap();
    let good = reference_store(setup.path());
    let cases = broken_stores();
    let mut failures = Failures::default();
    for (name, edit, want) in &cases {
        let c = Case::new();
        let path = write(&c.input, "broken.bcs", edit(&good));
        let p = s(&path);
        let mut want_all = vec![p.as_str()];
        want_all.extend(want.iter().copied());
        failures.check(
            &format!("{name} (info)"),
            expect_clean_failure(&c, &strings(&["info", &p]), &want_all),
        );
        failures.check(
            &format!("{name} (info --json)"),
            expect_clean_failure(&c, &strings(&["info", "--json", &p]), &want_all),
        );
        failures.check(
            &format!("{name} (render)"),
            expect_clean_failure(&c, &render_all_outputs(&c, &path, &[]), &want_all),
        );
    }
    failures.finish(cases.len() * 3);
}

#[test]
fn missing_paths_and_directories_fail_cleanly() {
    let mut failures = Failures::default();
    let c = Case::new();
    let missing = c.input.join("no-such-store.bcs");
    let dir = c.input.join("a-directory.bcs");
    std::fs::create_dir(&dir).unwrap();
    let cases: Vec<(&str, PathBuf, Vec<&str>)> = vec![
        ("nonexistent path", missing, vec!["os error 2"]),
        ("directory", dir, vec!["directory"]),
    ];
    for (name, path, want) in &cases {
        let p = s(path);
        let mut want_all = vec![p.as_str()];
        want_all.extend(want.iter().copied());
        failures.check(
            &format!("{name} (info)"),
            expect_clean_failure(&c, &strings(&["info", &p]), &want_all),
        );
        failures.check(
            &format!("{name} (render)"),
            expect_clean_failure(&c, &render_all_outputs(&c, path, &[]), &want_all),
        );
        // With raw options the input is read as a raw volume instead of a store.
        let mut raw = render_all_outputs(&c, path, &[]);
        raw.extend(strings(&["--dims", "4,4,4", "--dtype", "u8"]));
        failures.check(
            &format!("{name} (render as raw)"),
            expect_clean_failure(&c, &raw, &want_all),
        );
        failures.check(
            &format!("{name} (convert)"),
            expect_clean_failure(
                &c,
                &strings(&[
                    "convert",
                    &p,
                    "-o",
                    &s(&c.out("c.bcs")),
                    "--dims",
                    "4,4,4",
                    "--dtype",
                    "u8",
                ]),
                &want_all,
            ),
        );
    }
    failures.finish(cases.len() * 4);
}

/// The first brick that is not constant, its offset and length, from the index.
fn first_varying_brick(b: &[u8]) -> (usize, u64, u64) {
    (0..brick_count(b))
        .map(|i| {
            let e = entry_at(b, i);
            (i, u64_at(b, e), u64_at(b, e + 8), u32_at(b, e + 36))
        })
        .find(|&(_, _, _, flags)| flags & 1 == 0)
        .map(|(i, off, len, _)| (i, off, len))
        .expect("a non-constant brick")
}

#[test]
fn flipped_byte_in_brick_data_fails_render_with_brick_and_offset() {
    let c = Case::new();
    let mut b = reference_store(&c.input);
    let (brick, offset, len) = first_varying_brick(&b);
    b[(offset + len / 2) as usize] ^= 0x5a;
    let path = write(&c.input, "flipped.bcs", &b);
    // Opening checks header and index only: info still works and says nothing false.
    let info = run_ok(&["info", &s(&path)]);
    assert!(info.stdout.contains("75"), "info output\n{info}");
    let brick_s = format!("brick {brick}");
    let offset_s = format!("offset {offset}");
    let want = [s(&path), brick_s, offset_s, "checksum".to_string()];
    let want: Vec<&str> = want.iter().map(String::as_str).collect();
    let mut failures = Failures::default();
    let mut n = 0;
    for mode in MODES {
        for threads in ["1", "2"] {
            let mut opts = vec!["--threads", threads];
            opts.extend_from_slice(mode);
            failures.check(
                &format!("render --threads {threads} {}", mode.join(" ")),
                expect_clean_failure(&c, &render_all_outputs(&c, &path, &opts), &want),
            );
            n += 1;
        }
    }
    failures.finish(n);
}

/// Execution modes and prefetch settings; every one must give the same image and errors.
const MODES: [&[&str]; 6] = [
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

/// Files written into `in/` for a convert case.
type Files = Vec<(&'static str, Vec<u8>)>;

struct ConvertCase {
    name: &'static str,
    files: Files,
    input: &'static str,
    args: Vec<&'static str>,
    /// What the error line must mention (besides the input path, with [`Names::Input`]).
    want: Vec<&'static str>,
    names: Names,
    /// What `render` on the same input with the same options must do.
    direct: Direct,
}

/// Whether a convert case's error line must name the input path.
#[derive(Clone, Copy, PartialEq)]
enum Names {
    /// The input path, and `want`.
    Input,
    /// Only `want`: the error is about an option, or names another file (a detached header's
    /// data file).
    WantOnly,
}

/// How rendering a malformed convert input directly must fail.
#[derive(Clone, Copy, PartialEq)]
enum Direct {
    /// With the same error as convert.
    Same,
    /// With any clean error naming the input: without `--dims` the file is taken for a store
    /// (today: "not a brickcast store"; naming the missing `--dims` would be better).
    AnyError,
    /// Not applicable (the option does not exist for render).
    Skip,
}

fn case(
    name: &'static str,
    files: Files,
    input: &'static str,
    args: Vec<&'static str>,
    want: Vec<&'static str>,
    names: Names,
) -> ConvertCase {
    ConvertCase {
        name,
        files,
        input,
        args,
        want,
        names,
        direct: Direct::Same,
    }
}

fn direct(mut k: ConvertCase, d: Direct) -> ConvertCase {
    k.direct = d;
    k
}

fn convert_cases() -> Vec<ConvertCase> {
    let raw1000 = noise(1000, 3);
    let nrrd_head = |encoding: &str| {
        format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 10 10 10\nencoding: {encoding}\n\n")
            .into_bytes()
    };
    let cat = |a: Vec<u8>, b: &[u8]| {
        let mut v = a;
        v.extend_from_slice(b);
        v
    };
    let gz = gzip_bytes(&noise(1000, 5));
    let gz_cut = gz[..gz.len() / 2].to_vec();
    let gz_short = gzip_bytes(&noise(500, 5));
    let raw = |name| vec![(name, noise(1000, 3))];
    vec![
        direct(
            case(
                "raw without --dims and --dtype",
                raw("v.raw"),
                "v.raw",
                vec![],
                vec!["--dims"],
                Names::Input,
            ),
            Direct::AnyError,
        ),
        case(
            "raw without --dtype",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,10"],
            vec!["--dtype"],
            Names::Input,
        ),
        direct(
            case(
                "raw without --dims",
                raw("v.raw"),
                "v.raw",
                vec!["--dtype", "u8"],
                vec!["--dims"],
                Names::Input,
            ),
            Direct::AnyError,
        ),
        case(
            "raw shorter than its dims",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,11", "--dtype", "u8"],
            vec!["1100", "1000"],
            Names::Input,
        ),
        case(
            "raw longer than its dims",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,9", "--dtype", "u8"],
            vec!["1000", "900"],
            Names::Input,
        ),
        case(
            "raw of the wrong voxel size",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,10", "--dtype", "u16"],
            vec!["2000", "1000"],
            Names::Input,
        ),
        case(
            "empty raw",
            vec![("v.raw", Vec::new())],
            "v.raw",
            vec!["--dims", "10,10,10", "--dtype", "u8"],
            vec!["1000"],
            Names::Input,
        ),
        case(
            "unknown --dtype",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,10", "--dtype", "u64"],
            vec!["--dtype", "u64"],
            Names::WantOnly,
        ),
        case(
            "--dims with two numbers",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10", "--dtype", "u8"],
            vec!["--dims", "10,10"],
            Names::WantOnly,
        ),
        case(
            "--dims with a word",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,x,10", "--dtype", "u8"],
            vec!["--dims", "`x`"],
            Names::WantOnly,
        ),
        case(
            "--dims with a zero",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "0,10,100", "--dtype", "u8"],
            vec!["--dims", "`0`"],
            Names::WantOnly,
        ),
        case(
            "--dims with another separator",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10x10x10", "--dtype", "u8"],
            vec!["--dims"],
            Names::WantOnly,
        ),
        case(
            "--dims that overflow",
            raw("v.raw"),
            "v.raw",
            vec![
                "--dims",
                "4294967296,4294967296,4294967296",
                "--dtype",
                "u8",
            ],
            vec![],
            Names::Input,
        ),
        case(
            "unknown --byte-order",
            raw("v.raw"),
            "v.raw",
            vec![
                "--dims",
                "10,10,10",
                "--dtype",
                "u8",
                "--byte-order",
                "middle",
            ],
            vec!["--byte-order", "middle"],
            Names::WantOnly,
        ),
        case(
            "zero --spacing",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,10", "--dtype", "u8", "--spacing", "1,0,1"],
            vec!["--spacing"],
            Names::WantOnly,
        ),
        case(
            "brick size out of range",
            raw("v.raw"),
            "v.raw",
            vec!["--dims", "10,10,10", "--dtype", "u8", "--brick", "3"],
            vec!["brick size 3"],
            Names::WantOnly,
        ),
        direct(
            case(
                "halo out of range",
                raw("v.raw"),
                "v.raw",
                vec!["--dims", "10,10,10", "--dtype", "u8", "--halo", "9"],
                vec!["halo 9"],
                Names::WantOnly,
            ),
            Direct::Skip,
        ),
        case(
            "NRRD with ascii encoding",
            vec![("a.nrrd", cat(nrrd_head("ascii"), &raw1000))],
            "a.nrrd",
            vec![],
            vec!["unsupported", "ascii"],
            Names::Input,
        ),
        case(
            "NRRD with bzip2 encoding",
            vec![("a.nrrd", cat(nrrd_head("bzip2"), &raw1000))],
            "a.nrrd",
            vec![],
            vec!["unsupported", "bzip2"],
            Names::Input,
        ),
        case(
            "NRRD with an unknown encoding",
            vec![("a.nrrd", cat(nrrd_head("wavelet"), &raw1000))],
            "a.nrrd",
            vec![],
            vec!["wavelet"],
            Names::Input,
        ),
        case(
            "gzip NRRD cut inside the stream",
            vec![("g.nrrd", cat(nrrd_head("gzip"), &gz_cut))],
            "g.nrrd",
            vec![],
            vec![],
            Names::Input,
        ),
        case(
            "gzip NRRD with too little data",
            vec![("g.nrrd", cat(nrrd_head("gzip"), &gz_short))],
            "g.nrrd",
            vec![],
            vec!["truncated", "1000", "500"],
            Names::Input,
        ),
        case(
            "raw NRRD with too little data",
            vec![("r.nrrd", cat(nrrd_head("raw"), &raw1000[..600]))],
            "r.nrrd",
            vec![],
            vec!["truncated", "1000", "600"],
            Names::Input,
        ),
        case(
            "NRRD without a magic line",
            vec![("x.nrrd", noise(400, 9))],
            "x.nrrd",
            vec![],
            vec![],
            Names::Input,
        ),
        case(
            "NIfTI of random bytes",
            vec![("bad.nii", noise(348, 11))],
            "bad.nii",
            vec![],
            vec!["NIfTI"],
            Names::Input,
        ),
        case(
            "NIfTI too short",
            vec![("short.nii", 348i32.to_le_bytes().to_vec())],
            "short.nii",
            vec![],
            vec!["too short"],
            Names::Input,
        ),
        case(
            "NIfTI with a bad magic",
            vec![("magic.nii", {
                let mut h = nifti_header([10, 10, 10], 2, 8, [1.0; 3]);
                h[344..348].copy_from_slice(b"xyz\0");
                h.extend(&raw1000);
                h
            })],
            "magic.nii",
            vec![],
            vec!["NIfTI"],
            Names::Input,
        ),
        case(
            "NIfTI with an unknown datatype",
            vec![("dt.nii", {
                let mut h = nifti_header([10, 10, 10], 9999, 8, [1.0; 3]);
                h.extend(&raw1000);
                h
            })],
            "dt.nii",
            vec![],
            vec!["datatype"],
            Names::Input,
        ),
        case(
            "NIfTI with too little data",
            vec![("td.nii", {
                let mut h = nifti_header([10, 10, 10], 2, 8, [1.0; 3]);
                h.extend(&raw1000[..700]);
                h
            })],
            "td.nii",
            vec![],
            vec!["truncated"],
            Names::Input,
        ),
        case(
            "MetaImage with a missing data file",
            vec![(
                "m.mhd",
                b"NDims = 3\nDimSize = 10 10 10\nElementType = MET_UCHAR\n\
                  ElementDataFile = missing.raw\n"
                    .to_vec(),
            )],
            "m.mhd",
            vec![],
            vec!["missing.raw"],
            Names::Input,
        ),
        case(
            "MetaImage with an unknown element type",
            vec![
                (
                    "t.mhd",
                    b"NDims = 3\nDimSize = 10 10 10\nElementType = MET_QUATERNION\n\
                      ElementDataFile = t.raw\n"
                        .to_vec(),
                ),
                ("t.raw", raw1000.clone()),
            ],
            "t.mhd",
            vec![],
            vec!["MET_QUATERNION"],
            Names::Input,
        ),
        case(
            "MetaImage whose data file is short",
            vec![
                (
                    "s.mhd",
                    b"NDims = 3\nDimSize = 10 10 11\nElementType = MET_UCHAR\n\
                      ElementDataFile = s.raw\n"
                        .to_vec(),
                ),
                ("s.raw", raw1000.clone()),
            ],
            "s.mhd",
            vec![],
            vec!["s.raw", "truncated"],
            Names::WantOnly,
        ),
        case(
            "MetaImage that is not key = value",
            vec![("n.mhd", b"this is not a header\n".to_vec())],
            "n.mhd",
            vec![],
            vec!["Key = Value"],
            Names::Input,
        ),
    ]
}

#[test]
fn malformed_convert_inputs_fail_cleanly_and_write_no_store() {
    let cases = convert_cases();
    let mut failures = Failures::default();
    for k in &cases {
        let c = Case::new();
        for (name, bytes) in &k.files {
            write(&c.input, name, bytes);
        }
        let input = s(&c.input.join(k.input));
        let mut args = strings(&["convert", &input, "-o", &s(&c.out("store.bcs"))]);
        args.extend(strings(&k.args));
        let mut want: Vec<&str> = k.want.clone();
        if k.names == Names::Input {
            want.push(&input);
        }
        failures.check(k.name, expect_clean_failure(&c, &args, &want));
        // Rendering the same input directly must fail the same way.
        let any_error = [input.as_str()];
        let want: &[&str] = match k.direct {
            Direct::Same => &want,
            Direct::AnyError => &any_error,
            Direct::Skip => continue,
        };
        let mut render = strings(&["render", &input, "-o", &s(&c.out("img.png"))]);
        render.extend(strings(&SMALL));
        render.extend(strings(&k.args));
        failures.check(
            &format!("{} (render directly)", k.name),
            expect_clean_failure(&c, &render, want),
        );
    }
    failures.finish(cases.len() * 2);
}

#[test]
fn malformed_convert_input_in_the_output_directory_leaves_no_partial_file() {
    // Output beside the input: the hidden temporary store must be gone after the failure.
    let c = Case::new();
    let input = write(&c.output, "v.raw", noise(1000, 3));
    let gz = write(&c.output, "g.nrrd", {
        let mut v =
            b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 10 10 10\nencoding: gzip\n\n".to_vec();
        let z = gzip_bytes(&noise(1000, 5));
        v.extend_from_slice(&z[..z.len() / 2]);
        v
    });
    let before = entries(&c.output);
    let mut failures = Failures::default();
    for (name, args) in [
        (
            "raw",
            strings(&[
                "convert",
                &s(&input),
                "-o",
                &s(&c.out("v.bcs")),
                "--dims",
                "10,10,11",
                "--dtype",
                "u8",
            ]),
        ),
        (
            "gzip",
            strings(&["convert", &s(&gz), "-o", &s(&c.out("g.bcs"))]),
        ),
    ] {
        let out = run(&args);
        failures.check(
            name,
            check_failure(&out, &[]).and_then(|_| {
                let after = entries(&c.output);
                if after == before {
                    Ok(())
                } else {
                    Err(format!("left {:?}\n{out}", after.difference(&before)))
                }
            }),
        );
    }
    failures.finish(2);
}

/// Transfer-function files that must be refused, and what the error must say.
fn bad_tf_files() -> Vec<(&'static str, &'static str, Vec<&'static str>)> {
    vec![
        ("opacity above 1", "0 0\n0.5 2\n", vec!["[0, 1]"]),
        ("negative position", "-0.5 0\n1 1\n", vec!["[0, 1]"]),
        ("unsorted", "0.5 0\n0.2 1\n", vec!["sorted"]),
        ("four numbers", "0 0 0 0\n", vec!["line 1", "4 numbers"]),
        ("six numbers", "0 0\n1 1 0.5 0.2 0.1 0.9\n", vec!["line 2"]),
        ("a word", "abc 1\n", vec!["line 1", "abc"]),
        (
            "range with one number",
            "range 5\n0 0\n1 1\n",
            vec!["range"],
        ),
        ("inverted range", "range 5 1\n0 0\n1 1\n", vec!["range"]),
        ("only a comment", "# nothing here\n", vec!["control point"]),
        ("empty", "", vec!["control point"]),
        ("colour above 1", "0 0 0 0 0\n1 1 1 2 1\n", vec!["[0, 1]"]),
    ]
}

#[test]
fn bad_render_options_fail_cleanly_and_write_nothing() {
    let setup = Case::new();
    let store = setup.input.join("s.bcs");
    generate(&store, [24, 20, 16], 8);
    let option_cases: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        ("zero width", vec!["--size", "0x10"], vec!["--size", "0x10"]),
        ("zero height", vec!["--size", "10x0"], vec!["--size"]),
        (
            "size without x",
            vec!["--size", "10"],
            vec!["--size", "WxH"],
        ),
        (
            "size with a word",
            vec!["--size", "tenxten"],
            vec!["--size"],
        ),
        (
            "huge size",
            vec!["--size", "100000x100000"],
            vec!["image size"],
        ),
        ("zero view", vec!["--view", "0,0,0"], vec!["view"]),
        ("view of two numbers", vec!["--view", "1,0"], vec!["--view"]),
        ("NaN view", vec!["--view", "nan,0,1"], vec!["--view"]),
        ("zero up", vec!["--up", "0,0,0"], vec!["up"]),
        (
            "unknown map",
            vec!["--tf", "nosuchmap"],
            vec!["--tf", "nosuchmap"],
        ),
        (
            "inverted tf range",
            vec!["--tf-range", "5,1"],
            vec!["--tf-range", "5,1"],
        ),
        (
            "empty tf range",
            vec!["--tf-range", "3,3"],
            vec!["--tf-range"],
        ),
        (
            "tf range of one number",
            vec!["--tf-range", "3"],
            vec!["--tf-range"],
        ),
        (
            "wide perspective",
            vec!["--perspective", "200"],
            vec!["perspective", "200"],
        ),
        (
            "zero perspective",
            vec!["--perspective", "0"],
            vec!["perspective"],
        ),
        (
            "negative perspective (attached)",
            vec!["--perspective=-5"],
            vec!["perspective", "-5"],
        ),
        (
            "negative step (attached)",
            vec!["--step=-1"],
            vec!["step", "-1"],
        ),
        ("zero step", vec!["--step", "0"], vec!["step"]),
        ("NaN step", vec!["--step", "NaN"], vec!["step"]),
        (
            "unknown mode",
            vec!["--mode", "teleport"],
            vec!["--mode", "teleport"],
        ),
        (
            "unknown prefetch order",
            vec!["--prefetch", "sideways"],
            vec!["--prefetch", "sideways"],
        ),
        (
            "memory word",
            vec!["--memory", "lots"],
            vec!["--memory", "lots"],
        ),
        ("zero memory", vec!["--memory", "0"], vec!["--memory"]),
        ("zero groups", vec!["--group", "0"], vec!["--group"]),
        ("zero readers", vec!["--readers", "0"], vec!["--readers"]),
        (
            "directory as tf",
            vec!["--tf", "/"],
            vec!["transfer function"],
        ),
    ];
    let tf_cases = bad_tf_files();
    let mut failures = Failures::default();
    for (name, opts, want) in &option_cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    for (name, text, want) in &tf_cases {
        let c = Case::new();
        let tf = s(&write(&c.input, "map.tf", text));
        let mut want_all = vec![tf.as_str()];
        want_all.extend(want.iter().copied());
        failures.check(
            &format!("tf file: {name}"),
            expect_clean_failure(
                &c,
                &render_all_outputs(&c, &store, &["--tf", &tf]),
                &want_all,
            ),
        );
    }
    failures.finish(option_cases.len() + tf_cases.len());
}

#[test]
fn negative_numbers_as_separate_arguments_fail_cleanly() {
    let setup = Case::new();
    let store = setup.input.join("s.bcs");
    generate(&store, [16, 16, 16], 8);
    let mut failures = Failures::default();
    let cases: [(&str, Vec<&str>, Vec<&str>); 2] = [
        ("--step -1", vec!["--step", "-1"], vec!["step", "-1"]),
        (
            "--perspective -5",
            vec!["--perspective", "-5"],
            vec!["perspective", "-5"],
        ),
    ];
    for (name, opts, want) in &cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    failures.finish(cases.len());
}

#[test]
fn failing_secondary_outputs_leave_no_png() {
    let c = Case::new();
    let store = c.input.join("s.bcs");
    generate(&store, [16, 16, 16], 8);
    let missing = c.output.join("no-such-dir");
    let mut failures = Failures::default();
    for (name, opt, file) in [
        ("--out-npy", "--out-npy", "img.npy"),
        ("--stats-json", "--stats-json", "stats.json"),
    ] {
        let target = s(&missing.join(file));
        let mut args = strings(&["render", &s(&store), "-o", &s(&c.out("img.png"))]);
        args.extend(strings(&SMALL));
        args.extend(strings(&[opt, &target]));
        failures.check(
            name,
            expect_clean_failure(&c, &args, &[&target, "os error 2"]),
        );
    }
    failures.finish(2);
}

/// Finished outputs are ordinary files others may read (the temporary files they are renamed
/// from are created 0600).
#[cfg(unix)]
#[test]
fn outputs_honour_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let c = Case::new();
    let store = c.out("s.bcs");
    let png = c.out("img.png");
    let npy = c.out("img.npy");
    let script = format!(
        "umask 022 && '{b}' generate -o '{st}' --dims 16,16,16 --brick 8 && \
         '{b}' render '{st}' -o '{png}' --size 8x8 --out-npy '{npy}'",
        b = bin(),
        st = s(&store),
        png = s(&png),
        npy = s(&npy)
    );
    let out = std::process::Command::new("sh")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for p in [&store, &png, &npy] {
        let mode = std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode,
            0o644,
            "{}: mode {mode:o} under umask 022",
            p.display()
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Working paths
// ---------------------------------------------------------------------------------------------

fn json_f64(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key)
        .and_then(|x| x.as_f64())
        .unwrap_or_else(|| panic!("`{key}` missing or not a number in {v:#}"))
}

fn json_u64(v: &serde_json::Value, key: &str) -> u64 {
    v.get(key)
        .and_then(|x| x.as_u64())
        .unwrap_or_else(|| panic!("`{key}` missing or not an unsigned integer in {v:#}"))
}

/// The PNG encodes the float image of the .npy as docs/rendering.md § Output says.
fn check_png_matches_npy(png: &Png, npy: &Npy) {
    let (w, h) = (png.width as usize, png.height as usize);
    let q = |v: f32| (255.0 * v.clamp(0.0, 1.0) as f64).round() as i32;
    match png.color {
        png::ColorType::Grayscale => {
            assert_eq!(npy.shape, vec![h, w], "npy shape of a grey image");
            for (i, (&p, &v)) in png.pixels.iter().zip(&npy.data).enumerate() {
                assert!(
                    v.is_finite() && (0.0..=1.0 + 1e-6).contains(&v),
                    "npy[{i}] = {v}"
                );
                assert_eq!(p as i32, q(v), "pixel {i}: PNG {p}, float {v}");
            }
        }
        png::ColorType::Rgba => {
            assert_eq!(npy.shape, vec![h, w, 4], "npy shape of a colour image");
            for (i, (p, v)) in png
                .pixels
                .chunks_exact(4)
                .zip(npy.data.chunks_exact(4))
                .enumerate()
            {
                let a = v[3];
                assert!(v.iter().all(|x| x.is_finite()), "npy pixel {i} = {v:?}");
                assert_eq!(p[3] as i32, q(a), "pixel {i} alpha: PNG {p:?}, float {v:?}");
                for ch in 0..3 {
                    let want = if a > 0.0 { q(v[ch] / a) } else { 0 };
                    assert!(
                        (p[ch] as i32 - want).abs() <= 1,
                        "pixel {i} channel {ch}: PNG {p:?}, float {v:?}"
                    );
                }
            }
        }
        c => panic!("unexpected PNG colour type {c:?}"),
    }
    assert_eq!(png.pixels.len(), w * h * png.color.samples());
}

#[test]
fn generate_info_and_render_a_small_store() {
    let c = Case::new();
    let store = c.out("phantom.bcs");
    let dims = [40u64, 33, 20];
    let brick = 8u64;
    generate(&store, dims, brick as u32);
    let file_size = std::fs::metadata(&store).unwrap().len();
    let grid = dims.map(|d| d.div_ceil(brick));
    let bricks = grid.iter().product::<u64>();

    let text = run_ok(&["info", &s(&store)]);
    for want in [
        "40 x 33 x 20".to_string(),
        format!("{} x {} x {}", grid[0], grid[1], grid[2]),
        format!("bricks         {bricks}"),
        "voxel type     u8".to_string(),
        format!("file size      {file_size} bytes"),
    ] {
        assert!(text.stdout.contains(&want), "info lacks {want:?}\n{text}");
    }

    let j = info_json(&store);
    assert_eq!(j["dims"], serde_json::json!(dims), "{j:#}");
    assert_eq!(j["brick_grid"], serde_json::json!(grid), "{j:#}");
    assert_eq!(json_u64(&j, "brick_count"), bricks, "{j:#}");
    assert_eq!(json_u64(&j, "brick_size"), brick, "{j:#}");
    assert_eq!(j["voxel_type"], "u8", "{j:#}");
    assert_eq!(json_u64(&j, "format_version"), 2, "{j:#}");
    assert_eq!(json_u64(&j, "file_size"), file_size, "{j:#}");
    assert_eq!(
        json_u64(&j, "data_offset") + json_u64(&j, "data_bytes"),
        file_size,
        "{j:#}"
    );
    let frac = json_f64(&j, "constant_fraction");
    assert!((0.0..=1.0).contains(&frac), "constant_fraction {frac}");
    let constant = json_u64(&j, "constant_bricks");
    assert!(constant <= bricks);
    assert!(
        (frac - constant as f64 / bricks as f64).abs() < 1e-12,
        "{j:#}"
    );
    assert!(
        json_f64(&j, "value_min") <= json_f64(&j, "value_max"),
        "{j:#}"
    );

    let (png_path, npy_path, stats_path) = (c.out("a.png"), c.out("a.npy"), c.out("s.json"));
    let (w, h) = (48u32, 36u32);
    let out = run_ok(&[
        "render",
        &s(&store),
        "-o",
        &s(&png_path),
        "--size",
        &format!("{w}x{h}"),
        "--view",
        "1,0.5,-0.7",
        "--stats",
        "--stats-json",
        &s(&stats_path),
        "--out-npy",
        &s(&npy_path),
    ]);
    for row in [
        "load time",
        "render time",
        "total time",
        "samples",
        "bricks read",
    ] {
        assert!(
            out.stdout.contains(row),
            "--stats table lacks {row:?}\n{out}"
        );
    }
    let png = read_png(&png_path);
    assert_eq!((png.width, png.height), (w, h));
    assert_eq!(
        png.color,
        png::ColorType::Grayscale,
        "the linear map gives grey"
    );
    assert!(png.pixels.iter().any(|&p| p > 0), "the image is all black");
    assert!(png.pixels.contains(&0), "the background should be black");
    let npy = read_npy(&npy_path);
    check_png_matches_npy(&png, &npy);

    let text = std::fs::read_to_string(&stats_path).unwrap();
    let st: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(st.is_object(), "stats JSON is an object: {text}");
    assert!(
        st.as_object()
            .unwrap()
            .values()
            .all(|v| !v.is_object() && !v.is_array()),
        "stats JSON is flat: {text}"
    );
    let (total, load, render) = (
        json_f64(&st, "total_s"),
        json_f64(&st, "load_s"),
        json_f64(&st, "render_s"),
    );
    assert!(total > 0.0 && render > 0.0, "{text}");
    assert!(
        load + render <= total * 1.001 + 1e-6,
        "load + render > total: {text}"
    );
    assert!(total < 30.0, "{text}");
    let samples = json_u64(&st, "samples");
    assert!(samples > 0, "{text}");
    // At most about one sample per voxel-length step along each ray through the box.
    let diag = ((40f64 * 40.0 + 33.0 * 33.0 + 20.0 * 20.0).sqrt()).ceil() as u64 + 2;
    assert!(samples <= (w * h) as u64 * diag, "{text}");
    let bricks_read = json_u64(&st, "bricks_read");
    assert!(bricks_read > 0 && bricks_read <= bricks, "{text}");
    let bytes_read = json_u64(&st, "bytes_read");
    assert!(
        bytes_read > 0 && bytes_read <= json_u64(&j, "data_bytes"),
        "{text}"
    );
    if let Some(r) = st.get("rays").and_then(|v| v.as_u64()) {
        assert_eq!(r, (w * h) as u64, "{text}");
    }
    if let (Some(sw), Some(sh)) = (st.get("width"), st.get("height")) {
        assert_eq!((sw.as_u64(), sh.as_u64()), (Some(w as u64), Some(h as u64)));
    }
    // Nothing else was written beside the requested outputs (no temporary files).
    let names: Vec<String> = entries(&c.output).into_iter().collect();
    assert_eq!(
        names,
        ["a.npy", "a.png", "phantom.bcs", "s.json"],
        "outputs"
    );
}

#[test]
fn colour_maps_give_rgba_and_mip_gives_grey() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [24, 20, 16], 8);
    let tf = write(
        &c.output,
        "warm.tf",
        "range 0 255\n0 0 0 0 0\n0.5 0.5 1 0.5 0\n1 1 1 1 0.5\n",
    );
    let grey_tf = write(&c.output, "grey.tf", "0 0 0\n1 1 1\n");
    for (name, opts, colour) in [
        ("viridis", vec!["--tf", "viridis"], png::ColorType::Rgba),
        (
            "hot",
            vec!["--tf", "hot", "--perspective", "40"],
            png::ColorType::Rgba,
        ),
        (
            "rgb file",
            vec!["--tf", tf.to_str().unwrap()],
            png::ColorType::Rgba,
        ),
        (
            "grey file",
            vec!["--tf", grey_tf.to_str().unwrap()],
            png::ColorType::Grayscale,
        ),
        ("grey map", vec!["--tf", "grey"], png::ColorType::Grayscale),
        (
            "mip",
            vec!["--compositing", "mip", "--tf", "viridis"],
            png::ColorType::Grayscale,
        ),
    ] {
        let png_path = c.out(&format!("{name}.png"));
        let npy_path = c.out(&format!("{name}.npy"));
        let mut args = strings(&[
            "render",
            &s(&store),
            "-o",
            &s(&png_path),
            "--size",
            "20x16",
            "--view",
            "1,1,1",
            "--out-npy",
            &s(&npy_path),
        ]);
        args.extend(strings(&opts));
        run_ok(&args);
        let png = read_png(&png_path);
        assert_eq!((png.width, png.height), (20, 16), "{name}");
        assert_eq!(png.color, colour, "{name}");
        check_png_matches_npy(&png, &read_npy(&npy_path));
    }
}

/// Writes `vol` in every input format into `dir`; returns (label, path, extra args).
fn write_all_formats(dir: &Path, vol: &Volume) -> Vec<(&'static str, PathBuf, Vec<String>)> {
    let raw_args = |order: &str| {
        strings(&[
            "--dims",
            &vol.dims_arg(),
            "--dtype",
            "u16",
            "--spacing",
            &vol.spacing_arg(),
            "--byte-order",
            order,
        ])
    };
    vec![
        (
            "raw little",
            write(dir, "vol_le.raw", vol.bytes_le()),
            raw_args("little"),
        ),
        (
            "raw big",
            write(dir, "vol_be.raw", vol.bytes_be()),
            raw_args("big"),
        ),
        (
            "nrrd raw",
            write(dir, "vol.nrrd", vol.nrrd(Encoding::Raw, Endian::Little)),
            vec![],
        ),
        (
            "nrrd gzip big",
            write(dir, "volgz.nrrd", vol.nrrd(Encoding::Gzip, Endian::Big)),
            vec![],
        ),
        (
            "nhdr",
            write(dir, "vol.nhdr", vol.nhdr("vol_le.raw")),
            vec![],
        ),
        (
            "mhd",
            write(dir, "vol.mhd", vol.metaimage(Some("vol_le.raw"))),
            vec![],
        ),
        ("mha", write(dir, "vol.mha", vol.metaimage(None)), vec![]),
        ("nifti", write(dir, "vol.nii", vol.nifti()), vec![]),
        (
            "nifti gzip",
            write(dir, "volgz.nii.gz", gzip_bytes(&vol.nifti())),
            vec![],
        ),
    ]
}

fn convert_to(input: &Path, output: &Path, extra: &[String]) {
    let mut args = strings(&["convert", &s(input), "-o", &s(output), "--brick", "8"]);
    args.extend_from_slice(extra);
    let out = run_ok(&args);
    assert!(output.is_file(), "convert wrote no store\n{out}");
}

fn render_to(input: &Path, output: &Path, extra: &[&str]) -> Vec<u8> {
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

#[test]
fn raw_in_either_byte_order_gives_the_same_store_and_image() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.0, 1.0, 1.0]);
    let formats = write_all_formats(&c.input, &vol);
    let mut images = Vec::new();
    let mut stores = Vec::new();
    for (label, path, extra) in formats.iter().filter(|f| f.0.starts_with("raw")) {
        let store = c.out(&format!("{}.bcs", label.replace(' ', "_")));
        convert_to(path, &store, extra);
        let j = info_json(&store);
        assert_eq!(j["voxel_type"], "u16", "{label}: {j:#}");
        let max = vol.max();
        assert_eq!(json_f64(&j, "value_max"), max, "{label}: {j:#}");
        stores.push(std::fs::read(&store).unwrap());
        images.push(render_to(
            &store,
            &c.out(&format!("{}.png", label.replace(' ', "_"))),
            &[],
        ));
    }
    assert_eq!(images.len(), 2);
    assert!(
        images[0] == images[1],
        "little- and big-endian raw render differently"
    );
    assert!(
        stores[0] == stores[1],
        "little- and big-endian raw give different stores"
    );
}

#[test]
fn every_input_format_gives_the_same_store_and_image() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let formats = write_all_formats(&c.input, &vol);
    let mut reference: Option<(&str, serde_json::Value, Vec<u8>)> = None;
    for (label, path, extra) in &formats {
        let store = c.out(&format!("{}.bcs", label.replace(' ', "_")));
        convert_to(path, &store, extra);
        let mut j = info_json(&store);
        j.as_object_mut().unwrap().remove("path");
        assert_eq!(j["dims"], serde_json::json!(vol.dims), "{label}: {j:#}");
        assert_eq!(
            j["spacing"],
            serde_json::json!(vol.spacing),
            "{label}: {j:#}"
        );
        assert_eq!(j["voxel_type"], "u16", "{label}: {j:#}");
        let png = render_to(
            &store,
            &c.out(&format!("{}.png", label.replace(' ', "_"))),
            &[],
        );
        match &reference {
            None => reference = Some((label, j, png)),
            Some((ref_label, ref_j, ref_png)) => {
                assert_eq!(&j, ref_j, "info --json of {label} vs {ref_label}");
                assert!(
                    png == *ref_png,
                    "{label} renders differently from {ref_label}"
                );
            }
        }
    }
}

#[test]
fn rendering_a_volume_file_equals_rendering_its_converted_store() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let formats = write_all_formats(&c.input, &vol);
    for (label, path, extra) in formats
        .iter()
        .filter(|f| ["raw little", "raw big", "nrrd gzip big", "mhd"].contains(&f.0))
    {
        let tag = label.replace(' ', "_");
        let store = c.out(&format!("{tag}.bcs"));
        convert_to(path, &store, extra);
        let from_store = render_to(&store, &c.out(&format!("{tag}_store.png")), &[]);
        let mut direct_args: Vec<&str> = vec!["--brick", "8"];
        direct_args.extend(extra.iter().map(String::as_str));
        let direct = render_to(path, &c.out(&format!("{tag}_direct.png")), &direct_args);
        assert!(
            direct == from_store,
            "{label}: rendering the file directly differs from rendering its store"
        );
    }
    // The input directory holds only what the test wrote: rendering wrote no store beside it.
    let names: Vec<String> = entries(&c.input).into_iter().collect();
    assert_eq!(
        names,
        [
            "vol.mha",
            "vol.mhd",
            "vol.nhdr",
            "vol.nii",
            "vol.nrrd",
            "vol_be.raw",
            "vol_le.raw",
            "volgz.nii.gz",
            "volgz.nrrd"
        ]
    );
}

#[test]
fn thread_count_and_mode_do_not_change_the_outputs() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [36, 30, 28], 8);
    for (name, opts) in [
        ("ortho grey", vec!["--view", "1,0.3,-0.8"]),
        (
            "perspective colour",
            vec![
                "--view",
                "-1,1,0.5",
                "--perspective",
                "35",
                "--tf",
                "viridis",
                "--step",
                "0.7",
            ],
        ),
        ("mip", vec!["--compositing", "mip", "--view", "0,1,1"]),
    ] {
        let mut outputs = Vec::new();
        for (mode, threads) in MODES
            .iter()
            .flat_map(|m| [(m, "1"), (m, "2")])
            .filter(|(m, t)| *t == "2" || m[1] == "conventional" || m[1] == "data")
        {
            let png = c.out("t.png");
            let npy = c.out("t.npy");
            let mut args = strings(&[
                "render",
                &s(&store),
                "-o",
                &s(&png),
                "--size",
                "40x30",
                "--threads",
                threads,
                "--out-npy",
                &s(&npy),
            ]);
            args.extend(strings(&opts));
            args.extend(strings(mode));
            run_ok(&args);
            let label = format!("--threads {threads} {}", mode.join(" "));
            outputs.push((
                label,
                std::fs::read(&png).unwrap(),
                std::fs::read(&npy).unwrap(),
            ));
        }
        let (first, png0, npy0) = &outputs[0];
        for (label, png, npy) in &outputs[1..] {
            assert!(
                png == png0,
                "{name}: PNG of `{label}` differs from `{first}`"
            );
            assert!(
                npy == npy0,
                "{name}: .npy of `{label}` differs from `{first}`"
            );
        }
    }
}

#[test]
fn demo_writes_the_image_it_names() {
    let c = Case::new();
    let dir = c.output.join("demo");
    let out = run_ok(&["demo", "--size", "32", "--dir", &s(&dir)]);
    let line = out
        .stdout
        .lines()
        .find(|l| l.starts_with("image: "))
        .unwrap_or_else(|| panic!("demo does not say where the image went\n{out}"));
    let image = PathBuf::from(line.trim_start_matches("image: ").trim());
    assert!(
        image.starts_with(&dir),
        "image {} outside --dir\n{out}",
        image.display()
    );
    let png = read_png(&image);
    assert_eq!(
        (png.width, png.height),
        (512, 512),
        "the demo renders 512x512"
    );
    assert!(png.pixels.iter().any(|&p| p > 0), "the demo image is blank");
    let hidden: Vec<String> = entries(&dir)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "demo left temporary files: {hidden:?}");
    let bad = run(&["demo", "--size", "2", "--dir", &s(&c.output.join("demo2"))]);
    check_failure(&bad, &["--size"]).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn shared_headmr_from_metaimage_and_raw_render_identically() {
    let Some(data) = shared_files_or_skip(
        "shared_headmr_from_metaimage_and_raw_render_identically",
        &[
            "formats/HeadMRVolume.mhd",
            "formats/HeadMRVolume.raw",
            "raw/headmr_48x62x42_uint8.raw",
        ],
    ) else {
        return;
    };
    let mhd = data.join("formats/HeadMRVolume.mhd");
    let raw = data.join("raw/headmr_48x62x42_uint8.raw");
    let c = Case::new();
    let (a, b) = (c.out("mhd.bcs"), c.out("raw.bcs"));
    convert_to(&mhd, &a, &[]);
    convert_to(
        &raw,
        &b,
        &strings(&["--dims", "48,62,42", "--dtype", "u8", "--spacing", "4,4,4"]),
    );
    let (mut ja, mut jb) = (info_json(&a), info_json(&b));
    ja.as_object_mut().unwrap().remove("path");
    jb.as_object_mut().unwrap().remove("path");
    assert_eq!(ja, jb, "info --json of the MetaImage and raw conversions");
    assert_eq!(ja["dims"], serde_json::json!([48, 62, 42]));
    assert_eq!(ja["spacing"], serde_json::json!([4.0, 4.0, 4.0]));
    let pa = render_to(&a, &c.out("mhd.png"), &[]);
    let pb = render_to(&b, &c.out("raw.png"), &[]);
    assert!(
        pa == pb,
        "HeadMR from MetaImage and from raw render differently"
    );
    let png = read_png(&c.out("mhd.png"));
    assert!(
        png.pixels.iter().any(|&p| p > 0),
        "the HeadMR image is blank"
    );
}

#[test]
fn piped_stderr_carries_no_progress_bar() {
    let c = Case::new();
    let vol = Volume::blob([48, 40, 64], [1.0; 3]);
    let raw = write(&c.input, "big.raw", vol.bytes_le());
    let runs = [
        strings(&[
            "convert",
            &s(&raw),
            "-o",
            &s(&c.out("big.bcs")),
            "--dims",
            &vol.dims_arg(),
            "--dtype",
            "u16",
            "--brick",
            "8",
        ]),
        strings(&[
            "generate",
            "-o",
            &s(&c.out("gen.bcs")),
            "--dims",
            "32,32,64",
            "--brick",
            "8",
        ]),
        strings(&[
            "render",
            &s(&c.out("gen.bcs")),
            "-o",
            &s(&c.out("gen.png")),
            "--size",
            "16x16",
            "--stats",
        ]),
    ];
    for args in &runs {
        let out = run_ok(args);
        for (what, bad) in [("carriage return", '\r'), ("ANSI escape", '\x1b')] {
            assert!(
                !out.stderr.contains(bad) && !out.stdout.contains(bad),
                "{what} in the output of a piped run\n{out}"
            );
        }
    }
    // What convert does say on stderr: one summary line naming the input and the bound.
    let convert = run_ok(&runs[0]);
    let lines: Vec<&str> = convert.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "convert's stderr\n{convert}");
    assert!(
        lines[0].starts_with("converting ") && lines[0].contains("memory bound"),
        "convert's stderr\n{convert}"
    );
}

/// `--shading` on a store with a halo of 1 fails with one line naming the store and saying how
/// to re-convert it, in every mode, and writes nothing; bad shading options fail cleanly too.
#[test]
fn shading_on_a_halo_one_store_fails_with_one_clear_line() {
    let setup = Case::new();
    let store = setup.input.join("halo1.bcs");
    generate(&store, [24, 20, 16], 8);
    let halo1 = s(&store);
    let mut failures = Failures::default();
    let cases: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        (
            "halo 1, data mode",
            vec!["--shading"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "halo 1, conventional mode",
            vec!["--shading", "--mode", "conventional"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "halo 1, program mode",
            vec!["--shading", "--mode", "program"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "params without --shading",
            vec!["--shading-params", "0.3,0.7,0.3,32"],
            vec!["--shading"],
        ),
    ];
    for (name, opts, want) in &cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    // A store with halo 2: MIP and bad coefficients are refused too.
    let volume = setup.input.join("v.raw");
    let vol = Volume::blob([20, 17, 12], [1.0, 1.0, 1.0]);
    write(&setup.input, "v.raw", vol.bytes_le());
    let halo2 = setup.output.join("halo2.bcs");
    let raw = strings(&["--dims", &vol.dims_arg(), "--dtype", "u16", "--halo", "2"]);
    convert_to(&volume, &halo2, &raw);
    let bad: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        (
            "MIP",
            vec!["--shading", "--compositing", "mip"],
            vec!["shading", "MIP"],
        ),
        (
            "three coefficients",
            vec!["--shading", "--shading-params", "0.3,0.7,0.3"],
            vec!["--shading-params"],
        ),
        (
            "negative coefficient",
            vec!["--shading", "--shading-params=-0.3,0.7,0.3,32"],
            vec!["--shading-params", "non-negative"],
        ),
        (
            "zero shininess",
            vec!["--shading", "--shading-params", "0.3,0.7,0.3,0"],
            vec!["--shading-params", "shininess"],
        ),
    ];
    for (name, opts, want) in &bad {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &halo2, opts), want),
        );
    }
    failures.finish(cases.len() + bad.len());
}

/// Shaded renders work from a halo-2 store and from a volume file bricked in memory (which gets
/// a halo of 2 by itself), give the same image both ways and in every mode, and differ from the
/// unshaded image.
#[test]
fn shaded_render_from_a_halo_two_store_and_from_a_volume_file() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let raw_path = write(&c.input, "v.raw", vol.bytes_le());
    let raw = strings(&[
        "--dims",
        &vol.dims_arg(),
        "--dtype",
        "u16",
        "--spacing",
        &vol.spacing_arg(),
    ]);
    let store = c.out("v.bcs");
    let mut conv = raw.clone();
    conv.extend(strings(&["--halo", "2"]));
    convert_to(&raw_path, &store, &conv);
    let shaded = render_to(&store, &c.out("shaded.png"), &["--shading"]);
    for mode in ["conventional", "program"] {
        let other = render_to(
            &store,
            &c.out(&format!("shaded_{mode}.png")),
            &["--shading", "--mode", mode, "--threads", "1"],
        );
        assert!(other == shaded, "--mode {mode} changed the shaded image");
    }
    let mut direct_args: Vec<&str> = vec!["--shading", "--brick", "8"];
    direct_args.extend(raw.iter().map(String::as_str));
    let direct = render_to(&raw_path, &c.out("direct.png"), &direct_args);
    assert!(
        direct == shaded,
        "shading a volume file directly differs from shading its halo-2 store"
    );
    let plain = render_to(&store, &c.out("plain.png"), &[]);
    assert!(plain != shaded, "--shading changed nothing");
    let custom = render_to(
        &store,
        &c.out("custom.png"),
        &["--shading", "--shading-params", "0.5,0.5,0,1"],
    );
    assert!(custom != shaded, "--shading-params changed nothing");
}

/// `--no-occlusion` and `--no-skip` change no byte of the outputs; the stats report occluded
/// bricks (none when occlusion skipping is off, none needed after all when on) and `--no-skip`
/// turns off both kinds of skipping.
#[test]
fn occlusion_switches_do_not_change_the_outputs_and_are_reported() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [40, 36, 44], 8);
    let tf = c.out("opaque.tf");
    std::fs::write(&tf, "0 0 0\n0.2 0 0.4\n0.3 1 1\n1 1 1\n").unwrap();
    let mut outputs = Vec::new();
    for (label, extra) in [
        ("default", vec![]),
        ("--no-occlusion", vec!["--no-occlusion"]),
        ("--no-skip", vec!["--no-skip"]),
    ] {
        for mode in ["data", "program"] {
            let (png, npy, json) = (c.out("o.png"), c.out("o.npy"), c.out("o.json"));
            let mut args = strings(&[
                "render",
                &s(&store),
                "-o",
                &s(&png),
                "--size",
                "40x32",
                "--view",
                "0.3,-0.2,1",
                "--tf",
                &s(&tf),
                "--mode",
                mode,
                "--memory",
                "64KiB",
                "--io-throttle",
                "20MB",
                "--readers",
                "1",
                "--stats",
                "--stats-json",
                &s(&json),
                "--out-npy",
                &s(&npy),
            ]);
            args.extend(strings(&extra));
            let out = run_ok(&args);
            assert!(out.stdout.contains("bricks occluded"), "{out}");
            let st: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
            assert_eq!(
                json_u64(&st, "occlusion_misses"),
                0,
                "{label} {mode}: {st:#}"
            );
            assert!(
                json_f64(&st, "reach_s") <= json_f64(&st, "total_s"),
                "reach_s above total_s: {st:#}"
            );
            if label != "default" {
                assert_eq!(
                    json_u64(&st, "bricks_occluded"),
                    0,
                    "{label} {mode}: {st:#}"
                );
            }
            if label == "--no-skip" {
                assert_eq!(json_u64(&st, "bricks_skipped"), 0, "{label} {mode}: {st:#}");
            }
            outputs.push((
                format!("{label} --mode {mode}"),
                std::fs::read(&png).unwrap(),
                std::fs::read(&npy).unwrap(),
            ));
        }
    }
    let (first, png0, npy0) = &outputs[0];
    for (label, png, npy) in &outputs[1..] {
        assert!(png == png0, "PNG of `{label}` differs from `{first}`");
        assert!(npy == npy0, ".npy of `{label}` differs from `{first}`");
    }
}

/// `--kernel` picks the kernel, the stats name the one that ran, every kernel this CPU runs
/// writes the same bytes, and an unknown kernel is a one-line error.
#[test]
fn kernels_write_identical_images_and_are_reported() {
    let c = Case::new();
    let store = c.out("k.bcs");
    generate(&store, [37, 30, 26], 8);
    let mut outputs = Vec::new();
    for kernel in ["scalar", "avx2", "avx512", "auto"] {
        let (png, npy, json) = (c.out("k.png"), c.out("k.npy"), c.out("k.json"));
        let args = strings(&[
            "render",
            &s(&store),
            "-o",
            &s(&png),
            "--size",
            "48x40",
            "--view",
            "0.4,-0.3,1",
            "--kernel",
            kernel,
            "--stats-json",
            &s(&json),
            "--out-npy",
            &s(&npy),
        ]);
        let out = run(&args);
        if !out.status.success() {
            // Only a kernel this CPU lacks may fail, and only with one clear line.
            assert!(
                out.stderr.contains("does not support") && out.stderr.lines().count() == 1,
                "--kernel {kernel}: {out}"
            );
            continue;
        }
        let st: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let ran = st["kernel"].as_str().unwrap_or("").to_string();
        if kernel != "auto" {
            assert_eq!(ran, kernel, "--kernel {kernel}: stats say {st:#}");
        } else {
            assert!(
                ["scalar", "avx2", "avx512"].contains(&ran.as_str()),
                "{st:#}"
            );
        }
        outputs.push((
            kernel,
            std::fs::read(&png).unwrap(),
            std::fs::read(&npy).unwrap(),
        ));
    }
    assert!(outputs.len() >= 2, "neither scalar nor auto ran");
    let (first, png0, npy0) = &outputs[0];
    for (k, png, npy) in &outputs[1..] {
        assert!(
            png == png0 && npy == npy0,
            "--kernel {k} differs from --kernel {first}"
        );
    }
    let bad = run(&strings(&[
        "render",
        &s(&store),
        "-o",
        &s(&c.out("x.png")),
        "--kernel",
        "neon",
    ]));
    assert!(!bad.status.success());
    assert!(
        bad.stderr.contains("--kernel") && bad.stderr.lines().count() == 1,
        "{bad}"
    );
    assert!(!c.out("x.png").exists(), "a failed render left an image");
}
