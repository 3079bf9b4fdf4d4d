//! End-to-end test of `brickcast demo`: it writes the image it names and no temporary file, and
//! refuses a bad `--size`.

mod common;

use std::path::PathBuf;

use common::*;

#[test]
fn demo_writes_the_image_it_names() {
    let c = Case::new();
    let dir = c.output.join("demo");
    let out = run_ok(&["demo", "--size", "32", "--dir", &s(&dir)]);
    let line = out
        .stdout
        .lines()
        .find(|l| l.starts_with("image: "))
        .unwrap_or_else(|| panic!("demo does not say where the image went\n{out}"));
    let image = PathBuf::from(line.trim_start_matches("image: ").trim());
    assert!(
        image.starts_with(&dir),
        "image {} outside --dir\n{out}",
        image.display()
    );
    let png = read_png(&image);
    assert_eq!(
        (png.width, png.height),
        (512, 512),
        "the demo renders 512x512"
    );
    assert!(png.pixels.iter().any(|&p| p > 0), "the demo image is blank");
    let hidden: Vec<String> = entries(&dir)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "demo left temporary files: {hidden:?}");
    let bad = run(&["demo", "--size", "2", "--dir", &s(&c.output.join("demo2"))]);
    check_failure(&bad, &["--size"]).unwrap_or_else(|e| panic!("{e}"));
}
