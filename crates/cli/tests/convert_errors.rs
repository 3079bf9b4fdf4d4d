//! End-to-end tests of `brickcast convert` on malformed inputs of every format and bad convert
//! options: the error contract (one `brickcast: error:` line naming the file and the problem, a
//! non-zero exit, no panic, no output or hidden temporary file left behind), and rendering the same
//! input directly fails the same way.

mod common;

use common::*;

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
            // ascii and bzip2 are read now: binary bytes are neither.
            "NRRD with ascii encoding of binary bytes",
            vec![("a.nrrd", cat(nrrd_head("ascii"), &raw1000))],
            "a.nrrd",
            vec![],
            vec!["ascii value 0", "not a number"],
            Names::Input,
        ),
        case(
            "NRRD with bzip2 encoding of raw bytes",
            vec![("a.nrrd", cat(nrrd_head("bzip2"), &raw1000))],
            "a.nrrd",
            vec![],
            vec!["corrupt", "bzip2"],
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
