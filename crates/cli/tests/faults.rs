//! Faults and interruptions through the `brickcast` binary: a corrupt or truncated store ends
//! every mode's render with a non-zero exit (not a panic), one line on stderr that names the
//! file, the brick and its offset, and no image; Ctrl-C (SIGINT) during a slow render or
//! conversion exits with code 130 within about a second and leaves no output or temporary file.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use brickcast_testkit::Rng;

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
// Ctrl-C
// ---------------------------------------------------------------------------------------------

/// Whether process `pid` has installed a SIGINT handler (Linux: `SigCgt` in /proc).
fn catches_sigint(pid: u32) -> bool {
    let Ok(st) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    st.lines()
        .find_map(|l| l.strip_prefix("SigCgt:"))
        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        .is_some_and(|m| m & (1 << (libc_sigint() - 1)) != 0)
}

fn libc_sigint() -> u32 {
    2
}

fn sigint(pid: u32) {
    let st = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .expect("run kill");
    assert!(st.success(), "kill -INT {pid} failed");
}

/// What happened after SIGINT.
enum Interrupted {
    /// Exited on its own before the signal could be sent.
    TooFast(Output),
    /// Exited after the signal, this long after it.
    After(Output, Duration),
}

/// Starts `brickcast ARGS` and waits until it catches SIGINT; `Err` with its output if it
/// exits first.
fn start_catching(a: &[String]) -> Result<std::process::Child, Output> {
    let mut child = Command::new(bin())
        .args(a)
        .env_remove("RUST_BACKTRACE")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn brickcast");
    let t = Instant::now();
    while !catches_sigint(child.id()) {
        if let Some(st) = child.try_wait().unwrap() {
            return Err(collect(child, st));
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "no SIGINT handler after 20 s"
        );
        std::thread::yield_now();
    }
    Ok(child)
}

/// Waits (at most 20 s) for `child`, which was sent SIGINT, to exit.
fn exit_after_sigint(mut child: std::process::Child, a: &[String]) -> Output {
    match wait_timeout(&mut child, Duration::from_secs(20)) {
        Some(st) => collect(child, st),
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "did not exit within 20 s of SIGINT (hang?): brickcast {}",
                a.join(" ")
            );
        }
    }
}

/// Starts `brickcast ARGS`, waits until it catches SIGINT and `delay` more, sends SIGINT and
/// waits (at most 20 s) for it to exit.
fn interrupt(a: &[String], delay: Duration) -> Interrupted {
    let mut child = match start_catching(a) {
        Ok(c) => c,
        Err(out) => return Interrupted::TooFast(out),
    };
    std::thread::sleep(delay);
    if let Some(st) = child.try_wait().unwrap() {
        return Interrupted::TooFast(collect(child, st));
    }
    sigint(child.id());
    let sent = Instant::now();
    let out = exit_after_sigint(child, a);
    Interrupted::After(out, sent.elapsed())
}

/// Starts `brickcast ARGS`, stops it (SIGSTOP) as soon as it catches SIGINT, sends SIGINT
/// while it is stopped and continues it (SIGCONT): the signal is delivered at a point this
/// test chooses, however fast the command would otherwise finish.
fn interrupt_while_stopped(a: &[String]) -> Output {
    let child = start_catching(a)
        .unwrap_or_else(|out| panic!("exited before it caught SIGINT\n{}", show(a, &out)));
    let pid = child.id();
    for sig in ["-STOP", "-INT", "-CONT"] {
        let st = Command::new("kill")
            .args([sig, &pid.to_string()])
            .status()
            .expect("run kill");
        assert!(st.success(), "kill {sig} {pid} failed");
    }
    exit_after_sigint(child, a)
}

/// The exit contract after SIGINT.
fn check_interrupted(a: &[String], out: &Output, after: Duration, dir: &Path, output: &Path) {
    let ctx = show(a, out);
    assert_eq!(
        out.status.code(),
        Some(130),
        "exit code after SIGINT\n{ctx}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    // `convert` announces what it converts before it starts; nothing else may precede the error.
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !(l.trim().is_empty() || a[0] == "convert" && l.starts_with("converting ")))
        .collect();
    assert_eq!(lines.len(), 1, "expected one line on stderr\n{ctx}");
    assert!(lines[0].contains("interrupted"), "message\n{ctx}");
    assert!(
        !output.exists(),
        "output {} exists\n{ctx}",
        output.display()
    );
    let left: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains(".partial"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}\n{ctx}");
    // A hang check, not a latency claim (`bench session` measures how fast a cancel lands).
    assert!(
        after <= Duration::from_secs(10),
        "exited {after:?} after SIGINT (hang?)\n{ctx}"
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

fn ctrl_c_render(mode: &str) {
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
    match interrupt(&a, Duration::from_millis(300)) {
        Interrupted::TooFast(out) => panic!("finished before SIGINT\n{}", show(&a, &out)),
        Interrupted::After(out, after) => check_interrupted(&a, &out, after, dir.path(), &png),
    }
}

#[test]
fn ctrl_c_stops_a_slow_data_driven_render_with_130() {
    ctrl_c_render("data");
}

#[test]
fn ctrl_c_stops_a_slow_program_driven_render_with_130() {
    ctrl_c_render("program");
}

#[test]
fn ctrl_c_stops_a_slow_conventional_render_with_130() {
    ctrl_c_render("conventional");
}

#[test]
fn ctrl_c_stops_a_conversion_with_130_and_leaves_nothing() {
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
    // the process is stopped (SIGSTOP) once it catches SIGINT, before it converts anything
    // of note; SIGINT is made pending; SIGCONT delivers it before the conversion can go on.
    let out = interrupt_while_stopped(&a);
    check_interrupted(&a, &out, Duration::ZERO, dir.path(), &out_store);
}
