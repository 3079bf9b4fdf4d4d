//! The binary at its edges: option values parsed by brickcast's own parsers (one short line
//! naming the option, the value and what is wrong, whatever was typed), standard output that
//! is a closed pipe or a full device, images too large for memory, outputs that name special
//! files, and transfer-function files that are not small regular files.

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::*;

/// The longest error line any hostile value may produce.
const MAX_LINE: usize = 220;

/// A temporary directory with a small store in `in/` and an empty `out/`.
struct Setup {
    _tmp: tempfile::TempDir,
    input: PathBuf,
    output: PathBuf,
    store: PathBuf,
    raw: PathBuf,
}

fn setup() -> Setup {
    let tmp = tempfile::tempdir().expect("tempdir");
    let input = tmp.path().join("in");
    let output = tmp.path().join("out");
    std::fs::create_dir(&input).unwrap();
    std::fs::create_dir(&output).unwrap();
    let store = input.join("s.bcs");
    generate(&store, [24, 20, 16], 8);
    let raw = write(&input, "v.raw", noise(1000, 3));
    Setup {
        _tmp: tmp,
        input,
        output,
        store,
        raw,
    }
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|a| a.to_string()).collect()
}

/// Runs `brickcast ARGS` with `stdout` as its standard output (stderr piped) and kills it if it
/// runs longer than `limit`, which fails the test: nothing here may block.
fn run_with(args: &[String], stdout: Stdio, limit: Duration) -> Out {
    let child = Command::new(bin())
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin()));
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let out = match rx.recv_timeout(limit) {
        Ok(r) => r.expect("wait for brickcast"),
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!(
                "brickcast {} did not finish within {limit:?} (it blocks or runs away)",
                args.join(" ")
            );
        }
    };
    Out {
        args: args.to_vec(),
        status: out.status,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// [`check_failure`], a short error line, and nothing written into `out`.
fn check_short_failure(out: &Out, want: &[&str], output_dir: &Path) -> Result<(), String> {
    let line = check_failure(out, want)?;
    if line.chars().count() > MAX_LINE {
        return Err(format!(
            "the error line has {} characters (at most {MAX_LINE})\n{out}",
            line.chars().count()
        ));
    }
    let left = entries(output_dir);
    if !left.is_empty() {
        return Err(format!("the failed command left {left:?}\n{out}"));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Option values
// ---------------------------------------------------------------------------------------------

/// One bad option value: the command line after the subcommand's fixed arguments, and what
/// the error line must contain.
struct BadValue {
    command: Sub,
    args: Vec<String>,
    want: Vec<String>,
}

/// Which subcommand a [`BadValue`] runs, with its fixed arguments.
#[derive(Clone, Copy)]
enum Sub {
    /// `render STORE -o out/img.png` (with `--size 8x8` unless the case gives a size).
    Render,
    /// `render in/v.raw -o out/img.png` (a raw volume: raw options apply).
    RenderRaw,
    /// `convert in/v.raw -o out/c.bcs`.
    Convert,
    /// `generate -o out/g.bcs` (with `--dims 8,8,8` unless the case gives dims).
    Generate,
    /// `demo --dir out/demo`.
    Demo,
}

fn bad(command: Sub, args: &[&str], want: &[&str]) -> BadValue {
    BadValue {
        command,
        args: strings(args),
        want: strings(want),
    }
}

fn bad_values() -> Vec<BadValue> {
    let digits = "9".repeat(300);
    let huge_size = format!("{digits}x1");
    let huge_dims = format!("{digits},1,1");
    use Sub::*;
    vec![
        bad(
            Render,
            &["--size", "0x10"],
            &["--size `0x10`", "`0` is not a positive"],
        ),
        bad(
            Render,
            &["--size", &huge_size],
            &["--size `99", "too large"],
        ),
        bad(Render, &["--size", "-5x5"], &["--size `-5x5`", "`-5`"]),
        bad(Render, &["--view", "1,0"], &["--view `1,0`", "expected 3"]),
        bad(
            Render,
            &["--view", "1e309,0,0"],
            &["--view", "`1e309` is not a finite"],
        ),
        bad(Render, &["--up", "-1,x,0"], &["--up `-1,x,0`", "`x`"]),
        bad(Render, &["--step", "1e-300"], &["--step `1e-300`", "2^24"]),
        bad(Render, &["--step", "-inf"], &["--step `-inf`", "positive"]),
        bad(
            Render,
            &["--perspective", "180"],
            &["--perspective `180`", "180 degrees"],
        ),
        bad(
            Render,
            &["--tf-range", "1e308,1e309"],
            &["--tf-range", "`1e309`"],
        ),
        bad(
            Render,
            &["--tf-range", "-1,-5"],
            &["--tf-range `-1,-5`", "LO must be below HI"],
        ),
        bad(
            Render,
            &["--shading", "--shading-params", "-1,0.7,0.3,32"],
            &["--shading-params `-1,0.7,0.3,32`", "non-negative"],
        ),
        bad(
            Render,
            &["--kernel", "neon"],
            &["--kernel `neon`", "unknown kernel"],
        ),
        bad(
            Render,
            &["--mode", "teleport"],
            &["--mode `teleport`", "conventional"],
        ),
        bad(
            Render,
            &["--prefetch", "sideways"],
            &["--prefetch `sideways`"],
        ),
        bad(
            Render,
            &["--compositing", "sum"],
            &["--compositing `sum`", "ea, mip"],
        ),
        bad(
            Render,
            &["--memory", "99999999999999999999"],
            &["--memory `99999999999999999999`", "too large"],
        ),
        bad(
            Render,
            &["--memory", "18446744073709551616"],
            &["--memory", "too large"],
        ),
        bad(
            Render,
            &["--memory", "17179869184GiB"],
            &["--memory", "too large"],
        ),
        bad(
            Render,
            &["--memory", "-1"],
            &["--memory `-1`", "expected a size"],
        ),
        bad(
            Render,
            &["--io-throttle", "99999999999999999999"],
            &["--io-throttle `99999999999999999999`", "too large"],
        ),
        bad(
            Render,
            &["--io-throttle", "0"],
            &["--io-throttle `0`", "at least one byte"],
        ),
        bad(
            Render,
            &["--io-latency", "18446744073709551615s"],
            &["--io-latency `18446744073709551615s`", "too long"],
        ),
        bad(
            Render,
            &["--io-latency", "1000000000000000000000000000000s"],
            &["--io-latency", "too long"],
        ),
        bad(
            Render,
            &["--io-latency", "1"],
            &["--io-latency `1`", "needs a unit"],
        ),
        bad(
            Render,
            &["--io-latency", "-1ms"],
            &["--io-latency `-1ms`", "negative"],
        ),
        bad(
            Render,
            &["--io-latency", "NaN"],
            &["--io-latency `NaN`", "duration"],
        ),
        bad(
            Render,
            &["--threads", "-1"],
            &["--threads `-1`", "negative"],
        ),
        bad(
            Render,
            &["--threads", "2000"],
            &["--threads `2000`", "at most 1024"],
        ),
        bad(
            Render,
            &["--readers", "0"],
            &["--readers `0`", "between 1 and 1024"],
        ),
        bad(Render, &["--group", "0"], &["--group `0`", "at least 1"]),
        bad(
            Render,
            &["--brick", "x"],
            &["--brick `x`", "not a whole number"],
        ),
        bad(Render, &["--bogus"], &["unexpected argument", "--bogus"]),
        bad(Render, &["--size"], &["a value is required", "--size"]),
        bad(
            RenderRaw,
            &["--dims", "-1,7,5", "--dtype", "u8"],
            &["--dims `-1,7,5`", "`-1` is not a positive integer"],
        ),
        bad(
            RenderRaw,
            &["--dims", "10,10,10", "--dtype", "u8", "--spacing", "-1,1,1"],
            &["--spacing `-1,1,1`", "positive"],
        ),
        bad(
            Convert,
            &["--dims", "-1,7,5", "--dtype", "u8"],
            &["--dims `-1,7,5`", "`-1`"],
        ),
        bad(Convert, &["--dtype", "u64"], &["--dtype `u64`", "u8, u16"]),
        bad(Convert, &["--halo", "-1"], &["--halo `-1`", "negative"]),
        bad(
            Convert,
            &["--byte-order", "middle"],
            &["--byte-order `middle`"],
        ),
        bad(
            Generate,
            &["--dims", "8,-8,8"],
            &["--dims `8,-8,8`", "`-8`"],
        ),
        bad(
            Generate,
            &["--dims", &huge_dims],
            &["--dims `99", "too large"],
        ),
        bad(Generate, &["--dtype", "f64"], &["--dtype `f64`"]),
        bad(Generate, &["--seed", "-3"], &["--seed `-3`", "negative"]),
        bad(Demo, &["--size", "-5"], &["--size `-5`", "negative"]),
    ]
}

/// Every bad value fails with one short line that names the option, quotes the value and
/// says what is wrong (clap's multi-line usage errors, `unexpected argument '-1'` for negative
/// lists, panics, silently saturated sizes and 300-digit numbers are all failures here).
#[test]
fn bad_option_values_fail_with_one_short_line_naming_option_and_value() {
    let s0 = setup();
    let cases = bad_values();
    let mut failures = Failures::default();
    for case in &cases {
        let out_dir = &s0.output;
        let png = s(&out_dir.join("img.png"));
        let mut args = match case.command {
            Sub::Render => strings(&["render", &s(&s0.store), "-o", &png]),
            Sub::RenderRaw => strings(&["render", &s(&s0.raw), "-o", &png]),
            Sub::Convert => strings(&["convert", &s(&s0.raw), "-o", &s(&out_dir.join("c.bcs"))]),
            Sub::Generate => strings(&["generate", "-o", &s(&out_dir.join("g.bcs"))]),
            Sub::Demo => strings(&["demo", "--dir", &s(&out_dir.join("demo"))]),
        };
        // Small, unless the case is about the size itself.
        let has = |o: &str| case.args.iter().any(|a| a == o);
        match case.command {
            Sub::Render | Sub::RenderRaw if !has("--size") => {
                args.extend(strings(&["--size", "8x8"]))
            }
            Sub::Generate if !has("--dims") => args.extend(strings(&["--dims", "8,8,8"])),
            _ => {}
        }
        args.extend(case.args.iter().cloned());
        let want: Vec<&str> = case.want.iter().map(String::as_str).collect();
        let out = run_with(&args, Stdio::piped(), Duration::from_secs(30));
        failures.check(
            &args[..].join(" "),
            check_short_failure(&out, &want, out_dir),
        );
    }
    failures.finish(cases.len());
}

/// Every spelling the options accepted before they were typed still gives the same image.
#[test]
fn alternative_spellings_of_option_values_render_the_same_image() {
    let s0 = setup();
    let spellings: [Vec<&str>; 3] = [
        vec![
            "--size",
            "24x20",
            "--view",
            "1,0.5,-0.7",
            "--memory",
            "65536",
            "--io-throttle",
            "1000000000",
            "--io-latency",
            "0.0001s",
            "--tf-range",
            "0,200",
            "--step",
            "0.5",
        ],
        vec![
            "--size",
            "24X20",
            "--view",
            " 1, 0.5 ,-0.7",
            "--memory",
            "64KiB",
            "--io-throttle",
            "1GB",
            "--io-latency",
            "100us",
            "--tf-range=0,2e2",
            "--step=5e-1",
        ],
        vec![
            "--size",
            "24x20",
            "--view=1,.5,-.7",
            "--memory",
            "0.0625mib",
            "--io-throttle",
            "1g",
            "--io-latency",
            "100µs",
            "--tf-range",
            "0,200",
            "--step",
            "0.50",
        ],
    ];
    let mut images = Vec::new();
    for (i, extra) in spellings.iter().enumerate() {
        let png = s0.output.join(format!("{i}.png"));
        let mut args = strings(&["render", &s(&s0.store), "-o", &s(&png)]);
        args.extend(strings(extra));
        run_ok(&args);
        images.push(std::fs::read(&png).unwrap());
    }
    assert!(
        images.iter().all(|i| *i == images[0]),
        "the spellings render different images"
    );
    let png = read_png(&s0.output.join("0.png"));
    assert_eq!((png.width, png.height), (24, 20));
}

// ---------------------------------------------------------------------------------------------
// Standard output
// ---------------------------------------------------------------------------------------------

/// The write end of a pipe whose read end is already closed: every write fails with EPIPE.
fn closed_pipe() -> File {
    use std::os::fd::FromRawFd;
    let mut fds = [0; 2];
    // SAFETY: `fds` has room for the two descriptors pipe2 writes; the read end is closed at
    // once and the write end is owned by the returned File alone.
    unsafe {
        assert_eq!(libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC), 0, "pipe2");
        libc::close(fds[0]);
        File::from_raw_fd(fds[1])
    }
}

/// The commands that print on standard output, each with the file it writes (if any).
fn printing_commands(s0: &Setup) -> Vec<(&'static str, Vec<String>, Option<PathBuf>)> {
    let png = s0.output.join("img.png");
    let store = s0.output.join("c.bcs");
    let generated = s0.output.join("g.bcs");
    vec![
        ("info", strings(&["info", &s(&s0.store)]), None),
        (
            "info --json",
            strings(&["info", "--json", &s(&s0.store)]),
            None,
        ),
        (
            "render --stats",
            strings(&[
                "render",
                &s(&s0.store),
                "-o",
                &s(&png),
                "--size",
                "16x12",
                "--stats",
            ]),
            Some(png),
        ),
        (
            "convert",
            strings(&[
                "convert",
                &s(&s0.raw),
                "-o",
                &s(&store),
                "--dims",
                "10,10,10",
                "--dtype",
                "u8",
            ]),
            Some(store),
        ),
        (
            "generate",
            strings(&["generate", "-o", &s(&generated), "--dims", "8,8,8"]),
            Some(generated),
        ),
    ]
}

/// `brickcast info s.bcs | head -0`: a reader that went away ends the command quietly with
/// status 0 (no panic), after every file output is complete.
#[test]
fn a_closed_stdout_pipe_ends_every_command_quietly() {
    let s0 = setup();
    let mut failures = Failures::default();
    let cases = printing_commands(&s0);
    for (name, args, output) in &cases {
        let out = run_with(args, Stdio::from(closed_pipe()), Duration::from_secs(30));
        // Only convert's informational line may be on stderr.
        let quiet = out.stderr.lines().all(|l| l.starts_with("converting "));
        let r = if out.status.code() != Some(0) || !quiet {
            Err(format!(
                "expected exit 0 and nothing on stderr but convert's summary\n{out}"
            ))
        } else if let Some(p) = output.as_ref().filter(|p| !p.is_file()) {
            Err(format!("{} was not written\n{out}", p.display()))
        } else {
            Ok(())
        };
        failures.check(name, r);
    }
    // What was written is complete: the image decodes, the stores open.
    assert_eq!(read_png(&s0.output.join("img.png")).width, 16);
    for st in ["c.bcs", "g.bcs"] {
        info_json(&s0.output.join(st));
    }
    failures.finish(cases.len());
}

/// `brickcast info s.bcs >/dev/full`: one error line naming standard output, exit 1.
#[test]
fn a_full_stdout_is_one_error_line() {
    let s0 = setup();
    let mut failures = Failures::default();
    let cases = printing_commands(&s0);
    for (name, args, _) in &cases {
        let full = File::options()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let out = run_with(args, Stdio::from(full), Duration::from_secs(30));
        let r = check_failure(&out, &["standard output", "os error 28"]).and_then(|_| {
            match out.status.code() {
                Some(1) => Ok(()),
                c => Err(format!("exit code {c:?}, expected 1\n{out}")),
            }
        });
        failures.check(name, r);
    }
    failures.finish(cases.len());
}

// ---------------------------------------------------------------------------------------------
// Image memory
// ---------------------------------------------------------------------------------------------

/// A 20000² image needs about 40 GiB data-driven (80 bytes of state per ray): refused before
/// anything is allocated, with the size, the estimate and the way out; conventional RGBA too.
#[test]
fn an_image_too_large_for_memory_is_refused_before_allocating() {
    let s0 = setup();
    let png = s(&s0.output.join("big.png"));
    let cases: [(Vec<&str>, Vec<&str>); 3] = [
        (
            vec!["--size", "20000x20000"],
            vec![
                "image 20000x20000",
                "40.3GiB",
                "data mode",
                "limit of 8.0GiB",
                "--group",
            ],
        ),
        (
            vec!["--size", "20000x20000", "--mode", "program", "--group", "2"],
            vec![
                "image 20000x20000",
                "program mode, 2x2 ray groups",
                "8.0GiB",
            ],
        ),
        (
            vec![
                "--size",
                "20000x20000",
                "--mode",
                "conventional",
                "--tf",
                "viridis",
            ],
            vec!["image 20000x20000", "conventional mode", "8.0GiB"],
        ),
    ];
    let mut failures = Failures::default();
    for (extra, want) in &cases {
        let mut args = strings(&["render", &s(&s0.store), "-o", &png]);
        args.extend(strings(extra));
        let out = run_with(&args, Stdio::piped(), Duration::from_secs(30));
        failures.check(
            &extra.join(" "),
            check_short_failure(&out, want, &s0.output),
        );
    }
    failures.finish(cases.len());
}

// ---------------------------------------------------------------------------------------------
// Special files as outputs
// ---------------------------------------------------------------------------------------------

#[cfg(unix)]
fn kind_of(p: &Path) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .file_type();
    if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_dir() {
        "a directory"
    } else if t.is_file() {
        "a regular file"
    } else {
        "something else"
    }
}

fn mkfifo(p: &Path) {
    let st = Command::new("mkfifo").arg(p).status().expect("run mkfifo");
    assert!(st.success(), "mkfifo {} failed", p.display());
}

/// Runs every command that writes an output with `target` as that output; each must fail with
/// one line naming the target and its kind, write nothing, and leave the target as it was.
fn check_special_output(
    s0: &Setup,
    target: &Path,
    kind: &str,
) -> Vec<(String, Result<(), String>)> {
    let t = s(target);
    let png = s(&s0.output.join("img.png"));
    let runs = [
        (
            "render -o",
            strings(&["render", &s(&s0.store), "-o", &t, "--size", "8x8"]),
        ),
        (
            "render --out-npy",
            strings(&[
                "render",
                &s(&s0.store),
                "-o",
                &png,
                "--size",
                "8x8",
                "--out-npy",
                &t,
            ]),
        ),
        (
            "convert -o",
            strings(&[
                "convert",
                &s(&s0.raw),
                "-o",
                &t,
                "--dims",
                "10,10,10",
                "--dtype",
                "u8",
            ]),
        ),
        (
            "generate -o",
            strings(&["generate", "-o", &t, "--dims", "8,8,8"]),
        ),
    ];
    let mut results = Vec::new();
    for (name, args) in runs {
        let before = entries(&s0.output);
        let out = run_with(&args, Stdio::piped(), Duration::from_secs(30));
        let r = check_failure(&out, &[&t, kind, "not a regular file"]).and_then(|_| {
            let now = kind_of(target);
            if now != kind {
                return Err(format!("{t} is now {now}, was {kind}\n{out}"));
            }
            let after = entries(&s0.output);
            if after != before {
                return Err(format!("left {:?}\n{out}", after.difference(&before)));
            }
            Ok(())
        });
        results.push((format!("{name} {kind}"), r));
    }
    results
}

/// A FIFO, a character device and a directory named as outputs are refused, not replaced by
/// a regular file (the temporary file's rename would do that).
#[cfg(unix)]
#[test]
fn outputs_refuse_fifos_devices_and_directories() {
    let s0 = setup();
    let special = s0.output.join("special");
    std::fs::create_dir(&special).unwrap();
    let fifo = special.join("out.fifo");
    mkfifo(&fifo);
    let mut targets = vec![(fifo, "a FIFO"), (special.join("dir"), "a directory")];
    std::fs::create_dir(&targets[1].0).unwrap();
    // A null device node of our own (needs root, as the tests run here), so that an old binary
    // replacing it harms nothing.
    let dev = special.join("null.dev");
    let made = Command::new("mknod")
        .args([s(&dev).as_str(), "c", "1", "3"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    if made {
        targets.push((dev, "a character device"));
    } else {
        eprintln!("(mknod failed: not root; the character-device case uses /dev/null only)");
    }
    let mut failures = Failures::default();
    let mut n = 0;
    for (target, kind) in &targets {
        for (name, r) in check_special_output(&s0, target, kind) {
            failures.check(&name, r);
            n += 1;
        }
    }
    failures.finish(n);
}

/// `/dev/null` as an output is refused and left a character device.
#[cfg(unix)]
#[test]
fn dev_null_as_an_output_is_refused_and_left_alone() {
    let s0 = setup();
    let null = Path::new("/dev/null");
    assert_eq!(kind_of(null), "a character device");
    let mut failures = Failures::default();
    let mut n = 0;
    for (name, r) in check_special_output(&s0, null, "a character device") {
        failures.check(&name, r);
        n += 1;
    }
    failures.finish(n);
    assert_eq!(
        kind_of(null),
        "a character device",
        "/dev/null was replaced"
    );
}

/// `--stats-json` writes straight into its file, so /dev/stdout and a FIFO work (and are not
/// replaced).
#[cfg(unix)]
#[test]
fn stats_json_writes_through_to_dev_stdout_and_a_fifo() {
    let s0 = setup();
    let png = s(&s0.output.join("img.png"));
    let out = run_ok(&[
        "render",
        &s(&s0.store),
        "-o",
        &png,
        "--size",
        "8x8",
        "--stats-json",
        "/dev/stdout",
    ]);
    let st: serde_json::Value =
        serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("not JSON: {e}\n{out}"));
    assert_eq!(st["width"], 8, "{st:#}");

    let fifo = s0.input.join("stats.fifo");
    mkfifo(&fifo);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo))
    };
    let out = run_with(
        &strings(&[
            "render",
            &s(&s0.store),
            "-o",
            &png,
            "--size",
            "8x6",
            "--stats-json",
            &s(&fifo),
        ]),
        Stdio::piped(),
        Duration::from_secs(30),
    );
    {
        // Release the reader if brickcast never opened the FIFO (non-blocking: with the
        // reader gone already this fails at once instead of waiting).
        use std::os::unix::fs::OpenOptionsExt;
        let _ = File::options()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&fifo);
    }
    let text = reader.join().unwrap().unwrap();
    assert!(out.status.success(), "{out}");
    let st: serde_json::Value = serde_json::from_str(&text).expect("stats through the FIFO");
    assert_eq!(st["height"], 6, "{st:#}");
    assert_eq!(kind_of(&fifo), "a FIFO");
}

