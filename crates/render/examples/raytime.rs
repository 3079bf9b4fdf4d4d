use brickcast_render::*;
use brickcast_store::*;
use std::sync::atomic::AtomicBool;
use std::time::Instant;
fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(256);
    let mut src = Phantom::new([n; 3], VoxelType::U8, 1);
    let mut out = std::io::Cursor::new(Vec::new());
    write_store(
        &mut out,
        "p".as_ref(),
        &mut src,
        WriteOptions {
            brick: std::env::var("K").map(|k| k.parse().unwrap()).unwrap_or(32),
            halo: 1,
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let s = Store::from_storage(MemStorage::new("p", out.into_inner())).unwrap();
    let h = s.header();
    let bricks: Vec<Option<Brick>> = (0..s.grid().brick_count())
        .map(|i| Some(s.read_brick(i).unwrap()))
        .collect();
    for v in [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]] {
        let cam = Camera {
            width: 512,
            height: 512,
            view: v,
            ..Camera::default()
        };
        let view = cam.view(h.dims, h.spacing).unwrap();
        let t = Instant::now();
        let mut tiles = Vec::new();
        for ty in 0..32 {
            for tx in 0..32 {
                let items: Vec<Tracked> = (0..256)
                    .map(|i| Tracked::new(view.ray(tx * 16 + i % 16, ty * 16 + i / 16)))
                    .collect();
                tiles.push(items);
            }
        }
        let setup = t.elapsed().as_secs_f64();
        let ks: Vec<Simd> = std::env::args()
            .nth(2)
            .map(|a| a.split(',').map(|x| x.parse().unwrap()).collect())
            .unwrap_or(vec![Simd::Scalar, Simd::Avx2, Simd::Avx512]);
        for &k in &ks {
            let mut shader = Shader::new(
                &TransferFunction::Linear,
                ValueRange::default_for(h.value_min, h.value_max),
                Compositing::EmissionAbsorption,
                1.0,
                h.voxel_type,
            )
            .unwrap();
            shader.simd = k;
            shader.skip_cells = std::env::var("NOCELLS").is_err();
            let mut best = f64::MAX;
            let mut samples = 0;
            let reps: usize = std::env::var("REPS")
                .map(|r| r.parse().unwrap())
                .unwrap_or(3);
            for _ in 0..reps {
                let mut tl = tiles.clone();
                let mut sc = Scratch::default();
                let t = Instant::now();
                for items in tl.iter_mut() {
                    advance_all(items, s.grid(), &bricks, &shader, &mut sc);
                }
                best = best.min(t.elapsed().as_secs_f64());
                samples = tl
                    .iter()
                    .flatten()
                    .map(|t| t.st.samples as u64)
                    .sum::<u64>();
            }
            println!(
                "{v:?} {:>7}: {:.4} s, {} samples, {:.1} M/s (ray setup {:.4} s)",
                k.name(),
                best,
                samples,
                samples as f64 / best / 1e6,
                setup
            );
        }
    }
}
