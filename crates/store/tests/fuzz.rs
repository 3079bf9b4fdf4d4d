//! Structured fuzzing of the store reader and of every input format.
//!
//! Each case builds a valid file from a random small volume (stores with the project's own
//! writer; raw, NRRD raw and gzip, attached and detached, NIfTI-1 `.nii` / `.nii.gz`, MetaImage
//! `.mha` / `.mhd` raw, zlib and gzip, written here), applies random mutations (bit flips, byte
//! sets, truncations, insertions, deletions, and field-aware edits of store headers and index
//! entries and version-2 level-table entries with their checksums fixed, of text header lines
//! and of NIfTI header fields), and
//! reads the result to the end. A case must end in
//!
//! * `Ok` with exactly the original voxels, or a clean error (one line naming the file) —
//!   where every mutated byte is covered by a checksum (store bricks, header and index; gzip
//!   and zlib streams), or where the mutation changed the length of uncompressed voxel data
//!   (which must then be refused);
//! * `Ok` with any voxels, or a clean error, where it is not (a flipped byte of raw voxels or a
//!   header edit that says something else, validly);
//!
//! and never in a panic (caught, and reported with the case's seed) or a hang (a watchdog
//! reports the case). The default run has a fixed seed and a budget of a few seconds;
//! `cargo test -p brickcast-store --test fuzz -- --ignored` runs longer, with
//! `BRICKCAST_FUZZ_CASES` cases (default 200000) from `BRICKCAST_FUZZ_SEED` (default 1), and
//! `BRICKCAST_FUZZ_SEED=S BRICKCAST_FUZZ_CASES=1` replays the case a failure names.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

use brickcast_testkit::Rng;

mod fuzzing;
use brickcast_testkit::levels as levels_ref;

use fuzzing::inputs::input_case;
use fuzzing::stores::{check_store, make_store, store_case};
use fuzzing::{check_message, Vol};

// ---------------------------------------------------------------- driver

/// Runs `cases` cases of each half from `seed`, each under `catch_unwind`, with a watchdog.
fn run(seed: u64, cases: u64) {
    let (tx, rx) = mpsc::channel::<(u64, Option<String>)>();
    let worker = std::thread::spawn(move || {
        let dir = tempfile::tempdir().unwrap();
        let mut failures = Vec::new();
        let mut outcomes = std::collections::BTreeMap::<String, u64>::new();
        for i in 0..cases {
            let case_seed = seed.wrapping_add(i.wrapping_mul(0x2545_f491_4f6c_dd1d));
            tx.send((case_seed, None)).ok();
            for (half, r) in [
                (
                    "store",
                    catch_unwind(AssertUnwindSafe(|| store_case(case_seed))),
                ),
                (
                    "input",
                    catch_unwind(AssertUnwindSafe(|| input_case(case_seed, dir.path()))),
                ),
            ] {
                match r {
                    Ok(Ok(o)) => {
                        let kind = o.rsplit("-> ").next().unwrap_or("").to_string();
                        *outcomes.entry(format!("{half}: {kind}")).or_default() += 1;
                    }
                    Ok(Err(e)) => failures.push(format!("{half} case seed {case_seed}: {e}")),
                    Err(p) => {
                        let msg = p
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_default();
                        failures.push(format!("{half} case seed {case_seed}: PANIC {msg}"));
                    }
                }
            }
        }
        tx.send((0, Some(format!("{outcomes:#?}")))).ok();
        failures
    });
    loop {
        match rx.recv_timeout(Duration::from_secs(30)) {
            Ok((_, Some(summary))) => {
                eprintln!("fuzz outcomes: {summary}");
                break;
            }
            Ok(_) => {}
            Err(mpsc::RecvTimeoutError::Timeout) => {
                panic!("a fuzz case hung (see the last seed sent); rerun with BRICKCAST_FUZZ_SEED")
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let failures = worker
        .join()
        .expect("the fuzz driver itself does not panic");
    assert!(
        failures.is_empty(),
        "{} failing cases (replay one with BRICKCAST_FUZZ_SEED=<seed> BRICKCAST_FUZZ_CASES=1 \
         cargo test -p brickcast-store --test fuzz -- --ignored):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn fuzz_stores_and_inputs() {
    run(0x5eed_b41c_ca57, 4000);
}

#[test]
#[ignore = "long fuzzing run: BRICKCAST_FUZZ_CASES, BRICKCAST_FUZZ_SEED"]
fn fuzz_long() {
    run(
        env_u64("BRICKCAST_FUZZ_SEED", 1),
        env_u64("BRICKCAST_FUZZ_CASES", 200_000),
    );
}

/// The harness finds what it is meant to find: a reader that accepted wrong voxels, or a
/// message that is not one line, is reported.
#[test]
fn the_oracle_is_not_blind() {
    let mut rng = Rng::new(3);
    let vol = Vol::random(&mut rng);
    let good = make_store(&mut rng, &vol);
    assert_eq!(check_store(&vol, good.clone()), Ok("read exactly"));
    let mut other = vol.clone();
    other.le[0] ^= 1;
    assert!(
        check_store(&other, good).is_err(),
        "wrong voxels must be reported"
    );
    assert!(check_message("a.bcs: two\nlines", &[Path::new("a.bcs")]).is_err());
    assert!(check_message("no name here", &[Path::new("a.bcs")]).is_err());
    assert!(check_message(
        &format!("a.bcs: {}", "9".repeat(400)),
        &[Path::new("a.bcs")]
    )
    .is_err());
}
