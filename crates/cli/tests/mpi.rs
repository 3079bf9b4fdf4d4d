//! `mpirun -n N brickcast render|orbit|serve …` (feature `mpi`), end to end: the binary under
//! Open MPI's or MPICH's launcher, oversubscribed on this machine. One rank gives the
//! one-process PNG and `.npy` byte for byte; 2, 3, 4 and 8 ranks every 8-bit value within ±1
//! of it, orthographic and perspective, skipping on and off; a corrupt brick or a missing
//! store ends the job with one line naming the rank, a non-zero exit and no image. An orbit
//! over 1 and 2 ranks gives the one-process frames (byte for byte, within ±1), each rank
//! keeping its region's bricks cached; `serve` over 2 ranks answers a viewer's requests with
//! the frames of their command lines (within ±1), a superseded request is cancelled or
//! answered, and SIGTERM ends every rank. The tests need `mpirun`, so they
//! are ignored by a plain `cargo test`: `scripts/test-all.sh` runs them (§ mpi suite) with
//! `cargo test -p brickcast --features mpi --test mpi -- --ignored`.

#![cfg(feature = "mpi")]

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// `mpirun -n N brickcast ARGS` with the flags a test machine needs: `--oversubscribe` (more
/// ranks than cores) and, as root (containers, CI), `--allow-run-as-root`.
fn mpirun_command(n: usize, args: &[String]) -> Command {
    let mut cmd = Command::new("mpirun");
    // SAFETY: geteuid has no preconditions and cannot fail.
    if unsafe { libc::geteuid() } == 0 {
        cmd.arg("--allow-run-as-root");
    }
    cmd.args(["--oversubscribe", "-n", &n.to_string(), bin()])
        .args(args);
    cmd
}

