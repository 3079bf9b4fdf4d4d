//! `brickcast serve`: the command line every exact frame carries renders that frame bit for
//! bit; the URL it prints carries the token the server requires; Ctrl-C stops it cleanly;
//! bad stores fail with one line; other addresses than loopback warn.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use brickcast_exec::{CancelToken, Renderer, SessionOptions};
use brickcast_server::{check, presets, RenderMessage, StoreFacts};
use brickcast_store::{write_store_file, Phantom, Store, VoxelType, WriteOptions};
use common::*;

fn store(dir: &Path, halo: u32) -> PathBuf {
    let p = dir.join(format!("halo {halo}.bcs"));
    write_store_file(
        &p,
        &mut Phantom::new([48, 40, 36], VoxelType::U16, 11),
        WriteOptions {
            brick: 16,
            halo,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    p
}

#[test]
fn every_exact_frames_command_renders_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = store(dir.path(), 2);
    let tf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/examples/phantom-u16.tf");
    let presets = presets(std::slice::from_ref(&tf)).unwrap();
    let s = Store::open(&path).unwrap();
    let facts = [StoreFacts {
        path: std::fs::canonicalize(&path).unwrap().display().to_string(),
        levels: s.level_count(),
        halo: 2,
        channels: 1,
    }];
    let renderer = Renderer::new(s, SessionOptions::default()).unwrap();
    let base = serde_json::json!({
        "type": "render", "id": 1, "store": 0, "interactive": false,
        "camera": {"view": [0.1, -0.7, 0.3], "up": [0, 0, 1], "width": 61, "height": 47,
                   "zoom": 1.3, "step": 0.75},
        "tf": {"preset": "phantom-u16.tf", "range": [0, 4095], "opacity": 1},
        "compositing": "ea", "shading": false, "level": 0,
    });
    let variants: Vec<(&str, serde_json::Value)> = vec![
        ("file preset", serde_json::json!({})),
        (
            "scaled opacity",
            serde_json::json!({"tf": {"preset": "phantom-u16.tf", "range": [0, 4095], "opacity": 2.7}}),
        ),
        (
            "named map scaled",
            serde_json::json!({"tf": {"preset": "viridis", "range": [113.7, 3000.25], "opacity": 0.3}}),
        ),
        (
            "linear",
            serde_json::json!({"tf": {"preset": "linear", "range": [0, 4095], "opacity": 1}}),
        ),
        (
            "mip, crop, focus",
            serde_json::json!({"compositing": "mip",
            "camera": {"view": [0.31, 0.2, -0.93], "up": [0, 1, 0], "width": 50, "height": 50,
                       "zoom": 2.1, "step": 1, "focus": [20.5, 18.25, 10.0], "crop": [3, 40, 0, 30, 5, 35]}}),
        ),
        (
            "shading, level 1, perspective",
            serde_json::json!({"shading": true, "level": 1,
            "camera": {"view": [1, 1, 1], "up": [0, 0, 1], "width": 40, "height": 52,
                       "zoom": 0.9, "step": 1, "perspective": 35.5}}),
        ),
        (
            "background",
            serde_json::json!({"background": [0.1, 0.2, 0.3]}),
        ),
    ];
    for (name, over) in variants {
        let mut m = base.clone();
        for (k, v) in over.as_object().unwrap() {
            m[k] = v.clone();
        }
        let msg: RenderMessage = serde_json::from_value(m).unwrap();
        let c = check(&msg, &facts, &presets).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (image, _) = renderer.render(&c.frame, &CancelToken::new()).unwrap();
        let served = brickcast_server::png(&image).unwrap();
        let work = tempfile::tempdir().unwrap();
        let bin_dir = Path::new(bin()).parent().unwrap();
        let out = Command::new("bash")
            .args(["-c", &c.command])
            .current_dir(work.path())
            .env(
                "PATH",
                format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap()),
            )
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}\n{}",
            c.command,
            String::from_utf8_lossy(&out.stderr)
        );
        let cli = std::fs::read(work.path().join(brickcast_server::PNG_FILE)).unwrap();
        assert!(
            cli == served,
            "{name}: the command's PNG differs\n{}",
            c.command
        );
    }
}

/// Status code of `GET path` at `addr`.
fn get(addr: &str, path: &str) -> u16 {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    text[9..12].parse().unwrap()
}

fn wait_exit(child: &mut std::process::Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Some(st) = child.try_wait().unwrap() {
            return Some(st);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    None
}

/// Starts `brickcast serve ARGS`, returns the child, the URL it printed and its stderr so far.
fn serve(args: &[String]) -> (std::process::Child, String) {
    let mut child = Command::new(bin())
        .arg("serve")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .to_string();
    (child, url)
}

#[test]
fn the_printed_url_carries_the_token_and_ctrl_c_stops_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let path = store(dir.path(), 1);
    let (mut child, url) = serve(&[
        s(&path),
        "--port".into(),
        "0".into(),
        "--threads".into(),
        "1".into(),
    ]);
    let rest = url.strip_prefix("http://").unwrap();
    let (addr, query) = rest.split_once("/?").unwrap();
    assert!(addr.starts_with("127.0.0.1:"), "{url}");
    let token = query.strip_prefix("token=").unwrap();
    assert_eq!(token.len(), 32);
    assert_eq!(get(addr, &format!("/?{query}")), 200);
    assert_eq!(get(addr, "/"), 401);
    assert_eq!(get(addr, "/?token=00000000000000000000000000000000"), 403);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let status =
        wait_exit(&mut child, Duration::from_secs(10)).expect("exit within 10 s of SIGINT");
    assert_eq!(status.code(), Some(0));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        std::net::TcpStream::connect(addr).is_err(),
        "still listening"
    );
}

#[test]
fn other_addresses_warn_and_bad_stores_fail_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = store(dir.path(), 1);
    let (mut child, url) = serve(&[s(&path), "--bind".into(), "0.0.0.0".into()]);
    assert!(url.starts_with("http://0.0.0.0:"), "{url}");
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let status = wait_exit(&mut child, Duration::from_secs(10)).expect("exit after SIGINT");
    assert_eq!(status.code(), Some(0));
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("warning: listening on 0.0.0.0"), "{err}");

    let missing = dir.path().join("missing.bcs");
    let out = run(&["serve", &s(&missing)]);
    check_failure(&out, &["missing.bcs"]).unwrap();
    let not_a_store = dir.path().join("x.bcs");
    std::fs::write(&not_a_store, b"not a store").unwrap();
    let out = run(&["serve", &s(&path), &s(&not_a_store)]);
    check_failure(&out, &["x.bcs"]).unwrap();
    // The store error names the file once; a directory (an OME-Zarr image, a DICOM series)
    // says how to get a store.
    let msg = out.stderr.clone();
    assert_eq!(msg.matches("x.bcs").count(), 1, "{msg}");
    let zarr = dir.path().join("image.zarr");
    std::fs::create_dir(&zarr).unwrap();
    let out = run(&["serve", &s(&zarr)]);
    check_failure(&out, &["image.zarr", "is a directory", "brickcast convert"]).unwrap();
    let msg = out.stderr.clone();
    assert_eq!(msg.matches("image.zarr: ").count(), 1, "{msg}");
    let bad_tf = dir.path().join("bad.tf");
    std::fs::write(&bad_tf, b"0.5 2 0\n").unwrap();
    let out = run(&["serve", &s(&path), "--tf", &s(&bad_tf)]);
    check_failure(&out, &["bad.tf"]).unwrap();
    let out = run(&["serve"]);
    assert_eq!(out.status.code(), Some(2), "{out}");
}
