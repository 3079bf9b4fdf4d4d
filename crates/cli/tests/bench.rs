//! `brickcast bench …`: the subcommands reach the bench crate with their options, print their
//! tables, write their outputs, and fail with one error line.
//!
//! Built only with the `bench` feature (`scripts/test-all.sh` tests with `--all-features`).
#![cfg(feature = "bench")]

mod common;

use std::path::Path;

use common::*;

/// A data directory with tiny stand-ins for the embryo and the CThead.
fn tiny_data(dir: &Path) -> String {
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    write(
        dir,
        "volumes.json",
        r#"[{"file": "raw/embryo_8x8x8_uint8.raw", "dims": [8, 8, 8], "dtype": "uint8", "spacing": [1, 1, 1]},
            {"file": "raw/cthead_8x8x4_uint16.raw", "dims": [8, 8, 4], "dtype": "uint16", "spacing": [1, 1, 2]}]"#,
    );
    write(dir, "raw/embryo_8x8x8_uint8.raw", noise(512, 1));
    write(dir, "raw/cthead_8x8x4_uint16.raw", noise(512, 2));
    s(dir)
}

#[test]
fn bench_kernel_prints_and_writes_every_row() {
    let t = tempfile::tempdir().unwrap();
    let data = tiny_data(&t.path().join("data"));
    let json = t.path().join("rows.json");
    let out = run_ok(&[
        "bench",
        "kernel",
        "--runs",
        "1",
        "--threads",
        "1",
        "--size",
        "16",
        "--brick",
        "8",
        "--phantoms",
        "16,12",
        "--types",
        "u8,u16",
        "--kernels",
        "scalar",
        "--data",
        &data,
        "--json",
        &s(&json),
    ]);
    assert!(out.stdout.contains("command: brickcast bench kernel --runs 1 --size 16 --brick 8 --phantoms 16,12 --types u8,u16 --kernels scalar"), "{out}");
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let names: Vec<&str> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["volume"].as_str().unwrap())
        .collect();
    // 4 phantoms and the 2 shared volumes (second and third), 2 views each.
    assert_eq!(names.len(), 12, "{names:?}");
    assert_eq!(&names[2..6], ["embryo", "embryo", "cthead", "cthead"]);
    for n in ["phantom16 ", "phantom12-u16 ", "embryo ", "cthead "] {
        assert!(out.stdout.lines().any(|l| l.starts_with(n)), "{n}\n{out}");
    }
}

#[test]
fn bench_e2e_runs_every_mode() {
    let t = tempfile::tempdir().unwrap();
    let json = t.path().join("rows.json");
    let out = run_ok(&[
        "bench",
        "e2e",
        "--runs",
        "1",
        "--volumes",
        "phantom16",
        "--views",
        "0,0,1;1,-1,1",
        "--throttle",
        "none",
        "--size",
        "16",
        "--dir",
        &s(&t.path().join("stores")),
        "--json",
        &s(&json),
    ]);
    assert!(
        out.stdout
            .contains("--views '0,0,1;1,-1,1' --throttle none"),
        "{out}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 2);
    assert!(t.path().join("stores/phantom16.bcs").is_file());
}

#[test]
fn bench_paper_redraws_the_committed_report_from_its_results() {
    let t = tempfile::tempdir().unwrap();
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs");
    run_ok(&[
        "bench",
        "paper",
        "--from-results",
        &s(&docs.join("reproduction/results.json")),
        "--out",
        &s(t.path()),
    ]);
    let md = std::fs::read_to_string(t.path().join("reproduction.md")).unwrap();
    assert_eq!(
        md,
        std::fs::read_to_string(docs.join("reproduction.md")).unwrap()
    );
    assert!(t.path().join("reproduction/table6_budgets.svg").is_file());
}

#[test]
fn bench_errors_are_one_line() {
    let t = tempfile::tempdir().unwrap();
    let bad = t.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    write(
        &bad,
        "volumes.json",
        r#"[{"file": "raw/cthead_1.raw", "dims": [2, 2], "dtype": "uint8", "spacing": [1, 1, 1]}]"#,
    );
    let stores = t.path().join("stores");
    for (args, want) in [
        (
            vec![
                "bench",
                "paper",
                "--quick",
                "--data",
                &s(&bad),
                "--dir",
                &s(&stores),
                "--out",
                &s(&stores),
            ],
            vec!["volumes.json", "length 3"],
        ),
        (
            vec!["bench", "kernel", "--phantoms", "8", "--data", &s(t.path())],
            vec!["volumes.json"],
        ),
        (
            vec![
                "bench",
                "e2e",
                "--volumes",
                "phantomx",
                "--dir",
                &s(&stores),
            ],
            vec!["phantomx"],
        ),
        (
            vec![
                "bench",
                "kernel",
                "--phantoms",
                "8",
                "--data",
                &s(&bad),
                "--json",
                "/nonexistent/dir/k.json",
            ],
            vec!["k.json", "does not exist"],
        ),
        (
            vec![
                "bench",
                "paper",
                "--from-results",
                &s(&bad.join("volumes.json")),
                "--out",
                &s(&stores),
            ],
            vec!["volumes.json", "not the results"],
        ),
    ] {
        check_failure(&run(&args), &want).unwrap();
    }
    // Nothing was written for any of them.
    assert!(!stores.exists());
}
