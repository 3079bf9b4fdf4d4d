//! End-to-end tests of the `brickcast` binary on stores that are broken or are not stores at all
//! (every way a store file can be broken, missing paths and directories, a flipped byte in brick
//! data): `info` and `render` must keep the error contract (one `brickcast: error:` line naming the
//! file and the problem, a non-zero exit, no panic, no output or hidden temporary file left
//! behind).

mod common;

use std::path::{Path, PathBuf};

use common::*;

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
            edit(|b| put_u32(b, 8, 4)),
            vec!["version 4", "not supported"],
        ),
        (
            // Version 3 is a store of several channels: one channel is refused.
            "version 3 with one channel",
            edit(|b| {
                put_u32(b, 8, 3);
                put_u32(b, 160, 1);
                reseal_header(b);
            }),
            vec!["channel count 1"],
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
