//! End-to-end tests of what the working commands write: `generate`, `info` (text and JSON) and
//! `render` of a small store checked through the files they write (the PNG against the `.npy`,
//! the stats), colour maps and MIP, the file modes of the outputs, and what piped runs print.

mod common;

use common::*;

/// Finished outputs get the permissions the user's umask gives a new file (the temporary
/// files they are renamed from are created 0600): 0644 under umask 022, 0640 under 027.
#[cfg(unix)]
#[test]
fn outputs_honour_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    for (umask, want) in [("022", 0o644), ("027", 0o640)] {
        let c = Case::new();
        let store = c.out("s.bcs");
        let png = c.out("img.png");
        let npy = c.out("img.npy");
        let script = format!(
            "umask {umask} && '{b}' generate -o '{st}' --dims 16,16,16 --brick 8 && \
             '{b}' render '{st}' -o '{png}' --size 8x8 --out-npy '{npy}'",
            b = bin(),
            st = s(&store),
            png = s(&png),
            npy = s(&npy)
        );
        let out = std::process::Command::new("sh")
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{script}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for p in [&store, &png, &npy] {
            let mode = std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(
                mode,
                want,
                "{}: mode {mode:o} under umask {umask}",
                p.display()
            );
        }
    }
}

/// The PNG encodes the float image of the .npy as docs/rendering.md § Output says.
fn check_png_matches_npy(png: &Png, npy: &Npy) {
    let (w, h) = (png.width as usize, png.height as usize);
    let q = |v: f32| (255.0 * v.clamp(0.0, 1.0) as f64).round() as i32;
    match png.color {
        png::ColorType::Grayscale => {
            assert_eq!(npy.shape, vec![h, w], "npy shape of a grey image");
            for (i, (&p, &v)) in png.pixels.iter().zip(&npy.data).enumerate() {
                assert!(
                    v.is_finite() && (0.0..=1.0 + 1e-6).contains(&v),
                    "npy[{i}] = {v}"
                );
                assert_eq!(p as i32, q(v), "pixel {i}: PNG {p}, float {v}");
            }
        }
        png::ColorType::Rgba => {
            assert_eq!(npy.shape, vec![h, w, 4], "npy shape of a colour image");
            for (i, (p, v)) in png
                .pixels
                .chunks_exact(4)
                .zip(npy.data.chunks_exact(4))
                .enumerate()
            {
                let a = v[3];
                assert!(v.iter().all(|x| x.is_finite()), "npy pixel {i} = {v:?}");
                assert_eq!(p[3] as i32, q(a), "pixel {i} alpha: PNG {p:?}, float {v:?}");
                for ch in 0..3 {
                    let want = if a > 0.0 { q(v[ch] / a) } else { 0 };
                    assert!(
                        (p[ch] as i32 - want).abs() <= 1,
                        "pixel {i} channel {ch}: PNG {p:?}, float {v:?}"
                    );
                }
            }
        }
        c => panic!("unexpected PNG colour type {c:?}"),
    }
    assert_eq!(png.pixels.len(), w * h * png.color.samples());
}

