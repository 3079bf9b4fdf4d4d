//! `brickcast orbit` end to end: every frame is `brickcast render` of the view and up it
//! prints, bit for bit (frame 0 of the plain options); GIF and APNG decode to the frames;
//! MP4 through ffmpeg (when installed) and its absence; bad frame counts, axes and
//! extensions; `--stats-json`; Ctrl-C, SIGTERM and SIGHUP leave nothing behind.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

mod signals_common;
use signals_common::{check_exit, exit_output, has_open, send, start_catching, wait_for, Sig};

/// A small store: 40³ u8 phantom in 16³ bricks.
fn store(dir: &Path) -> PathBuf {
    let p = dir.join("s.bcs");
    generate(&p, [40, 40, 40], 16);
    p
}

fn strings(list: &[&str]) -> Vec<String> {
    list.iter().map(|a| a.to_string()).collect()
}

/// The frames' `--view … --up …` options as `orbit` prints them, in order.
fn frame_options(out: &Out, frames: usize) -> Vec<Vec<String>> {
    let mut all = Vec::new();
    for (i, line) in out.stdout.lines().take(frames).enumerate() {
        let rest = line
            .strip_prefix(&format!("frame {i}: "))
            .unwrap_or_else(|| panic!("line {i} is not frame {i}: {line:?}\n{out}"));
        all.push(rest.split(' ').map(str::to_string).collect());
    }
    assert_eq!(all.len(), frames, "one line per frame\n{out}");
    assert!(
        out.stdout
            .lines()
            .nth(frames)
            .is_some_and(|l| l.starts_with("wrote ")),
        "summary line\n{out}"
    );
    all
}

/// `brickcast orbit STORE -o OUT --frames N` with `base` and `view` options.
fn orbit(store: &Path, out: &Path, frames: usize, base: &[&str], view: &[&str]) -> Out {
    let mut a = strings(&[
        "orbit",
        &s(store),
        "-o",
        &s(out),
        "--frames",
        &frames.to_string(),
    ]);
    a.extend(strings(base));
    a.extend(strings(view));
    run_ok(&a)
}

/// `brickcast render STORE -o OUT` with `base` and `view` options; the PNG's bytes.
fn render(store: &Path, out: &Path, base: &[&str], view: &[String]) -> Vec<u8> {
    let mut a = strings(&["render", &s(store), "-o", &s(out)]);
    a.extend(strings(base));
    a.extend(view.iter().cloned());
    run_ok(&a);
    std::fs::read(out).unwrap()
}

/// The configurations: render options besides the view, the view options, the orbit's own.
const CASES: &[(&[&str], &[&str], &[&str])] = &[
    // Grey, orthographic, the default axis.
    (&["--size", "40x32"], &["--view", "1,0.4,0.2"], &[]),
    // Colour, perspective, a turned view about a world axis, focus off-centre.
    (
        &[
            "--size",
            "33x27",
            "--tf",
            "hot",
            "--perspective",
            "40",
            "--focus",
            "18,20,22",
        ],
        &[
            "--view",
            "0.2,-1,0.3",
            "--up",
            "0,0,1",
            "--azimuth",
            "10",
            "--elevation",
            "25",
        ],
        &["--axis", "1,0,1"],
    ),
];

#[test]
fn every_frame_is_the_render_of_its_printed_view_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    for (c, (base, view, own)) in CASES.iter().enumerate() {
        let frames = 5;
        let out = dir.path().join(format!("frames{c}"));
        let mut opts = base.to_vec();
        opts.extend_from_slice(own);
        let o = orbit(&st, &out, frames, &opts, view);
        let lines = frame_options(&o, frames);
        let plain = render(&st, &dir.path().join("plain.png"), base, &strings(view));
        let frame0 = std::fs::read(out.join("frame-0000.png")).unwrap();
        assert!(frame0 == plain, "case {c}: frame 0 is not the plain render");
        let mut distinct = std::collections::BTreeSet::new();
        for (i, line) in lines.iter().enumerate() {
            let alone = render(&st, &dir.path().join(format!("f{i}.png")), base, line);
            let framed = std::fs::read(out.join(format!("frame-{i:04}.png"))).unwrap();
            assert!(
                alone == framed,
                "case {c}: frame {i} differs from `render {}`",
                line.join(" ")
            );
            distinct.insert(framed);
        }
        assert_eq!(
            distinct.len(),
            frames,
            "case {c}: frames repeat: the view did not turn"
        );
        let names = entries(&out);
        assert_eq!(names.len(), frames, "case {c}: {names:?}");
    }
}

