//! End-to-end tests of `brickcast render` options that must not change a byte of the outputs:
//! thread count and execution mode, the occlusion and skipping switches (and their stats), and
//! the kernel.

mod common;

use common::*;

#[test]
fn thread_count_and_mode_do_not_change_the_outputs() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [36, 30, 28], 8);
    for (name, opts) in [
        ("ortho grey", vec!["--view", "1,0.3,-0.8"]),
        (
            "perspective colour",
            vec![
                "--view",
                "-1,1,0.5",
                "--perspective",
                "35",
                "--tf",
                "viridis",
                "--step",
                "0.7",
            ],
        ),
        ("mip", vec!["--compositing", "mip", "--view", "0,1,1"]),
    ] {
        let mut outputs = Vec::new();
        for (mode, threads) in MODES
            .iter()
            .flat_map(|m| [(m, "1"), (m, "2")])
            .filter(|(m, t)| *t == "2" || m[1] == "conventional" || m[1] == "data")
        {
            let png = c.out("t.png");
            let npy = c.out("t.npy");
            let mut args = strings(&[
                "render",
                &s(&store),
                "-o",
                &s(&png),
                "--size",
                "40x30",
                "--threads",
                threads,
                "--out-npy",
                &s(&npy),
            ]);
            args.extend(strings(&opts));
            args.extend(strings(mode));
            run_ok(&args);
            let label = format!("--threads {threads} {}", mode.join(" "));
            outputs.push((
                label,
                std::fs::read(&png).unwrap(),
                std::fs::read(&npy).unwrap(),
            ));
        }
        let (first, png0, npy0) = &outputs[0];
        for (label, png, npy) in &outputs[1..] {
            assert!(
                png == png0,
                "{name}: PNG of `{label}` differs from `{first}`"
            );
            assert!(
                npy == npy0,
                "{name}: .npy of `{label}` differs from `{first}`"
            );
        }
    }
}

/// `--no-occlusion` and `--no-skip` change no byte of the outputs; the stats report occluded
/// bricks (none when occlusion skipping is off, none needed after all when on) and `--no-skip`
/// turns off both kinds of skipping.
#[test]
fn occlusion_switches_do_not_change_the_outputs_and_are_reported() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [40, 36, 44], 8);
    let tf = c.out("opaque.tf");
    std::fs::write(&tf, "0 0 0\n0.2 0 0.4\n0.3 1 1\n1 1 1\n").unwrap();
    let mut outputs = Vec::new();
    for (label, extra) in [
        ("default", vec![]),
        ("--no-occlusion", vec!["--no-occlusion"]),
        ("--no-skip", vec!["--no-skip"]),
    ] {
        for mode in ["data", "program"] {
            let (png, npy, json) = (c.out("o.png"), c.out("o.npy"), c.out("o.json"));
            let mut args = strings(&[
                "render",
                &s(&store),
                "-o",
                &s(&png),
                "--size",
                "40x32",
                "--view",
                "0.3,-0.2,1",
                "--tf",
                &s(&tf),
                "--mode",
                mode,
                "--memory",
                "64KiB",
                "--io-throttle",
                "20MB",
                "--readers",
                "1",
                "--stats",
                "--stats-json",
                &s(&json),
                "--out-npy",
                &s(&npy),
            ]);
            args.extend(strings(&extra));
            let out = run_ok(&args);
            assert!(out.stdout.contains("bricks occluded"), "{out}");
            let st: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
            assert_eq!(
                json_u64(&st, "occlusion_misses"),
                0,
                "{label} {mode}: {st:#}"
            );
            assert!(
                json_f64(&st, "reach_s") <= json_f64(&st, "total_s"),
                "reach_s above total_s: {st:#}"
            );
            if label != "default" {
                assert_eq!(
                    json_u64(&st, "bricks_occluded"),
                    0,
                    "{label} {mode}: {st:#}"
                );
            }
            if label == "--no-skip" {
                assert_eq!(json_u64(&st, "bricks_skipped"), 0, "{label} {mode}: {st:#}");
            }
            outputs.push((
                format!("{label} --mode {mode}"),
                std::fs::read(&png).unwrap(),
                std::fs::read(&npy).unwrap(),
            ));
        }
    }
    let (first, png0, npy0) = &outputs[0];
    for (label, png, npy) in &outputs[1..] {
        assert!(png == png0, "PNG of `{label}` differs from `{first}`");
        assert!(npy == npy0, ".npy of `{label}` differs from `{first}`");
    }
}