/// [`mpirun_command`] run to its end.
fn mpirun(n: usize, args: &[String]) -> Out {
    let out = mpirun_command(n, args)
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
    let cases: [(&str, &[&str]); 7] = [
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
        (
            "minip perspective",
            &[
                "--view",
                "0.5,-1,0.2",
                "--perspective",
                "35",
                "--compositing",
                "minip",
            ],
        ),
        (
            "average",
            &["--view", "-1,0.4,0.3", "--compositing", "average"],
        ),
        (
            "attenuated-mip",
            &["--view", "0.3,0.2,-1", "--compositing", "attenuated-mip"],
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
        .chain(&["--frames", "2", "--size", "16x16", "--dims", "32,32,32"])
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
    assert!(ours[0].contains("convert a raw volume"), "{out}");
    assert!(!dir.path().join("o.gif").exists(), "{out}");
    for (extra, want) in [
        (&["--progressive"][..], "--progressive"),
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

/// The largest difference between two PNGs' 8-bit values (same shape and colour type).
fn png_worst(a: &Png, b: &Png) -> i32 {
    assert_eq!((a.width, a.height, a.color), (b.width, b.height, b.color));
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| (*x as i32 - *y as i32).abs())
        .max()
        .unwrap_or(0)
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn an_orbit_over_ranks_is_the_one_process_orbit_with_bricks_kept() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [70, 60, 52], 16);
    let frames = 5;
    let orbit = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["orbit", &s(&store), "-o", &s(out)]
            .iter()
            .map(|x| x.to_string())
            .collect();
        a.extend(
            [
                "--frames",
                &frames.to_string(),
                "--size",
                "64x48",
                "--tf",
                "bone",
                "--threads",
                "1",
                "--view",
                "0.3,-0.2,1",
                "--axis",
                "0.2,1,0.1",
            ]
            .iter()
            .chain(extra)
            .map(|x| x.to_string()),
        );
        a
    };
    // Which bricks occlusion skips depends on when rays terminate, and a brick hidden in one
    // frame may show in the next: without occlusion skipping the bricks a frame reads are
    // fixed (transparent ones are never read), and every later frame reads none.
    for extra in [
        &["--no-occlusion"][..],
        &["--perspective", "40", "--no-skip"][..],
    ] {
        let one = dir.path().join("one");
        let _ = std::fs::remove_dir_all(&one);
        let plain = run_ok(&orbit(&one, extra));
        for n in [1usize, 2, 3] {
            let got = dir.path().join(format!("n{n}"));
            let _ = std::fs::remove_dir_all(&got);
            let stats = dir.path().join(format!("n{n}.json"));
            let mut args = orbit(&got, extra);
            args.extend(["--stats-json".to_string(), s(&stats)]);
            let out = mpirun(n, &args);
            assert!(out.status.success(), "{extra:?}, {n} ranks\n{out}");
            // The same views, printed as `orbit` prints them.
            let views = |text: &str| -> Vec<String> {
                text.lines()
                    .filter(|l| l.starts_with("frame "))
                    .map(str::to_string)
                    .collect()
            };
            assert_eq!(views(&out.stdout), views(&plain.stdout), "{n} ranks");
            assert_eq!(views(&out.stdout).len(), frames);
            for i in 0..frames {
                let name = format!("frame-{i:04}.png");
                let (a, b) = (got.join(&name), one.join(&name));
                if n == 1 {
                    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
                }
                let w = png_worst(&read_png(&a), &read_png(&b));
                assert!(w <= 1, "{extra:?}, {n} ranks, frame {i}: differs by {w}");
            }
            let json: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
            let per_frame = json.as_array().expect("one object per frame");
            assert_eq!(per_frame.len(), frames);
            let read = |f: &serde_json::Value| f["bytes_read"].as_u64().unwrap();
            assert!(read(&per_frame[0]) > 0);
            for (i, f) in per_frame.iter().enumerate() {
                assert_eq!(f["frame"].as_u64(), Some(i as u64));
                assert_eq!(f["per_rank"].as_array().unwrap().len(), n);
                // Each rank keeps its renderer and the default budget holds the whole store:
                // no brick is read twice.
                if i > 0 {
                    assert_eq!(read(f), 0, "{n} ranks, frame {i} read bricks again");
                }
            }
        }
    }
}

/// Waits for `child` (an `mpirun`) to end, failing the test if it still runs `secs` seconds
/// later (a hang, not a timing bound: the job ends within about a second); returns its status
/// and its standard error.
fn ended_within(
    child: &mut std::process::Child,
    secs: u64,
    after: &str,
) -> (std::process::ExitStatus, String) {
    let t = std::time::Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t.elapsed().as_secs() < secs,
            "the job still runs {secs} s {after}"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    (status, err)
}

/// `mpirun -n N brickcast serve ARGS` started, with the URL rank 0 printed.
fn mpirun_serve(n: usize, args: &[String]) -> (std::process::Child, String) {
    use std::io::BufRead;
    let mut all = vec!["serve".to_string()];
    all.extend_from_slice(args);
    let mut child = mpirun_command(n, &all)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mpirun");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .to_string();
    (child, url)
}

type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// The next reply to a request: its id, and the frame's header and image bytes (binary) or the
/// reply's type (text).
fn next_reply(ws: &mut Socket) -> (u64, Result<(serde_json::Value, Vec<u8>), String>) {
    loop {
        match ws.read().expect("a reply") {
            tungstenite::Message::Binary(b) => {
                let n = u32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
                let head: serde_json::Value = serde_json::from_slice(&b[4..4 + n]).unwrap();
                let id = head["id"].as_u64().unwrap();
                return (id, Ok((head, b[4 + n..].to_vec())));
            }
            tungstenite::Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                match v["type"].as_str() {
                    Some("hello") => continue,
                    Some(kind) => return (v["id"].as_u64().unwrap_or(0), Err(kind.to_string())),
                    None => panic!("a reply without a type: {t}"),
                }
            }
            _ => continue,
        }
    }
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn serve_over_two_ranks_answers_with_the_frames_of_their_command_lines() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [70, 60, 52], 16);
    let (mut child, url) = mpirun_serve(
        2,
        &[
            s(&store),
            "--port".into(),
            "0".into(),
            "--threads".into(),
            "1".into(),
        ],
    );
    let rest = url.strip_prefix("http://").unwrap();
    let (addr, query) = rest.split_once("/?").unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws?{query}")).expect("connect");
    let request = |id: u64, view: [f64; 3], interactive: bool| {
        serde_json::json!({
            "type": "render", "id": id, "store": 0, "interactive": interactive,
            "camera": {"view": view, "up": [0, 1, 0], "width": 72, "height": 56,
                       "zoom": 1.1, "step": 1},
            "tf": {"preset": "bone", "range": [0, 255], "opacity": 1},
            "compositing": "ea", "shading": false, "level": 0,
        })
        .to_string()
    };
    let send = |ws: &mut Socket, text: String| {
        ws.send(tungstenite::Message::Text(text.into())).unwrap();
    };
    // Exact frames: each the PNG its own command line writes in one process, within ±1.
    for (id, view) in [(1, [0.3, -0.5, 1.0]), (2, [-1.0, 0.2, 0.4])] {
        send(&mut ws, request(id, view, false));
        let (got, reply) = next_reply(&mut ws);
        assert_eq!(got, id);
        let (head, png) = reply.unwrap_or_else(|kind| panic!("request {id}: {kind}"));
        assert_eq!(head["format"], "png");
        let served = dir.path().join(format!("served{id}.png"));
        std::fs::write(&served, &png).unwrap();
        let command = head["command"]
            .as_str()
            .expect("an exact frame's command line");
        let bindir = Path::new(bin()).parent().unwrap();
        let path = format!(
            "{}:{}",
            bindir.display(),
            std::env::var("PATH").unwrap_or_default()
        );
        let st = Command::new("sh")
            .args(["-c", command])
            .current_dir(dir.path())
            .env("PATH", path)
            .status()
            .unwrap();
        assert!(st.success(), "{command}");
        let alone = read_png(&dir.path().join(brickcast_server_png()));
        let w = png_worst(&read_png(&served), &alone);
        assert!(w <= 1, "request {id}: differs by {w} from `{command}`");
    }
    // A request superseded by the next is cancelled on every rank or answered; the newest is
    // always answered with its frame, and both get exactly one reply.
    send(&mut ws, request(3, [1.0, 1.0, 1.0], false));
    send(&mut ws, request(4, [0.0, 0.0, -1.0], false));
    let mut replies = std::collections::BTreeMap::new();
    while replies.len() < 2 {
        let (id, r) = next_reply(&mut ws);
        assert!(
            replies.insert(id, r.map(|_| ())).is_none(),
            "two replies to {id}"
        );
    }
    let third = replies[&3]
        .as_ref()
        .map_or_else(|k| k == "cancelled", |_| true);
    assert!(third, "{replies:?}");
    assert_eq!(replies[&4], Ok(()), "{replies:?}");
    // An interactive frame: a coarse JPEG at half the size.
    send(&mut ws, request(5, [0.2, 0.1, 1.0], true));
    let (id, reply) = next_reply(&mut ws);
    let (head, _) = reply.unwrap();
    assert_eq!(
        (id, head["format"].as_str(), head["width"].as_u64()),
        (5, Some("jpeg"), Some(36))
    );
    // SIGTERM to the launcher ends every rank (Open MPI's mpirun forwards it, then kills what
    // is left after a few seconds, and exits 1 either way: its own convention).
    let _ = ws.close(None);
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let (status, err) = ended_within(&mut child, 20, "after SIGTERM");
    assert!(!err.contains("panicked"), "{status:?}\n{err}");
    assert!(!err.contains("brickcast: error"), "{status:?}\n{err}");
    assert!(
        std::net::TcpStream::connect(addr).is_err(),
        "still listening"
    );
}

