//! What a test could not check on this machine — a SIMD kernel the CPU lacks, `ffmpeg`,
//! `O_DIRECT` — said where a reader of CI's output sees it. cargo captures what passing tests
//! print, so [`not_tested`] also appends one line to `target/not-tested.txt`, which
//! `scripts/test-all.sh` clears before the tests and prints after them. A capability CI is
//! expected to have ([`Expected::UnderCi`]) fails the test instead when `CI` is set.

use std::io::Write;
use std::path::PathBuf;

use crate::shared::CI_VAR;

/// Whether a CI machine must have the capability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expected {
    /// CI must have it (ffmpeg, which the test script installs; `O_DIRECT` on its disk; AVX2):
    /// without it, the test fails under CI.
    UnderCi,
    /// CI machines may lack it (AVX-512 on an AMD EPYC of an earlier generation).
    Maybe,
}

/// The file the lines go to: `target/not-tested.txt` of the workspace (`CARGO_TARGET_DIR` if
/// set).
pub fn log_path() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // <root>/crates/testkit → <root>/target
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target")
        });
    target.join("not-tested.txt")
}

/// Records that `test` did not check `what` on this machine, because of `why`. Under CI, a
/// capability that is [`Expected::UnderCi`] panics instead.
pub fn not_tested(test: &str, what: &str, why: &str, expected: Expected) {
    let line = format!("not tested on this machine: {what} ({why}) [{test}]");
    if expected == Expected::UnderCi && std::env::var_os(CI_VAR).is_some_and(|v| !v.is_empty()) {
        panic!("{line}: CI must be able to test it");
    }
    eprintln!("{line}");
    // Best effort: the line above is what matters when the file cannot be written.
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path())
    {
        let _ = writeln!(f, "{line}");
    }
}