#[test]
fn generate_info_and_render_a_small_store() {
    let c = Case::new();
    let store = c.out("phantom.bcs");
    let dims = [40u64, 33, 20];
    let brick = 8u64;
    generate(&store, dims, brick as u32);
    let file_size = std::fs::metadata(&store).unwrap().len();
    let grid = dims.map(|d| d.div_ceil(brick));
    let bricks = grid.iter().product::<u64>();

    let text = run_ok(&["info", &s(&store)]);
    for want in [
        "40 x 33 x 20".to_string(),
        format!("{} x {} x {}", grid[0], grid[1], grid[2]),
        format!("bricks         {bricks}"),
        "voxel type     u8".to_string(),
        format!("file size      {file_size} bytes"),
    ] {
        assert!(text.stdout.contains(&want), "info lacks {want:?}\n{text}");
    }

    let j = info_json(&store);
    assert_eq!(j["dims"], serde_json::json!(dims), "{j:#}");
    assert_eq!(j["brick_grid"], serde_json::json!(grid), "{j:#}");
    assert_eq!(json_u64(&j, "brick_count"), bricks, "{j:#}");
    assert_eq!(json_u64(&j, "brick_size"), brick, "{j:#}");
    assert_eq!(j["voxel_type"], "u8", "{j:#}");
    assert_eq!(json_u64(&j, "format_version"), 2, "{j:#}");
    assert_eq!(json_u64(&j, "file_size"), file_size, "{j:#}");
    assert_eq!(
        json_u64(&j, "data_offset") + json_u64(&j, "data_bytes"),
        file_size,
        "{j:#}"
    );
    let frac = json_f64(&j, "constant_fraction");
    assert!((0.0..=1.0).contains(&frac), "constant_fraction {frac}");
    let constant = json_u64(&j, "constant_bricks");
    assert!(constant <= bricks);
    assert!(
        (frac - constant as f64 / bricks as f64).abs() < 1e-12,
        "{j:#}"
    );
    assert!(
        json_f64(&j, "value_min") <= json_f64(&j, "value_max"),
        "{j:#}"
    );

    let (png_path, npy_path, stats_path) = (c.out("a.png"), c.out("a.npy"), c.out("s.json"));
    let (w, h) = (48u32, 36u32);
    let out = run_ok(&[
        "render",
        &s(&store),
        "-o",
        &s(&png_path),
        "--size",
        &format!("{w}x{h}"),
        "--view",
        "1,0.5,-0.7",
        "--stats",
        "--stats-json",
        &s(&stats_path),
        "--out-npy",
        &s(&npy_path),
    ]);
    for row in [
        "load time",
        "render time",
        "total time",
        "samples",
        "bricks read",
    ] {
        assert!(
            out.stdout.contains(row),
            "--stats table lacks {row:?}\n{out}"
        );
    }
    let png = read_png(&png_path);
    assert_eq!((png.width, png.height), (w, h));
    assert_eq!(
        png.color,
        png::ColorType::Grayscale,
        "the linear map gives grey"
    );
    assert!(png.pixels.iter().any(|&p| p > 0), "the image is all black");
    assert!(png.pixels.contains(&0), "the background should be black");
    let npy = read_npy(&npy_path);
    check_png_matches_npy(&png, &npy);

    let text = std::fs::read_to_string(&stats_path).unwrap();
    let st: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(st.is_object(), "stats JSON is an object: {text}");
    assert!(
        st.as_object()
            .unwrap()
            .iter()
            .all(|(k, v)| !v.is_object() && (!v.is_array() || k == "tf_range")),
        "stats JSON is flat (but for the range used, [lo, hi]): {text}"
    );
    assert_eq!(st["tf_range"].as_array().map(Vec::len), Some(2), "{text}");
    let (total, load, render) = (
        json_f64(&st, "total_s"),
        json_f64(&st, "load_s"),
        json_f64(&st, "render_s"),
    );
    assert!(total > 0.0 && render > 0.0, "{text}");
    assert!(
        load + render <= total * 1.001 + 1e-6,
        "load + render > total: {text}"
    );
    assert!(total < 30.0, "{text}");
    let samples = json_u64(&st, "samples");
    assert!(samples > 0, "{text}");
    // At most about one sample per voxel-length step along each ray through the box.
    let diag = ((40f64 * 40.0 + 33.0 * 33.0 + 20.0 * 20.0).sqrt()).ceil() as u64 + 2;
    assert!(samples <= (w * h) as u64 * diag, "{text}");
    let bricks_read = json_u64(&st, "bricks_read");
    assert!(bricks_read > 0 && bricks_read <= bricks, "{text}");
    let bytes_read = json_u64(&st, "bytes_read");
    assert!(
        bytes_read > 0 && bytes_read <= json_u64(&j, "data_bytes"),
        "{text}"
    );
    if let Some(r) = st.get("rays").and_then(|v| v.as_u64()) {
        assert_eq!(r, (w * h) as u64, "{text}");
    }
    if let (Some(sw), Some(sh)) = (st.get("width"), st.get("height")) {
        assert_eq!((sw.as_u64(), sh.as_u64()), (Some(w as u64), Some(h as u64)));
    }
    // Nothing else was written beside the requested outputs (no temporary files).
    let names: Vec<String> = entries(&c.output).into_iter().collect();
    assert_eq!(
        names,
        ["a.npy", "a.png", "phantom.bcs", "s.json"],
        "outputs"
    );
}

