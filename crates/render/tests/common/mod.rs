//! What the render crate's integration tests share.

use brickcast_testkit::Rng;

/// A random view direction (not normalised), often one that stresses exact grid
/// coincidences: with probability 1/(4 + `also.len()`) each the axis-aligned 0,0,±1, the
/// diagonal 1,1,1 and every direction of `also`; otherwise a random one.
pub fn view_dir(rng: &mut Rng, also: &[[f64; 3]]) -> [f64; 3] {
    loop {
        let d = [
            rng.unit() * 2.0 - 1.0,
            rng.unit() * 2.0 - 1.0,
            rng.unit() * 2.0 - 1.0,
        ];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 0.2 {
            return match rng.below(also.len() as u64 + 4) as usize {
                0 => [0.0, 0.0, if d[2] < 0.0 { -1.0 } else { 1.0 }],
                1 => [1.0, 1.0, 1.0],
                k if k < also.len() + 2 => also[k - 2],
                _ => d,
            };
        }
    }
}