/// The frames of an APNG: every frame's 8-bit pixels.
fn apng_frames(path: &Path) -> (u32, u32, png::ColorType, Vec<Vec<u8>>, (u16, u16)) {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let actl = reader.info().animation_control.expect("an animated PNG");
    let mut frames = Vec::new();
    let mut shape = None;
    let mut delay = None;
    for _ in 0..actl.num_frames {
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let fc = reader.info().frame_control.expect("fcTL");
        assert_eq!((fc.x_offset, fc.y_offset), (0, 0));
        assert_eq!((fc.width, fc.height), (info.width, info.height));
        delay = Some((fc.delay_num, fc.delay_den));
        buf.truncate(info.buffer_size());
        frames.push(buf);
        shape = Some((info.width, info.height, info.color_type));
    }
    let (w, h, c) = shape.unwrap();
    assert_eq!(actl.num_plays, 0, "loops forever");
    (w, h, c, frames, delay.unwrap())
}

/// The frames of a GIF as RGBA, with their delays.
fn gif_frames(path: &Path) -> (u16, u16, Vec<(Vec<u8>, u16)>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (dec.width(), dec.height());
    let mut frames = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.left, f.top, f.width, f.height), (0, 0, w, h));
        frames.push((f.buffer.to_vec(), f.delay));
    }
    (w, h, frames)
}

#[test]
fn gif_and_apng_hold_the_png_frames() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let frames = 4;
    for (c, (base, view, own)) in CASES.iter().enumerate() {
        let mut opts = base.to_vec();
        opts.extend_from_slice(own);
        let pngs = dir.path().join(format!("p{c}"));
        orbit(&st, &pngs, frames, &opts, view);
        let decoded: Vec<Png> = (0..frames)
            .map(|i| read_png(&pngs.join(format!("frame-{i:04}.png"))))
            .collect();
        let (w, h) = (decoded[0].width, decoded[0].height);

        let apng = dir.path().join(format!("a{c}.apng"));
        orbit(&st, &apng, frames, &opts, view);
        let (aw, ah, colour, got, delay) = apng_frames(&apng);
        assert_eq!((aw, ah, colour), (w, h, decoded[0].color), "case {c}");
        assert_eq!(got.len(), frames, "case {c}");
        assert_eq!(delay, (1, 24), "case {c}: 24 fps");
        for (i, (a, p)) in got.iter().zip(&decoded).enumerate() {
            assert!(
                a == &p.pixels,
                "case {c}: APNG frame {i} differs from its PNG"
            );
        }

        let gif = dir.path().join(format!("g{c}.gif"));
        let mut gopts = opts.clone();
        gopts.extend(["--fps", "10"]);
        orbit(&st, &gif, frames, &gopts, view);
        let (gw, gh, got) = gif_frames(&gif);
        assert_eq!((gw as u32, gh as u32), (w, h), "case {c}");
        assert_eq!(got.len(), frames, "case {c}");
        for (i, ((rgba, delay), p)) in got.iter().zip(&decoded).enumerate() {
            assert_eq!(*delay, 10, "case {c}: 10 fps is 10 cs");
            if p.color == png::ColorType::Grayscale {
                // Grey frames are exact: a palette of every grey.
                let grey: Vec<u8> = rgba.chunks_exact(4).map(|q| q[0]).collect();
                assert!(
                    grey == p.pixels,
                    "case {c}: GIF frame {i} differs from its PNG"
                );
            } else {
                // Colour frames are over black and quantised: close to C = colour · alpha.
                let want: Vec<f64> = p
                    .pixels
                    .chunks_exact(4)
                    .flat_map(|q| (0..3).map(move |k| q[k] as f64 * q[3] as f64 / 255.0))
                    .collect();
                let have: Vec<f64> = rgba
                    .chunks_exact(4)
                    .flat_map(|q| q[..3].iter().map(|&v| v as f64))
                    .collect();
                let mean = want
                    .iter()
                    .zip(&have)
                    .map(|(a, b)| (a - b).abs())
                    .sum::<f64>()
                    / want.len() as f64;
                assert!(
                    mean < 6.0,
                    "case {c}: GIF frame {i} is {mean:.1} levels off"
                );
                assert!(rgba.chunks_exact(4).all(|q| q[3] == 255), "opaque");
            }
        }
    }
}