/// The image a frame's command line writes.
fn brickcast_server_png() -> &'static str {
    brickcast_server::PNG_FILE
}

/// An OME-Zarr image of two channels, the second the first's blob moved along x.
fn two_channel_ome_zarr(dir: &Path) -> std::path::PathBuf {
    let a = Volume::blob([40, 34, 30], [1.0, 1.0, 1.5]);
    let mut b = Volume::blob([40, 34, 30], [1.0, 1.0, 1.5]);
    let n = b.voxels.bytes.len();
    b.voxels.bytes.rotate_left(7 * 2 % n);
    ome_zarr_channels(dir, &[&a, &b])
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn an_ome_zarr_image_of_two_channels_in_place_over_ranks() {
    let dir = tempfile::tempdir().unwrap();
    let image = two_channel_ome_zarr(dir.path());
    let args = |png: &Path| -> Vec<String> {
        ["render", &s(&image), "-o", &s(png), "--channels", "all"]
            .iter()
            .chain(&["--size", "64x56", "--threads", "1", "--view", "0.4,-0.3,1"])
            .map(|x| x.to_string())
            .collect()
    };
    let one = dir.path().join("one.png");
    run_ok(&args(&one));
    let want = read_png(&one);
    assert_eq!(want.color, png::ColorType::Rgba, "two channels make RGBA");
    for n in [1usize, 2, 3] {
        let got = dir.path().join(format!("n{n}.png"));
        let out = mpirun(n, &args(&got));
        assert!(out.status.success(), "{n} ranks\n{out}");
        if n == 1 {
            assert_eq!(std::fs::read(&got).unwrap(), std::fs::read(&one).unwrap());
        }
        let w = png_worst(&read_png(&got), &want);
        assert!(w <= 1, "{n} ranks: differs by {w}");
    }
}

/// Whether process `pid` runs a renderer's pool (its threads are named `brickcast-render…`):
/// then it is past `MPI_Init` and has opened its store.
fn renders(pid: u32) -> bool {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return false;
    };
    tasks.flatten().any(|t| {
        std::fs::read_to_string(t.path().join("comm"))
            .is_ok_and(|c| c.starts_with("brickcast-rend"))
    })
}

