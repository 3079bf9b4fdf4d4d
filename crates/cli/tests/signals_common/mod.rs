//! What the interrupt tests share (`faults.rs`, `orbit.rs`, `signals.rs`): the three signals
//! that end a command like Ctrl-C, sending them, and waiting for points the test controls —
//! the handlers installed, a file open in the child, a file beside the output — by polling
//! with a hang limit, never by sleeping a guessed time.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// How long a wait for an event may take before the test calls it a hang.
pub const HANG: Duration = Duration::from_secs(20);

/// A signal that interrupts a command (or one the tests use to pause it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sig {
    Int,
    Term,
    Hup,
    Stop,
    Cont,
    Kill,
}

/// The signals that must end a command like Ctrl-C.
pub const INTERRUPTS: [Sig; 3] = [Sig::Int, Sig::Term, Sig::Hup];

impl Sig {
    pub fn number(self) -> i32 {
        match self {
            Sig::Int => libc::SIGINT,
            Sig::Term => libc::SIGTERM,
            Sig::Hup => libc::SIGHUP,
            Sig::Stop => libc::SIGSTOP,
            Sig::Cont => libc::SIGCONT,
            Sig::Kill => libc::SIGKILL,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Sig::Int => "SIGINT",
            Sig::Term => "SIGTERM",
            Sig::Hup => "SIGHUP",
            Sig::Stop => "SIGSTOP",
            Sig::Cont => "SIGCONT",
            Sig::Kill => "SIGKILL",
        }
    }

    /// The exit code of a command this signal interrupted: 128 + its number.
    pub fn exit_code(self) -> i32 {
        128 + self.number()
    }
}

/// Sends `sig` to process `pid`.
pub fn send(pid: u32, sig: Sig) {
    let pid = libc::pid_t::try_from(pid).expect("a pid");
    // SAFETY: kill(2) takes plain integers and touches no memory of this process.
    let r = unsafe { libc::kill(pid, sig.number()) };
    assert_eq!(
        r,
        0,
        "kill -{} {pid}: {}",
        sig.name(),
        std::io::Error::last_os_error()
    );
}

/// Whether process `pid` has installed its handlers for SIGINT, SIGTERM and SIGHUP, every one
/// of them: `SigCgt` in /proc has the three bits, and its thread named `signals` (which
/// cancels renders) exists — started only once every handler is in place (the bits alone
/// appear with the first handler of each signal).
pub fn catches_interrupts(pid: u32) -> bool {
    let Ok(st) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    let caught = st
        .lines()
        .find_map(|l| l.strip_prefix("SigCgt:"))
        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        .is_some_and(|m| INTERRUPTS.iter().all(|s| m & (1 << (s.number() - 1)) != 0));
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return false;
    };
    caught
        && tasks.flatten().any(|t| {
            std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == "signals")
        })
}

/// Whether `sig`, sent to process `pid`, is still pending (not yet taken by a thread to run
/// its handler): `ShdPnd` in /proc.
pub fn pending(pid: u32, sig: Sig) -> bool {
    let Ok(st) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    st.lines()
        .find_map(|l| l.strip_prefix("ShdPnd:"))
        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        .is_some_and(|m| m & (1 << (sig.number() - 1)) != 0)
}

/// Whether process `pid` has `path` open.
pub fn has_open(pid: u32, path: &Path) -> bool {
    let Ok(want) = path.canonicalize() else {
        return false;
    };
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.flatten()
        .any(|fd| std::fs::read_link(fd.path()).is_ok_and(|p| p == want))
}

/// The temporaries (`*.partial`) in `dir`, by name.
pub fn partials(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    v.sort();
    v
}

/// `brickcast ARGS` started with stdout and stderr piped.
pub fn spawn(bin: &str, args: &[String]) -> Child {
    Command::new(bin)
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {bin}: {e}"))
}

/// Polls `ready` until it holds, while `child` runs; `Err` with the child's output if it
/// exits first. Panics (after killing the child) if neither happens within [`HANG`].
pub fn wait_for(child: &mut Child, what: &str, mut ready: impl FnMut() -> bool) -> Result<(), ()> {
    let t = Instant::now();
    loop {
        if ready() {
            return Ok(());
        }
        if child.try_wait().unwrap().is_some() {
            return Err(());
        }
        if t.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: not within {HANG:?} (hang?)");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// `brickcast ARGS` started, once it catches SIGINT, SIGTERM and SIGHUP; panics with its
/// output if it exits first.
pub fn start_catching(bin: &str, args: &[String]) -> Child {
    let mut child = spawn(bin, args);
    let pid = child.id();
    if wait_for(&mut child, "signal handlers", || catches_interrupts(pid)).is_err() {
        let out = child.wait_with_output().unwrap();
        panic!(
            "exited before it caught the interrupts: brickcast {}\n{:?}\n{}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    child
}

fn wait_timeout(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Some(st) = child.try_wait().unwrap() {
            return Some(st);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

/// Waits (at most [`HANG`]) for `child` to exit and returns its output.
pub fn exit_output(mut child: Child, args: &[String]) -> Output {
    if wait_timeout(&mut child, HANG).is_none() {
        let _ = child.kill();
        let _ = child.wait();
        panic!(
            "did not exit within {HANG:?} (hang?): brickcast {}",
            args.join(" ")
        );
    }
    child.wait_with_output().unwrap()
}

/// Pauses `child` (SIGSTOP), makes `sig` pending, and continues it (SIGCONT): the signal is
/// handled at the point where the child stood, before it can go on.
pub fn signal_while_stopped(child: &Child, sig: Sig) {
    for s in [Sig::Stop, sig, Sig::Cont] {
        send(child.id(), s);
    }
}

/// The interrupt contract: exit 128 + N, and one line on stderr (besides `convert`'s
/// announcement) naming the signal.
pub fn check_exit(out: &Output, sig: Sig, ctx: &str) {
    assert_eq!(
        out.status.code(),
        Some(sig.exit_code()),
        "exit code after {}\n{ctx}",
        sig.name()
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !(l.trim().is_empty() || l.starts_with("converting ")))
        .collect();
    assert_eq!(lines.len(), 1, "expected one line on stderr\n{ctx}");
    let want = format!(
        "brickcast: error: interrupted by {}; nothing was written",
        sig.name()
    );
    assert_eq!(lines[0], want, "message\n{ctx}");
}

/// `dir`'s entries whose names contain `.partial`.
pub fn leftovers(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains(".partial"))
        .collect()
}
