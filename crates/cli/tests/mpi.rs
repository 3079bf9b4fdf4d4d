//! `mpirun -n N brickcast render …` (feature `mpi`), end to end: the binary under Open MPI's
//! or MPICH's launcher, oversubscribed on this machine. One rank gives the one-process PNG and
//! `.npy` byte for byte; 2, 3, 4 and 8 ranks every 8-bit value within ±1 of it, orthographic
//! and perspective, skipping on and off; a corrupt brick or a missing store ends the job with
//! one line naming the rank, a non-zero exit and no image. The tests need `mpirun`, so they
//! are ignored by a plain `cargo test`: `scripts/test-all.sh` runs them (§ mpi suite) with
//! `cargo test -p brickcast --features mpi --test mpi -- --ignored`.

#![cfg(feature = "mpi")]

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// `mpirun` with the flags a test machine needs: `--oversubscribe` (more ranks than cores)
/// and, as root (containers, CI), `--allow-run-as-root`.
fn mpirun(n: usize, args: &[String]) -> Out {
    let mut cmd = Command::new("mpirun");
    // SAFETY: geteuid has no preconditions and cannot fail.
    if unsafe { libc::geteuid() } == 0 {
        cmd.arg("--allow-run-as-root");
    }
    cmd.args(["--oversubscribe", "-n", &n.to_string(), bin()])
        .args(args);
    let out = cmd
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap_or_else(|e| panic!("cannot run mpirun (scripts/install-mpi.sh installs it): {e}"));
    Out {
        args: args.to_vec(),
        status: out.status,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The largest difference of the 8-bit values of two `.npy` images.
fn worst(a: &Path, b: &Path) -> i32 {
    let (a, b) = (read_npy(a), read_npy(b));
    assert_eq!(a.shape, b.shape);
    a.data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| {
            (brickcast_render::to_u8(*x) as i32 - brickcast_render::to_u8(*y) as i32).abs()
        })
        .max()
        .unwrap_or(0)
}

fn render_args(store: &Path, png: &Path, npy: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = ["render", &s(store), "-o", &s(png), "--out-npy", &s(npy)]
        .iter()
        .map(|x| x.to_string())
        .collect();
    a.extend(
        ["--size", "96x80", "--threads", "1", "--tf", "bone"]
            .iter()
            .chain(extra)
            .map(|x| x.to_string()),
    );
    a
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn ranks_agree_with_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [70, 60, 52], 16);
    let cases: [(&str, &[&str]); 4] = [
        ("ortho", &["--view", "1,0.3,-0.8"]),
        (
            "perspective",
            &["--view", "-0.4,-1,0.6", "--perspective", "45"],
        ),
        ("ortho no-skip", &["--view", "0.2,1,0.5", "--no-skip"]),
        (
            "perspective no-skip",
            &["--view", "1,1,1", "--perspective", "30", "--no-skip"],
        ),
    ];
    for (name, extra) in cases {
        let (png1, npy1) = (dir.path().join("one.png"), dir.path().join("one.npy"));
        run_ok(&render_args(&store, &png1, &npy1, extra));
        for n in [1usize, 2, 3, 4, 8] {
            let png = dir.path().join(format!("n{n}.png"));
            let npy = dir.path().join(format!("n{n}.npy"));
            let stats = dir.path().join(format!("n{n}.json"));
            let mut args = render_args(&store, &png, &npy, extra);
            args.extend(["--stats-json".to_string(), s(&stats)]);
            let out = mpirun(n, &args);
            assert!(out.status.success(), "{name}, {n} ranks\n{out}");
            if n == 1 {
                assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&png1).unwrap());
                assert_eq!(std::fs::read(&npy).unwrap(), std::fs::read(&npy1).unwrap());
            }
            let w = worst(&npy, &npy1);
            assert!(w <= 1, "{name}, {n} ranks: a value differs by {w} levels");
            let json: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
            let per_rank = json["per_rank"].as_array().expect("per_rank");
            assert_eq!(per_rank.len(), n, "{name}");
            let summed: u64 = per_rank
                .iter()
                .map(|r| r["bytes_read"].as_u64().unwrap())
                .sum();
            assert_eq!(json["bytes_read"].as_u64(), Some(summed));
            assert!(json["imbalance"].as_f64().unwrap() >= 1.0);
            for r in per_rank {
                for k in [
                    "render_s",
                    "composite_s",
                    "bytes_read",
                    "region",
                    "footprint",
                ] {
                    assert!(r.get(k).is_some(), "{name}: per-rank {k}");
                }
            }
        }
    }
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn a_failing_rank_ends_the_job_with_one_line_and_no_image() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [64, 48, 48], 16);
    // The last brick of level 0 (x, y and z highest): the rank whose region holds it fails.
    let mut b = std::fs::read(&store).unwrap();
    let last = entry_at(&b, 4 * 3 * 3 - 1);
    let offset = u64_at(&b, last) as usize;
    b[offset + 10] ^= 0x5a;
    let bad = dir.path().join("bad.bcs");
    std::fs::write(&bad, &b).unwrap();
    let png = dir.path().join("out.png");
    let npy = dir.path().join("out.npy");
    // An explicit range: the automatic one reads a level on every rank (here level 0 itself).
    let flags = ["--no-skip", "--tf-range", "0,255"];
    let missing = dir.path().join("missing.bcs");
    for (input, want) in [(&bad, "checksum"), (&missing, "rank 0 of 3")] {
        let out = mpirun(3, &render_args(input, &png, &npy, &flags));
        assert!(!out.status.success(), "{out}");
        let ours: Vec<&str> = out
            .stderr
            .lines()
            .filter(|l| l.starts_with("brickcast:"))
            .collect();
        assert_eq!(ours.len(), 1, "one line from brickcast\n{out}");
        assert!(ours[0].starts_with("brickcast: error: rank "), "{out}");
        assert!(ours[0].contains(" of 3: "), "{out}");
        assert!(ours[0].to_lowercase().contains(want), "{want}\n{out}");
        if want == "checksum" {
            // Not rank 0: the corner brick lies in the last region.
            assert!(!ours[0].contains("rank 0 "), "{out}");
        }
        assert!(!png.exists() && !npy.exists(), "no image is written\n{out}");
    }
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn a_refused_command_line_is_one_line_from_rank_0() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [32, 32, 32], 16);
    let png = dir.path().join("out.png");
    let npy = dir.path().join("out.npy");
    let orbit: Vec<String> = ["orbit", &s(&store), "-o", &s(&dir.path().join("o.gif"))]
        .iter()
        .chain(&["--frames", "2", "--size", "16x16"])
        .map(|x| x.to_string())
        .collect();
    let out = mpirun(2, &orbit);
    assert!(!out.status.success(), "{out}");
    let ours: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("brickcast:"))
        .collect();
    assert_eq!(ours.len(), 1, "{out}");
    assert!(ours[0].contains("not supported"), "{out}");
    assert!(!dir.path().join("o.gif").exists(), "{out}");
    for (extra, want) in [
        (&["--compositing", "average"][..], "average"),
        (&["--step", "0"][..], "--step"),
    ] {
        let out = mpirun(2, &render_args(&store, &png, &npy, extra));
        assert!(!out.status.success(), "{out}");
        let ours: Vec<&str> = out
            .stderr
            .lines()
            .filter(|l| l.starts_with("brickcast:"))
            .collect();
        assert_eq!(ours.len(), 1, "{out}");
        assert!(ours[0].contains(want), "{want}\n{out}");
        assert!(!png.exists(), "{out}");
    }
}
