//! Faults and interruptions through the `brickcast` binary: a corrupt or truncated store ends
//! every mode's render with a non-zero exit (not a panic), one line on stderr that names the
//! file, the brick and its offset, and no image; Ctrl-C (SIGINT), SIGTERM or SIGHUP during a
//! slow render or a conversion exits with code 128 + N (130, 143, 129), one line naming the
//! signal, and leaves no output or temporary file. Each signal is sent at a point the test
//! observes (the store open in the process, or the process stopped), never after a guessed
//! delay.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use brickcast_testkit::Rng;

mod signals_common;
use signals_common::{
    check_exit, exit_output, has_open, partials, send, signal_while_stopped, start_catching,
    wait_for, Sig, INTERRUPTS,
};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_brickcast")
}

fn s(p: &Path) -> String {
    p.to_str().expect("UTF-8 path").to_string()
}

/// Runs `brickcast ARGS` to completion.
fn run(args: &[String]) -> Output {
    Command::new(bin())
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin()))
}

fn show(args: &[String], out: &Output) -> String {
    format!(
        "command: brickcast {}\nexit: {:?}\nstdout: {}\nstderr: {}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn run_ok(args: &[String]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "expected success\n{}",
        show(args, &out)
    );
    out
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|a| a.to_string()).collect()
}

/// Files in `dir` whose name contains `.partial` or ends with `.png`.
fn leftovers(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy().to_string();
            n.contains(".partial") || n.ends_with(".png")
        })
        .collect()
}

/// Generates the 48×40×36 u8 test store with 8³ bricks, without coarser levels (so its
/// bricks are level 0's, contiguous in index order).
fn generate(dir: &Path) -> PathBuf {
    let store = dir.join("phantom.bcs");
    run_ok(&args(&[
        "generate",
        "-o",
        &s(&store),
        "--dims",
        "48,40,36",
        "--brick",
        "8",
        "--levels",
        "0",
    ]));
    store
}

/// Index entry `b` of a store file: (offset, length).
fn entry(bytes: &[u8], b: usize) -> (u64, u64) {
    // The index starts where header bytes 120..128 say (after the level table).
    let index = u64::from_le_bytes(bytes[120..128].try_into().unwrap()) as usize;
    let at = index + 40 * b;
    let u = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap());
    (u(at), u(at + 8))
}

/// Brick count of the 48×40×36 store with 8³ bricks: 6 × 5 × 5; checks that the index entries
/// are where the format puts them (contiguous bricks, each ends where the next begins).
fn brick_count(bytes: &[u8]) -> usize {
    let n = 6 * 5 * 5;
    for b in 1..n {
        let (o0, l0) = entry(bytes, b - 1);
        assert_eq!(
            entry(bytes, b).0,
            o0 + l0,
            "index entry {b} is not contiguous"
        );
    }
    let (o, l) = entry(bytes, n - 1);
    assert_eq!(
        o + l,
        bytes.len() as u64,
        "the last brick does not end the file"
    );
    n
}

/// Every render a corrupt store is tried with.
fn render_variants() -> Vec<Vec<&'static str>> {
    let mut v = Vec::new();
    for mode in ["data", "program", "conventional"] {
        v.push(vec!["--mode", mode]);
        v.push(vec!["--mode", mode, "--memory", "4KiB", "--readers", "1"]);
        v.push(vec![
            "--mode",
            mode,
            "--memory",
            "16KiB",
            "--prefetch",
            "rays",
            "--group",
            "2",
        ]);
    }
    v
}