/// The pid of the `brickcast` process of rank `rank` whose command line holds `marker`.
fn rank_pid(marker: &str, rank: usize) -> Option<u32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline);
        if !cmdline.contains(marker) || !cmdline.starts_with(bin()) {
            continue;
        }
        let env = std::fs::read(entry.path().join("environ")).unwrap_or_default();
        let want = format!("OMPI_COMM_WORLD_RANK={rank}");
        if env.split(|&b| b == 0).any(|v| v == want.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

#[test]
#[ignore = "needs mpirun: scripts/test-all.sh runs it"]
fn a_killed_rank_ends_the_job_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("p.bcs");
    generate(&store, [40, 36, 32], 16);
    let out = dir.path().join("never.gif");
    // An orbit far too long to end by itself while the test runs.
    let args: Vec<String> = ["orbit", &s(&store), "-o", &s(&out)]
        .iter()
        .chain(&["--frames", "1000000", "--size", "24x24", "--threads", "1"])
        .map(|x| x.to_string())
        .collect();
    let mut child = mpirun_command(3, &args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mpirun");
    let marker = s(&out);
    let t = std::time::Instant::now();
    // Rank 1 once it renders (past MPI's start-up, its store open).
    let victim = loop {
        if let Some(pid) = rank_pid(&marker, 1).filter(|&p| renders(p)) {
            break pid;
        }
        assert!(t.elapsed().as_secs() < 60, "rank 1 never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    // SAFETY: kill has no memory-safety preconditions; the pid is rank 1's brickcast.
    assert_eq!(unsafe { libc::kill(victim as i32, libc::SIGKILL) }, 0);
    let (status, err) = ended_within(&mut child, 30, "after a rank died");
    assert!(!status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "no animation is written\n{err}");
    assert!(
        rank_pid(&marker, 0).is_none() && rank_pid(&marker, 2).is_none(),
        "ranks left"
    );
}