fn ffmpeg_installed() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn mp4_through_ffmpeg_when_it_is_installed() {
    if !ffmpeg_installed() {
        brickcast_testkit::not_tested(
            "mp4_through_ffmpeg_when_it_is_installed",
            "MP4 output",
            "ffmpeg is not installed: apt-get install ffmpeg",
            brickcast_testkit::Expected::UnderCi,
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let mp4 = dir.path().join("turn.mp4");
    // An odd size: padded to even for yuv420p.
    orbit(&st, &mp4, 6, &["--size", "41x31", "--fps", "12"], &[]);
    let bytes = std::fs::read(&mp4).unwrap();
    assert!(
        bytes.len() > 8 && &bytes[4..8] == b"ftyp",
        "not an MP4 file"
    );
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,width,height,r_frame_rate",
        ])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(&mp4)
        .output();
    match probe {
        Ok(p) if p.status.success() => {
            let text = String::from_utf8_lossy(&p.stdout);
            for want in [
                "width=42",
                "height=32",
                "r_frame_rate=12/1",
                "nb_read_frames=6",
            ] {
                assert!(
                    text.lines().any(|l| l == want),
                    "ffprobe: no {want}:\n{text}"
                );
            }
        }
        _ => eprintln!("note: ffprobe did not run; checked the MP4 signature only"),
    }
    let left: Vec<String> = entries(dir.path())
        .into_iter()
        .filter(|n| n.contains(".partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn mp4_without_ffmpeg_says_how_to_get_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let empty = tempfile::tempdir().unwrap();
    let mp4 = dir.path().join("turn.mp4");
    let args = strings(&[
        "orbit",
        &s(&st),
        "-o",
        &s(&mp4),
        "--frames",
        "3",
        "--size",
        "16x16",
    ]);
    let out = run_with_path(args, empty.path());
    let line = check_failure(
        &out,
        &[
            "turn.mp4",
            "ffmpeg",
            "not found on PATH",
            "apt-get install ffmpeg",
            ".gif",
        ],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(out.status.code(), Some(1), "{line}");
    assert_eq!(
        entries(dir.path()),
        [String::from("s.bcs")].into(),
        "{line}"
    );
}

/// `brickcast ARGS` with `PATH` set to `path` only.
fn run_with_path(args: Vec<String>, path: &Path) -> Out {
    let o = Command::new(bin())
        .args(&args)
        .env("PATH", path)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap();
    Out {
        args,
        status: o.status,
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

#[test]
fn a_failing_ffmpeg_is_one_line_with_its_message_and_leaves_nothing() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let mp4 = dir.path().join("turn.mp4");
    let fakes: &[(&str, &[&str])] = &[
        // Refuses at once, saying why.
        (
            "echo 'Unknown encoder libx264' >&2; exit 1",
            &["ffmpeg failed", "Unknown encoder libx264", "exit status: 1"],
        ),
        // Takes every frame, succeeds, writes nothing.
        (
            "/bin/cat > /dev/null; exit 0",
            &["ffmpeg failed", "wrote nothing"],
        ),
        // Dies without reading its input, silently.
        ("exit 3", &["ffmpeg failed"]),
    ];
    for (script, want) in fakes {
        let bin_dir = tempfile::tempdir().unwrap();
        let fake = bin_dir.path().join("ffmpeg");
        std::fs::write(&fake, format!("#!/bin/sh\n{script}\n")).unwrap();
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
        // Large frames, so that a dead ffmpeg's pipe fills up.
        let args = strings(&[
            "orbit",
            &s(&st),
            "-o",
            &s(&mp4),
            "--frames",
            "3",
            "--size",
            "300x300",
        ]);
        let out = run_with_path(args, bin_dir.path());
        check_failure(&out, want).unwrap_or_else(|e| panic!("{script}: {e}"));
        assert_eq!(
            entries(dir.path()),
            [String::from("s.bcs")].into(),
            "{script}: left behind"
        );
    }
}

#[test]
fn bad_frame_counts_axes_rates_and_extensions_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let gif = s(&dir.path().join("t.gif"));
    let cases: &[(&[&str], &[&str], i32)] = &[
        (
            &["-o", &gif, "--frames", "0"],
            &["--frames `0`", "positive"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "-3"],
            &["--frames", "positive"],
            2,
        ),
        (&["-o", &gif, "--frames", "x"], &["--frames", "positive"], 2),
        (
            &["-o", &gif, "--frames", "3", "--axis", "0,0,0"],
            &["--axis", "zero vector"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--axis", "-0,0,0"],
            &["--axis", "zero vector"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--axis", "1,2"],
            &["--axis", "3 comma-separated", "up"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--axis", "1,nan,0"],
            &["--axis", "finite"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--axis", "down"],
            &["--axis", "up"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--fps", "0"],
            &["--fps", "between"],
            2,
        ),
        (
            &["-o", &gif, "--frames", "3", "--fps", "5000"],
            &["--fps", "between"],
            2,
        ),
        (&["-o", &gif], &["--frames"], 2),
        (
            &["-o", &s(&dir.path().join("t.png")), "--frames", "3"],
            &[
                "t.png",
                "unknown animation format `.png`",
                ".gif",
                ".apng",
                ".mp4",
                "directory",
            ],
            1,
        ),
        (
            &["-o", &s(&dir.path().join("t.avi")), "--frames", "3"],
            &["t.avi", "unknown animation format `.avi`"],
            1,
        ),
        (
            &["-o", &s(&dir.path().join("no/such/t.gif")), "--frames", "3"],
            &["no/such", "does not exist"],
            1,
        ),
        (
            &["-o", &gif, "--frames", "3", "--view", "0,0,0"],
            &["view direction", "non-zero"],
            1,
        ),
        (
            &["-o", &gif, "--frames", "3", "--shading"],
            &["halo of at least 2"],
            1,
        ),
    ];
    let mut failures = Failures::default();
    for (extra, want, code) in cases {
        let mut a = strings(&["orbit", &s(&st), "--size", "16x16"]);
        a.extend(strings(extra));
        let out = run(&a);
        failures.check(
            &extra.join(" "),
            check_failure(&out, want).and_then(|_| {
                if out.status.code() != Some(*code) {
                    return Err(format!(
                        "exit code {:?}, expected {code}\n{out}",
                        out.status.code()
                    ));
                }
                let left = entries(dir.path());
                if left != [String::from("s.bcs")].into() {
                    return Err(format!("left behind: {left:?}\n{out}"));
                }
                Ok(())
            }),
        );
    }
    failures.finish(cases.len());
}

#[test]
fn special_files_and_non_directories_are_refused_as_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let file = dir.path().join("frames");
    std::fs::write(&file, b"not a directory").unwrap();
    let fifo = dir.path().join("fifo.gif");
    let made = Command::new("mkfifo").arg(&fifo).status();
    let mut cases: Vec<(String, Vec<&str>)> = vec![
        (
            "/dev/null".into(),
            vec!["/dev/null", "character device, not a directory"],
        ),
        (s(&file), vec!["frames", "regular file, not a directory"]),
    ];
    if made.is_ok_and(|s| s.success()) {
        cases.push((s(&fifo), vec!["fifo.gif", "FIFO"]));
    }
    for (out, want) in &cases {
        let o = run(&[
            "orbit",
            &s(&st),
            "-o",
            out,
            "--frames",
            "2",
            "--size",
            "8x8",
        ]);
        check_failure(&o, want).unwrap_or_else(|e| panic!("{e}"));
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"not a directory");
    assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
}

fn parse_vec(t: &str) -> [f64; 3] {
    let v: Vec<f64> = t.split(',').map(|x| x.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

#[test]
fn an_axis_along_the_view_rolls_the_image_about_the_focus() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let out = dir.path().join("roll");
    let o = orbit(
        &st,
        &out,
        2,
        &["--size", "32x32", "--axis", "0,0,5"],
        &["--view", "0,0,1"],
    );
    let lines = frame_options(&o, 2);
    // Frame 1: the same view direction, the up vector turned by 180°.
    assert_eq!(lines[1][0], "--view");
    let v = parse_vec(&lines[1][1]);
    let u = parse_vec(&lines[1][3]);
    assert!((v[0].abs() + v[1].abs()) < 1e-15 && v[2] == 1.0, "{v:?}");
    assert!(
        (u[0].abs() + u[2].abs()) < 1e-15 && (u[1] + 1.0).abs() < 1e-15,
        "{u:?}"
    );
    // So the image is frame 0 turned by 180° about its centre (to rounding of the rays).
    let a = read_png(&out.join("frame-0000.png"));
    let b = read_png(&out.join("frame-0001.png"));
    assert!(
        a.pixels != b.pixels,
        "the phantom is not symmetric: the frames must differ"
    );
    let n = a.pixels.len();
    let mut off = 0u64;
    for (i, &p) in a.pixels.iter().enumerate() {
        off += (p as i64 - b.pixels[n - 1 - i] as i64).unsigned_abs();
    }
    let mean = off as f64 / n as f64;
    assert!(
        mean < 0.5,
        "frame 1 is not frame 0 turned by 180°: {mean:.2} levels off"
    );
}

#[test]
fn stats_json_is_a_list_of_flat_frame_objects() {
    let dir = tempfile::tempdir().unwrap();
    let st = store(dir.path());
    let json = dir.path().join("stats.json");
    let frames = 3;
    let o = orbit(
        &st,
        &dir.path().join("t.apng"),
        frames,
        &["--size", "20x16", "--stats-json", &s(&json)],
        &["--elevation", "15"],
    );
    let lines = frame_options(&o, frames);
    let list: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).expect("stats JSON parses");
    let list = list.as_array().expect("a JSON list");
    assert_eq!(list.len(), frames);
    let single = dir.path().join("single.json");
    render(
        &st,
        &dir.path().join("single.png"),
        &["--size", "20x16", "--stats-json", &s(&single)],
        &strings(&["--elevation", "15"]),
    );
    let single: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&single).unwrap()).unwrap();
    let mut want: Vec<String> = single.as_object().unwrap().keys().cloned().collect();
    want.extend(strings(&["frame", "view", "up", "azimuth", "elevation"]));
    want.sort();
    for (i, obj) in list.iter().enumerate() {
        let obj = obj.as_object().expect("an object per frame");
        let mut keys: Vec<String> = obj.keys().cloned().collect();
        keys.sort();
        assert_eq!(keys, want, "frame {i}");
        assert!(obj.values().all(|v| !v.is_object()), "flat: frame {i}");
        assert_eq!(obj["frame"], i);
        assert_eq!(obj["width"], 20);
        // The printed options and the JSON say the same, to the last bit.
        let line = &lines[i];
        for (key, at) in [("view", 1), ("up", 3)] {
            let printed = parse_vec(&line[at]);
            let stored: Vec<f64> = obj[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(stored, printed, "frame {i} {key}");
        }
        let elevation = if i == 0 { 15.0 } else { 0.0 };
        assert_eq!(obj["elevation"].as_f64(), Some(elevation), "frame {i}");
        assert_eq!(
            line[4..],
            strings(&["--azimuth", "0.0", "--elevation", &format!("{elevation:?}")])
        );
    }
}

// ---- Ctrl-C, SIGTERM, SIGHUP ----

/// Starts `brickcast ARGS`, sends `sig` once it has `store` open (its animation's temporary
/// exists by then: it is created first), and returns its output and how long it took to exit
/// after the signal (panics if it finished first or does not exit within 20 s).
fn interrupted(args: &[String], store: &Path, sig: Sig) -> (Output, Duration) {
    let mut child = start_catching(bin(), args);
    let pid = child.id();
    if wait_for(&mut child, "the store opened", || has_open(pid, store)).is_err() {
        panic!("finished before {}", sig.name());
    }
    send(pid, sig);
    let sent = Instant::now();
    let out = exit_output(child, args);
    (out, sent.elapsed())
}

#[test]
fn ctrl_c_sigterm_and_sighup_stop_an_orbit_with_128_plus_n_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // About 3 MB of bricks read at 1 MB/s: the first frame takes seconds.
    let st = dir.path().join("big.bcs");
    generate(&st, [128, 128, 128], 16);
    let mut outputs = vec![
        ("frames", Sig::Int),
        ("turn.gif", Sig::Term),
        ("turn.apng", Sig::Hup),
    ];
    if ffmpeg_installed() {
        outputs.push(("turn.mp4", Sig::Term));
    }
    for (name, sig) in outputs {
        let out = dir.path().join(name);
        let json = dir.path().join("stats.json");
        let args = strings(&[
            "orbit",
            &s(&st),
            "-o",
            &s(&out),
            "--frames",
            "3",
            "--size",
            "32x32",
            "--io-throttle",
            "1MB",
            "--stats-json",
            &s(&json),
        ]);
        let (o, after) = interrupted(&args, &st, sig);
        let ctx = format!("{name}: {}", String::from_utf8_lossy(&o.stderr));
        check_exit(&o, sig, &ctx);
        assert!(
            // A hang check, not a latency claim (`bench session` measures cancel latency).
            after <= Duration::from_secs(10),
            "{name}: exited {after:?} after {} (hang?)",
            sig.name()
        );
        assert!(
            o.stdout.is_empty(),
            "{name}: printed {:?}",
            String::from_utf8_lossy(&o.stdout)
        );
        assert_eq!(
            entries(dir.path()),
            [String::from("big.bcs")].into(),
            "{name}: left behind"
        );
    }
}
