//! The cost of ray set-up alone (`View::ray` for every pixel: the world ray, its voxel-space
//! origin and step, and the exact run of samples inside the volume), per view: docs/
//! performance.md § Ray set-up (issue 23, item 3).
//!
//!     cargo run --release -p brickcast-render --example ray_setup [REPEATS]
//!
//! A 512×512×361 volume with 0.7 × 0.7 × 1.0 mm voxels (the chest CT's shape), and a 256³
//! one of 1 mm voxels (the embryo's), at 1024²; each
//! view's rays are built REPEATS times (default 15) and the median, min and max ns per ray
//! are printed, with a checksum of the runs so that the work is not optimised away.

use brickcast_render::{Camera, Projection};

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let ct = ([512u64, 512, 361], [0.7, 0.7, 1.0]);
    let embryo = ([256u64, 256, 256], [1.0, 1.0, 1.0]);
    for (name, (dims, spacing), view, perspective) in [
        ("CT 0,0,1", ct, [0.0, 0.0, 1.0], false),
        ("CT 1,1,1", ct, [1.0, 1.0, 1.0], false),
        ("CT 1,1,1 perspective", ct, [1.0, 1.0, 1.0], true),
        ("embryo 1,1,1", embryo, [1.0, 1.0, 1.0], false),
    ] {
        let camera = Camera {
            view,
            width: 1024,
            height: 1024,
            projection: if perspective {
                Projection::Perspective { fov_degrees: 30.0 }
            } else {
                Projection::Orthographic
            },
            ..Camera::default()
        };
        let v = camera.view(dims, spacing).expect("a view");
        let mut times = Vec::with_capacity(repeats);
        let mut sum = 0u64;
        for _ in 0..repeats {
            let t = std::time::Instant::now();
            for py in 0..v.height {
                for px in 0..v.width {
                    let r = v.ray(px, py);
                    sum = sum.wrapping_add((r.k_end - r.k_begin) as u64);
                }
            }
            times.push(t.elapsed().as_secs_f64() * 1e9 / v.pixel_count() as f64);
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{name}: {:.1} ns per ray (min {:.1}, max {:.1}); samples {}",
            times[times.len() / 2],
            times[0],
            times[times.len() - 1],
            sum / repeats as u64
        );
    }
}
