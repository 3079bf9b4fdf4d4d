//! Pieces the golden and identity tests share: the three views, a square camera, how a case
//! is named and how failures are reported, and bit-for-bit image comparison.

use brickcast_render::{Camera, Image};

/// Along an axis, the diagonal, and an oblique view.
pub const VIEWS: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.3, -0.8]];

/// The default camera looking along `view` at a `size`×`size` image.
pub fn camera(view: [f64; 3], size: u32) -> Camera {
    Camera {
        view,
        width: size,
        height: size,
        ..Camera::default()
    }
}

pub fn view_name(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

/// Fails with every collected failure, one per line.
pub fn finish(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// `Ok` when the images are the same bit for bit, else how many values differ and the first.
pub fn bit_identical(a: &Image, b: &Image) -> Result<(), String> {
    if (a.width, a.height, a.channels) != (b.width, b.height, b.channels) {
        return Err("image shapes differ".into());
    }
    let differs = |(x, y): (&f32, &f32)| x.to_bits() != y.to_bits();
    let n = a.data.iter().zip(&b.data).filter(|&p| differs(p)).count();
    match a.data.iter().zip(&b.data).position(differs) {
        None => Ok(()),
        Some(i) => Err(format!(
            "{n} values differ; first at {i}: {} vs {}",
            a.data[i], b.data[i]
        )),
    }
}