// ---------------------------------------------------------------------------------------------
// Transfer-function files
// ---------------------------------------------------------------------------------------------

/// A transfer-function file must be a regular file of at most 1 MiB: /dev/zero and a FIFO are
/// refused at once (not read without end, not waited on), a file one byte over the cap is
/// refused, and one at the cap is read.
#[cfg(unix)]
#[test]
fn transfer_function_files_must_be_small_regular_files() {
    let s0 = setup();
    let png = s(&s0.output.join("img.png"));
    let fifo = s0.input.join("map.tf");
    mkfifo(&fifo);
    const CAP: usize = 1 << 20;
    let mut at_cap = String::from("0 0\n1 1\n");
    at_cap.push_str(&"#".repeat(CAP - at_cap.len()));
    let fits = write(&s0.input, "fits.tf", &at_cap);
    at_cap.push('#');
    let over = write(&s0.input, "over.tf", &at_cap);
    let render = |tf: &Path| {
        strings(&[
            "render",
            &s(&s0.store),
            "-o",
            &png,
            "--size",
            "8x8",
            "--tf",
            &s(tf),
        ])
    };
    let cases: [(&Path, Vec<&str>); 3] = [
        (
            Path::new("/dev/zero"),
            vec!["a character device", "not a regular file"],
        ),
        (&fifo, vec!["a FIFO", "not a regular file"]),
        (&over, vec!["larger than 1024 KiB"]),
    ];
    let mut failures = Failures::default();
    for (tf, want) in &cases {
        let tfs = s(tf);
        let mut want = want.clone();
        want.extend([tfs.as_str(), "transfer function"]);
        let out = run_with(&render(tf), Stdio::piped(), Duration::from_secs(20));
        failures.check(&tfs, check_short_failure(&out, &want, &s0.output));
    }
    failures.finish(cases.len());
    run_ok(&render(&fits));
    assert!(s0.output.join("img.png").is_file());
}