/// Renders `store` with each variant and checks the failure contract; `must_name` are strings
/// the one-line message must contain.
fn check_failing_renders(dir: &Path, store: &Path, must_name: &[String]) -> Vec<String> {
    let mut failures = Vec::new();
    for (i, extra) in render_variants().into_iter().enumerate() {
        let png = dir.join(format!("out{i}.png"));
        let mut a = args(&[
            "render",
            &s(store),
            "-o",
            &s(&png),
            "--size",
            "48x40",
            "--view",
            "0.2,-0.3,1",
            // Faint, so that no ray stops early: every brick is needed.
            "--tf-range",
            "0,100000",
        ]);
        a.extend(extra.iter().map(|x| x.to_string()));
        let mut child = Command::new(bin())
            .args(&a)
            .env_remove("RUST_BACKTRACE")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn brickcast");
        let status = wait_timeout(&mut child, Duration::from_secs(30));
        let Some(status) = status else {
            let _ = child.kill();
            let _ = child.wait();
            failures.push(format!(
                "did not finish within 30 s (hang?): brickcast {}",
                a.join(" ")
            ));
            continue;
        };
        let out = collect(child, status);
        let ctx = || show(&a, &out);
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        match out.status.code() {
            Some(0) => failures.push(format!("succeeded on a corrupt store\n{}", ctx())),
            Some(101) => failures.push(format!("panicked (exit 101)\n{}", ctx())),
            None => failures.push(format!("killed by a signal\n{}", ctx())),
            Some(_) => {}
        }
        if lines.len() != 1 {
            failures.push(format!(
                "expected one line on stderr, got {}\n{}",
                lines.len(),
                ctx()
            ));
        } else {
            for want in must_name {
                if !lines[0].contains(want.as_str()) {
                    failures.push(format!("stderr does not name `{want}`\n{}", ctx()));
                }
            }
        }
        if png.exists() {
            failures.push(format!("an output PNG was written\n{}", ctx()));
        }
        let left = leftovers(dir);
        if !left.is_empty() {
            failures.push(format!("files left behind: {left:?}\n{}", ctx()));
        }
    }
    failures
}