#[test]
fn colour_maps_give_rgba_and_mip_gives_grey() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [24, 20, 16], 8);
    let tf = write(
        &c.output,
        "warm.tf",
        "range 0 255\n0 0 0 0 0\n0.5 0.5 1 0.5 0\n1 1 1 1 0.5\n",
    );
    let grey_tf = write(&c.output, "grey.tf", "0 0 0\n1 1 1\n");
    for (name, opts, colour) in [
        ("viridis", vec!["--tf", "viridis"], png::ColorType::Rgba),
        (
            "hot",
            vec!["--tf", "hot", "--perspective", "40"],
            png::ColorType::Rgba,
        ),
        (
            "rgb file",
            vec!["--tf", tf.to_str().unwrap()],
            png::ColorType::Rgba,
        ),
        (
            "grey file",
            vec!["--tf", grey_tf.to_str().unwrap()],
            png::ColorType::Grayscale,
        ),
        ("grey map", vec!["--tf", "grey"], png::ColorType::Grayscale),
        (
            "mip",
            vec!["--compositing", "mip", "--tf", "viridis"],
            png::ColorType::Grayscale,
        ),
    ] {
        let png_path = c.out(&format!("{name}.png"));
        let npy_path = c.out(&format!("{name}.npy"));
        let mut args = strings(&[
            "render",
            &s(&store),
            "-o",
            &s(&png_path),
            "--size",
            "20x16",
            "--view",
            "1,1,1",
            "--out-npy",
            &s(&npy_path),
        ]);
        args.extend(strings(&opts));
        run_ok(&args);
        let png = read_png(&png_path);
        assert_eq!((png.width, png.height), (20, 16), "{name}");
        assert_eq!(png.color, colour, "{name}");
        check_png_matches_npy(&png, &read_npy(&npy_path));
    }
}

#[test]
fn piped_stderr_carries_no_progress_bar() {
    let c = Case::new();
    let vol = Volume::blob([48, 40, 64], [1.0; 3]);
    let raw = write(&c.input, "big.raw", vol.bytes_le());
    let runs = [
        strings(&[
            "convert",
            &s(&raw),
            "-o",
            &s(&c.out("big.bcs")),
            "--dims",
            &vol.dims_arg(),
            "--dtype",
            "u16",
            "--brick",
            "8",
        ]),
        strings(&[
            "generate",
            "-o",
            &s(&c.out("gen.bcs")),
            "--dims",
            "32,32,64",
            "--brick",
            "8",
        ]),
        strings(&[
            "render",
            &s(&c.out("gen.bcs")),
            "-o",
            &s(&c.out("gen.png")),
            "--size",
            "16x16",
            "--stats",
        ]),
    ];
    for args in &runs {
        let out = run_ok(args);
        for (what, bad) in [("carriage return", '\r'), ("ANSI escape", '\x1b')] {
            assert!(
                !out.stderr.contains(bad) && !out.stdout.contains(bad),
                "{what} in the output of a piped run\n{out}"
            );
        }
    }
    // What convert does say on stderr: one summary line naming the input and the bound.
    let convert = run_ok(&runs[0]);
    let lines: Vec<&str> = convert.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "convert's stderr\n{convert}");
    assert!(
        lines[0].starts_with("converting ") && lines[0].contains("memory bound"),
        "convert's stderr\n{convert}"
    );
}
