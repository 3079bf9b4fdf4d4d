//! SIGTERM and SIGHUP (what `timeout`, `kill`, systemd and `docker stop` send) end `convert`,
//! `generate` and `export` as Ctrl-C does: exit 128 + N, one line naming the signal, no output
//! and no temporary left. And what a writer that could not clean up (SIGKILL) leaves beside
//! its output is removed by the next writer of the same output, while a running writer's
//! temporary is kept (`brickcast_store::AtomicFile` gives the rule: the writer's lock).
//!
//! Every signal is sent at a point the test controls: the process stopped once it catches the
//! signals, or an export blocked reading a store from this test's HTTP server, which answers
//! brick data only when the test opens its gate (so exports are interrupted mid-write, with
//! their temporary directory there, however fast they would otherwise be).

mod common;
mod signals_common;

use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};

use common::*;
use signals_common::{
    check_exit, exit_output, partials, pending, send, signal_while_stopped, start_catching,
    wait_for, Sig, INTERRUPTS,
};

/// Holds brick reads until the test opens it.
#[derive(Default)]
struct Gate {
    open: Mutex<bool>,
    cv: Condvar,
    /// Requests that reached the gate (held or let through).
    reached: AtomicUsize,
}

impl Gate {
    fn pass(&self) {
        self.reached.fetch_add(1, Ordering::SeqCst);
        let mut open = self.open.lock().unwrap();
        while !*open {
            open = self.cv.wait(open).unwrap();
        }
    }

    fn open(&self) {
        *self.open.lock().unwrap() = true;
        self.cv.notify_all();
    }

    fn reached(&self) -> usize {
        self.reached.load(Ordering::SeqCst)
    }
}

/// Serves `bytes` (a store) at `http://127.0.0.1:PORT/s.bcs` with range requests: the header,
/// level table and index at once, brick data (from `data_offset` on) only through `gate`.
fn serve_gated(bytes: Vec<u8>) -> (String, Arc<Gate>) {
    let data_offset = u64_at(&bytes, 128);
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/s.bcs", listener.local_addr().unwrap());
    let gate = Arc::new(Gate::default());
    let (bytes, g) = (Arc::new(bytes), gate.clone());
    std::thread::spawn(move || {
        for conn in listener.incoming() {
            let Ok(conn) = conn else { continue };
            let (bytes, g) = (bytes.clone(), g.clone());
            std::thread::spawn(move || {
                let _ = answer(conn, &bytes, &g, data_offset);
            });
        }
    });
    (url, gate)
}

/// Answers the range requests of one connection until it closes.
fn answer(conn: TcpStream, bytes: &[u8], gate: &Gate, data_offset: u64) -> std::io::Result<()> {
    let mut input = BufReader::new(conn.try_clone()?);
    conn.set_nodelay(true)?;
    let mut out = conn;
    let len = bytes.len() as u64;
    loop {
        let mut line = String::new();
        if input.read_line(&mut line)? == 0 {
            return Ok(());
        }
        let mut range = (0, len - 1);
        loop {
            let mut h = String::new();
            if input.read_line(&mut h)? == 0 {
                return Ok(());
            }
            let h = h.trim_end().to_ascii_lowercase();
            if h.is_empty() {
                break;
            }
            if let Some((a, b)) = h
                .strip_prefix("range: bytes=")
                .and_then(|r| r.split_once('-'))
            {
                range = (a.parse().unwrap(), b.parse().unwrap());
            }
        }
        let (a, b) = (range.0, range.1.min(len - 1));
        if a >= data_offset {
            gate.pass();
        }
        // One write per answer (small writes would wait on delayed ACKs).
        let mut answer = format!(
            "HTTP/1.1 206 Partial Content\r\nContent-Length: {}\r\n\
             Content-Range: bytes {a}-{b}/{len}\r\n\r\n",
            b - a + 1
        )
        .into_bytes();
        answer.extend_from_slice(&bytes[a as usize..=b as usize]);
        out.write_all(&answer)?;
    }
}

/// A store of 64³ voxels in 16³ bricks (several chunk rows per level to export).
fn small_store(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("s.bcs");
    generate(&p, [64, 64, 64], 16);
    p
}