fn wait_timeout(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let t = Instant::now();
    loop {
        if let Some(st) = child.try_wait().expect("wait") {
            return Some(st);
        }
        if t.elapsed() > limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn collect(mut child: Child, status: std::process::ExitStatus) -> Output {
    use std::io::Read;
    let mut stdout = Vec::new();
    let mut stderr = Vec::new();
    if let Some(mut o) = child.stdout.take() {
        let _ = o.read_to_end(&mut stdout);
    }
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_end(&mut stderr);
    }
    Output {
        status,
        stdout,
        stderr,
    }
}

#[test]
fn a_flipped_brick_byte_fails_every_mode_naming_file_brick_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let good = generate(dir.path());
    let bytes = std::fs::read(&good).unwrap();
    let n = brick_count(&bytes);
    let mut failures = Vec::new();
    // A brick in the middle of the volume, and the last one that holds data: an all-zero brick
    // is transparent under the default transfer function, so the overlapped modes never read
    // it (and rightly do not fail on it).
    let index = u64::from_le_bytes(bytes[120..128].try_into().unwrap()) as usize;
    let at = |b: usize| index + 40 * b;
    let max = |b: usize| f64::from_le_bytes(bytes[at(b) + 24..at(b) + 32].try_into().unwrap());
    let last = (0..n)
        .rev()
        .find(|&b| max(b) > 0.0)
        .expect("a brick with data");
    for b in [n / 2 + 3, last] {
        let (offset, length) = entry(&bytes, b);
        let mut bad = bytes.clone();
        bad[(offset + length / 2) as usize] ^= 0x5a;
        let store = dir.path().join(format!("flipped{b}.bcs"));
        std::fs::write(&store, &bad).unwrap();
        failures.extend(check_failing_renders(
            dir.path(),
            &store,
            &[s(&store), format!("brick {b}"), format!("offset {offset}")],
        ));
    }
    assert!(
        failures.is_empty(),
        "{} failure(s):\n\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

#[test]
fn a_store_truncated_inside_the_data_fails_every_mode_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = generate(dir.path());
    let bytes = std::fs::read(&good).unwrap();
    let n = brick_count(&bytes);
    let (offset, length) = entry(&bytes, n / 2);
    let cut = offset + length / 2;
    let store = dir.path().join("truncated.bcs");
    std::fs::write(&store, &bytes[..cut as usize]).unwrap();
    // The reader notices the short file when it opens the store (before any brick is read),
    // so the message names the file and the sizes rather than a brick.
    let failures = check_failing_renders(
        dir.path(),
        &store,
        &[s(&store), "truncated".into(), cut.to_string()],
    );
    assert!(
        failures.is_empty(),
        "{} failure(s):\n\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Ctrl-C (SIGINT), SIGTERM, SIGHUP
// ---------------------------------------------------------------------------------------------

/// Starts `brickcast ARGS`, waits until it catches the interrupts and has `file` open (the
/// store it renders: it is past its checks and reading), sends `sig` and waits (at most 20 s)
/// for it to exit; returns its output and how long that took.
fn interrupt_once_open(a: &[String], file: &Path, sig: Sig) -> (Output, Duration) {
    let mut child = start_catching(bin(), a);
    let pid = child.id();
    if wait_for(&mut child, "the store opened", || has_open(pid, file)).is_err() {
        let out = child.wait_with_output().unwrap();
        panic!("finished before {}\n{}", sig.name(), show(a, &out));
    }
    send(pid, sig);
    let sent = Instant::now();
    let out = exit_output(child, a);
    (out, sent.elapsed())
}

/// Starts `brickcast ARGS`, stops it (SIGSTOP) as soon as it catches the interrupts, makes
/// `sig` pending while it is stopped and continues it (SIGCONT): the signal is handled at a
/// point this test chooses, however fast the command would otherwise finish.
fn interrupt_while_stopped(a: &[String], sig: Sig) -> Output {
    let child = start_catching(bin(), a);
    signal_while_stopped(&child, sig);
    exit_output(child, a)
}

/// The exit contract after `sig`: exit 128 + N, one line naming the signal, no output and no
/// temporary file, and an exit soon after the signal.
fn check_interrupted(
    a: &[String],
    out: &Output,
    sig: Sig,
    after: Duration,
    dir: &Path,
    output: &Path,
) {
    let ctx = show(a, out);
    check_exit(out, sig, &ctx);
    assert!(
        !output.exists(),
        "output {} exists\n{ctx}",
        output.display()
    );
    let left = partials(dir);
    assert!(left.is_empty(), "temporary files left: {left:?}\n{ctx}");
    // A hang check, not a latency claim (`bench session` measures how fast a cancel lands).
    assert!(
        after <= Duration::from_secs(10),
        "exited {after:?} after {} (hang?)\n{ctx}",
        sig.name()
    );
}

/// A store of about 3 MB: more than 3 s to read at 1 MB/s.
fn slow_store(dir: &Path) -> PathBuf {
    let store = dir.join("big.bcs");
    run_ok(&args(&[
        "generate",
        "-o",
        &s(&store),
        "--dims",
        "128,128,128",
        "--brick",
        "16",
    ]));
    store
}

/// A throttled render in `mode`, sent `sig` once it has its store open.
fn interrupt_render(mode: &str, sig: Sig) {
    let dir = tempfile::tempdir().unwrap();
    let store = slow_store(dir.path());
    let png = dir.path().join("image.png");
    let a = args(&[
        "render",
        &s(&store),
        "-o",
        &s(&png),
        "--size",
        "64x64",
        "--io-throttle",
        "1MB",
        "--mode",
        mode,
    ]);
    let (out, after) = interrupt_once_open(&a, &store, sig);
    check_interrupted(&a, &out, sig, after, dir.path(), &png);
}

#[test]
fn ctrl_c_stops_a_slow_data_driven_render_with_130() {
    interrupt_render("data", Sig::Int);
}

#[test]
fn sigterm_stops_a_slow_program_driven_render_with_143() {
    interrupt_render("program", Sig::Term);
}

#[test]
fn sighup_stops_a_slow_conventional_render_with_129() {
    interrupt_render("conventional", Sig::Hup);
}

#[test]
fn ctrl_c_sigterm_and_sighup_stop_a_conversion_with_128_plus_n_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("volume.raw");
    let n = 256usize;
    let bytes = Rng::new(0x1234_5678).bytes(n * n * n);
    std::fs::write(&raw, &bytes).unwrap();
    drop(bytes);
    let out_store = dir.path().join("converted.bcs");
    let a = args(&[
        "convert",
        &s(&raw),
        "-o",
        &s(&out_store),
        "--dims",
        "256,256,256",
        "--dtype",
        "u8",
        "--brick",
        "8",
    ]);
    // The conversion takes well under a second, so the point of interruption is the test's:
    // the process is stopped (SIGSTOP) once it catches the signals, before it converts
    // anything of note; the signal is made pending; SIGCONT delivers it, and its handler sets
    // the flag the conversion checks before the conversion can go on.
    for sig in INTERRUPTS {
        let out = interrupt_while_stopped(&a, sig);
        check_interrupted(&a, &out, sig, Duration::ZERO, dir.path(), &out_store);
    }
}
