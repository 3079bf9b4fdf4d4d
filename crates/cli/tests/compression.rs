//! `convert --compression` and `generate --compression` end to end: the store shrinks, `info`
//! shows the codec and the ratio, every mode renders the same image as the uncompressed store,
//! a bad spelling is one line; and `render`/`info` of a store over HTTP.

mod common;

use std::path::Path;

use common::*;

fn render(store: &str, mode: &str, out: &Path) -> Vec<u8> {
    run_ok(&[
        "render",
        store,
        "--mode",
        mode,
        "-o",
        &s(out),
        "--size",
        "64x48",
    ]);
    std::fs::read(out).unwrap()
}

#[test]
fn compressed_stores_render_like_plain_ones_and_info_shows_the_codec() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut plain_size = 0;
    let mut images = Vec::new();
    for c in ["none", "lz4", "zstd", "zstd:7"] {
        let st = d.join(format!("p-{}.bcs", c.replace(':', "")));
        let out = run_ok(&[
            "generate",
            "-o",
            &s(&st),
            "--dims",
            "70,60,50",
            "--brick",
            "16",
            "--compression",
            c,
        ]);
        let j = info_json(&st);
        let size = std::fs::metadata(&st).unwrap().len();
        if c == "none" {
            plain_size = size;
            assert_eq!(j["compression_ratio"], 1.0);
            assert!(j["codecs"]["none"].as_u64().unwrap() > 0);
            assert!(!out.stdout.contains("compression"), "{out}");
        } else {
            let name = c.split(':').next().unwrap();
            assert!(size * 2 < plain_size, "{c}: {size} of {plain_size}");
            assert!(j["codecs"][name].as_u64().unwrap() > 0, "{j}");
            assert!(j["compression_ratio"].as_f64().unwrap() > 2.0, "{j}");
            assert!(out.stdout.contains(&format!("compression {name}")), "{out}");
            let text = run_ok(&["info", &s(&st)]).stdout;
            assert!(text.contains(&format!("codec          {name} ")), "{text}");
        }
        for mode in ["data", "program", "conventional"] {
            images.push((c, mode, render(&s(&st), mode, &d.join("i.png"))));
        }
    }
    for (c, mode, img) in &images {
        assert!(img == &images[0].2, "{c} {mode} differs from none data");
    }
}

#[test]
fn bad_compression_spellings_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["gzip", "zstd:0", "zstd:99", "lz4:3"] {
        let out = run(&[
            "generate",
            "-o",
            &s(&dir.path().join("x.bcs")),
            "--dims",
            "8,8,8",
            "--compression",
            bad,
        ]);
        assert!(!out.status.success(), "{out}");
        assert!(out.stderr.contains("--compression"), "{out}");
        assert!(!dir.path().join("x.bcs").exists());
    }
}

#[test]
fn render_and_info_read_stores_over_http() {
    let dir = tempfile::tempdir().unwrap();
    let st = dir.path().join("h.bcs");
    generate(&st, [40, 30, 20], 8);
    let srv = brickcast_testkit::http::RangeServer::serve_dir(dir.path().into(), "127.0.0.1:0");
    let url = srv.url("/h.bcs");
    let want = render(&s(&st), "data", &dir.path().join("a.png"));
    for mode in ["data", "program", "conventional"] {
        assert!(
            render(&url, mode, &dir.path().join("b.png")) == want,
            "{mode}"
        );
    }
    let j = info_json(Path::new(&url));
    assert_eq!(j["path"], url.as_str());
    let out = run(&[
        "render",
        &srv.url("/missing.bcs"),
        "-o",
        &s(&dir.path().join("c.png")),
    ]);
    let line = check_failure(&out, &["missing.bcs", "HTTP 404 Not Found"]).unwrap();
    assert!(
        line.starts_with("brickcast: error: http://127.0.0.1:"),
        "{line}"
    );
    assert!(!dir.path().join("c.png").exists());
}