/// What a test run of `brickcast ARGS` printed, for messages.
fn show(args: &[String], out: &std::process::Output) -> String {
    format!(
        "brickcast {}\nexit: {:?}\nstderr: {}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn sigterm_and_sighup_stop_an_export_mid_write_and_leave_nothing() {
    let c = Case::new();
    let store = small_store(&c.input);
    let bytes = fs::read(&store).unwrap();
    for sig in INTERRUPTS {
        let (url, gate) = serve_gated(bytes.clone());
        let zarr = c.out("out.zarr");
        let a = strings(&["export", &url, "-o", &s(&zarr)]);
        let mut child = start_catching(bin(), &a);
        // Its temporary directory exists and it waits for brick data: mid-export.
        let ready = wait_for(&mut child, "export blocked on brick data", || {
            gate.reached() > 0 && !partials(&c.output).is_empty()
        });
        assert!(ready.is_ok(), "export ended before {}", sig.name());
        send(child.id(), sig);
        // Its handler has run (so the flag the export checks is set) before anything more
        // arrives for it to write.
        let pid = child.id();
        let handled = wait_for(&mut child, "the signal handled", || !pending(pid, sig));
        assert!(handled.is_ok(), "exited before the gate opened");
        gate.open();
        let out = exit_output(child, &a);
        let ctx = show(&a, &out);
        check_exit(&out, sig, &ctx);
        assert!(entries(&c.output).is_empty(), "left behind\n{ctx}");
    }
}

/// `generate` (as `convert` in faults.rs): stopped once it catches the signals, the signal
/// made pending, handled when it continues, before it can go on. (The volume is large enough,
/// over half a second of work, that it is still running when the test sees its handlers.)
#[test]
fn ctrl_c_sigterm_and_sighup_stop_generate_and_leave_nothing() {
    let c = Case::new();
    let out_store = c.out("out.bcs");
    let a = strings(&[
        "generate",
        "-o",
        &s(&out_store),
        "--dims",
        "256,256,256",
        "--brick",
        "8",
    ]);
    for sig in INTERRUPTS {
        let child = start_catching(bin(), &a);
        signal_while_stopped(&child, sig);
        let out = exit_output(child, &a);
        let ctx = show(&a, &out);
        check_exit(&out, sig, &ctx);
        assert!(entries(&c.output).is_empty(), "left behind\n{ctx}");
    }
}

#[test]
fn a_killed_exports_leftover_is_removed_by_the_next_export_and_a_running_ones_kept() {
    let c = Case::new();
    let store = small_store(&c.input);
    let (url, gate) = serve_gated(fs::read(&store).unwrap());
    let zarr = c.out("out.zarr");
    let a = strings(&["export", &url, "-o", &s(&zarr)]);

    // SIGKILL mid-export: no clean-up runs, the temporary directory stays.
    let mut killed = start_catching(bin(), &a);
    let ready = wait_for(&mut killed, "export blocked on brick data", || {
        gate.reached() > 0 && !partials(&c.output).is_empty()
    });
    assert!(ready.is_ok(), "export ended before SIGKILL");
    send(killed.id(), Sig::Kill);
    let out = exit_output(killed, &a);
    assert_eq!(out.status.code(), None, "{}", show(&a, &out));
    let left = partials(&c.output);
    assert_eq!(left.len(), 1, "{left:?}");
    let dead = c.output.join(&left[0]);
    assert!(dead.is_dir(), "{left:?}");

    // The next export of the same output removes it before it starts its own.
    let reached = gate.reached();
    let mut running = start_catching(bin(), &a);
    let ready = wait_for(&mut running, "second export blocked on brick data", || {
        gate.reached() > reached && partials(&c.output).iter().all(|p| *p != left[0])
    });
    assert!(ready.is_ok(), "export ended before the test");
    assert!(
        !dead.exists(),
        "the killed export's leftover is still there"
    );
    let live = partials(&c.output);
    assert_eq!(live.len(), 1, "{live:?}");

    // A third export of the same output, while the second runs: it keeps the second's
    // temporary (its writer holds the lock) and writes the output.
    let out = run_ok(&["export", &s(&store), "-o", &s(&zarr)]);
    assert!(zarr.join("zarr.json").is_file(), "{out}");
    assert_eq!(partials(&c.output), live, "the running export's temporary");
    assert!(running.try_wait().unwrap().is_none(), "second export ended");

    // The second then finds its output made meanwhile: refused, its temporary removed.
    gate.open();
    let out = exit_output(running, &a);
    let ctx = show(&a, &out);
    assert_eq!(out.status.code(), Some(1), "{ctx}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("exists"),
        "{ctx}"
    );
    assert!(partials(&c.output).is_empty(), "{ctx}");
}

#[test]
fn stale_store_temporaries_go_and_a_live_writers_stays() {
    let c = Case::new();
    let out_store = c.out("out.bcs");
    let d = &c.output;
    // What killed writers leave (nobody holds their lock), one of each kind.
    let dead_file = d.join(".out.bcs.dead00.locked.partial");
    let dead_dir = d.join(".out.bcs.dead01.locked.partial");
    fs::write(&dead_file, b"half a store").unwrap();
    fs::create_dir(&dead_dir).unwrap();
    fs::write(dead_dir.join("0"), b"x").unwrap();
    // A live writer's: its lock held, by this test.
    let live = d.join(".out.bcs.live00.locked.partial");
    fs::write(&live, b"being written").unwrap();
    let lock = fs::File::open(&live).unwrap();
    lock.lock().unwrap();
    // Not of this name form, or another output's: never touched.
    let other = [
        ".out.bcs.abc123.partial",
        ".other.bcs.dead02.locked.partial",
    ];
    for o in other {
        fs::write(d.join(o), b"keep").unwrap();
    }
    let mut want: Vec<String> = other.iter().map(|o| o.to_string()).collect();
    want.push(".out.bcs.live00.locked.partial".into());
    want.sort();

    run_ok(&["generate", "-o", &s(&out_store), "--dims", "32,32,32"]);
    assert!(!dead_file.exists() && !dead_dir.exists());
    assert_eq!(partials(d), want);
    assert_eq!(fs::read(&live).unwrap(), b"being written");

    // Once its writer is gone, the next conversion to that output removes it too.
    drop(lock);
    let raw = write(&c.input, "v.raw", noise(32 * 32 * 32, 3));
    run_ok(&[
        "convert",
        &s(&raw),
        "-o",
        &s(&out_store),
        "--dims",
        "32,32,32",
        "--dtype",
        "u8",
    ]);
    want.retain(|n| !n.contains("live00"));
    assert_eq!(partials(d), want);
}