/// `--kernel` picks the kernel, the stats name the one that ran, every kernel this CPU runs
/// writes the same bytes, and an unknown kernel is a one-line error.
#[test]
fn kernels_write_identical_images_and_are_reported() {
    let c = Case::new();
    let store = c.out("k.bcs");
    generate(&store, [37, 30, 26], 8);
    let mut outputs = Vec::new();
    for kernel in ["scalar", "avx2", "avx2-loads", "avx512", "auto"] {
        let (png, npy, json) = (c.out("k.png"), c.out("k.npy"), c.out("k.json"));
        let args = strings(&[
            "render",
            &s(&store),
            "-o",
            &s(&png),
            "--size",
            "48x40",
            "--view",
            "0.4,-0.3,1",
            "--kernel",
            kernel,
            "--stats-json",
            &s(&json),
            "--out-npy",
            &s(&npy),
        ]);
        let out = run(&args);
        if !out.status.success() {
            // Only a kernel this CPU lacks may fail, and only with one clear line.
            assert!(
                out.stderr.contains("does not support") && out.stderr.lines().count() == 1,
                "--kernel {kernel}: {out}"
            );
            continue;
        }
        let st: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let ran = st["kernel"].as_str().unwrap_or("").to_string();
        if kernel != "auto" {
            assert_eq!(ran, kernel, "--kernel {kernel}: stats say {st:#}");
        } else {
            assert!(
                ["scalar", "avx2", "avx2-loads", "avx512"].contains(&ran.as_str()),
                "{st:#}"
            );
        }
        outputs.push((
            kernel,
            std::fs::read(&png).unwrap(),
            std::fs::read(&npy).unwrap(),
        ));
    }
    assert!(outputs.len() >= 2, "neither scalar nor auto ran");
    let (first, png0, npy0) = &outputs[0];
    for (k, png, npy) in &outputs[1..] {
        assert!(
            png == png0 && npy == npy0,
            "--kernel {k} differs from --kernel {first}"
        );
    }
    let bad = run(&strings(&[
        "render",
        &s(&store),
        "-o",
        &s(&c.out("x.png")),
        "--kernel",
        "neon",
    ]));
    assert!(!bad.status.success());
    assert!(
        bad.stderr.contains("--kernel") && bad.stderr.lines().count() == 1,
        "{bad}"
    );
    assert!(!c.out("x.png").exists(), "a failed render left an image");
}

/// `--physical-bound` adds the bound's parts to the stats without changing the image: the
/// memory-resident render and the read time are positive, the bound is their maximum, and the
/// table prints it.
#[test]
fn physical_bound_adds_its_parts_to_the_stats_and_keeps_the_image() {
    let c = Case::new();
    let store = c.out("p.bcs");
    generate(&store, [40, 36, 30], 8);
    let plain = c.out("plain.png");
    run_ok(&["render", &s(&store), "-o", &s(&plain), "--mode", "data"]);
    let png = c.out("b.png");
    let json = c.out("b.json");
    let out = run_ok(&[
        "render",
        &s(&store),
        "-o",
        &s(&png),
        "--mode",
        "data",
        "--stats",
        "--stats-json",
        &s(&json),
        "--physical-bound",
    ]);
    assert_eq!(std::fs::read(&plain).unwrap(), std::fs::read(&png).unwrap());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).expect("stats JSON");
    let f = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {v}"))
    };
    let (render, read, bound) = (
        f("resident_render_s"),
        f("sequential_read_s"),
        f("physical_bound_s"),
    );
    assert!(
        render > 0.0 && read > 0.0 && f("sequential_bytes_per_s") > 0.0,
        "{v}"
    );
    assert_eq!(bound, render.max(read), "{v}");
    assert!(f("warm_frame_s") > 0.0, "{v}");
    let bytes = v["bytes_read"].as_u64().unwrap() as f64;
    assert!(
        (read - bytes / f("sequential_bytes_per_s")).abs() < 1e-9,
        "{v}"
    );
    assert!(out.stdout.contains("physical bound"), "{out}");
    assert!(out.stdout.contains("again, warm"), "{out}");
    // Without the flag the stats carry none of it.
    let j2 = c.out("p.json");
    run_ok(&[
        "render",
        &s(&store),
        "-o",
        &s(&png),
        "--stats-json",
        &s(&j2),
    ]);
    let v2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&j2).unwrap()).unwrap();
    assert!(v2.get("physical_bound_s").is_none(), "{v2}");
}

/// `--no-mmap` (read with pread) and the default (the store mapped, bricks read in place)
/// write the same bytes, in every mode, orbit included, also for a compressed store.
#[test]
fn mapping_the_store_does_not_change_the_outputs() {
    let c = Case::new();
    let plain = c.out("p.bcs");
    generate(&plain, [36, 30, 28], 8);
    let packed = c.out("z.bcs");
    run_ok(&[
        "generate",
        "-o",
        &s(&packed),
        "--dims",
        "36,30,28",
        "--brick",
        "8",
        "--dtype",
        "u16",
        "--compression",
        "lz4",
    ]);
    for store in [&plain, &packed] {
        for mode in MODES {
            let mut pngs = Vec::new();
            for mmap in [None, Some("--no-mmap")] {
                let png = c.out("m.png");
                let mut args = strings(&[
                    "render",
                    &s(store),
                    "-o",
                    &s(&png),
                    "--size",
                    "40x30",
                    "--view",
                    "1,0.3,-0.8",
                ]);
                args.extend(strings(mode));
                args.extend(mmap.map(String::from));
                run_ok(&args);
                pngs.push(std::fs::read(&png).unwrap());
            }
            assert!(pngs[0] == pngs[1], "{}: {}", s(store), mode.join(" "));
        }
        let mut frames = Vec::new();
        for (i, mmap) in [None, Some("--no-mmap")].into_iter().enumerate() {
            let dir = c.out(&format!("orbit{i}"));
            let mut args = strings(&[
                "orbit",
                &s(store),
                "-o",
                &s(&dir),
                "--frames",
                "3",
                "--size",
                "32x24",
            ]);
            args.extend(mmap.map(String::from));
            run_ok(&args);
            let mut f: Vec<_> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| {
                    let p = e.unwrap().path();
                    (
                        p.file_name().unwrap().to_owned(),
                        std::fs::read(&p).unwrap(),
                    )
                })
                .collect();
            f.sort();
            assert_eq!(f.len(), 3);
            frames.push(f);
        }
        assert!(frames[0] == frames[1], "{}: orbit frames differ", s(store));
    }
}
