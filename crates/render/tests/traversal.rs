//! The memory-resident traversal — runs of transparent bricks crossed in one step
//! (`Leaping`), packets, empty cells — gives every ray exactly the state the
//! scalar reference `advance` gives it brick by brick: random volumes that are mostly empty
//! (so whole bricks and runs of bricks are transparent), windows, views (orthographic and
//! perspective, axis-aligned and oblique), every kernel, with and without empty cells; every
//! value's f32 bits and the sample counts compared, and against a render that skips no brick.

use brickcast_render::*;
use brickcast_store::*;
use brickcast_testkit::{RawVolume, Rng};

mod common;
use common::view_dir;

/// A random volume that is zero but for a few random boxes of noise: many transparent
/// bricks, in runs.
fn sparse_volume(rng: &mut Rng, ty: VoxelType) -> RawVolume {
    let dims = [8 + rng.below(56), 8 + rng.below(56), 8 + rng.below(56)];
    let boxes: Vec<([u64; 3], [u64; 3])> = (0..1 + rng.below(3))
        .map(|_| {
            let lo: [u64; 3] = std::array::from_fn(|a| rng.below(dims[a]));
            let hi: [u64; 3] = std::array::from_fn(|a| lo[a] + 1 + rng.below(dims[a] / 3 + 1));
            (lo, hi)
        })
        .collect();
    let top = match ty {
        VoxelType::U8 => 255.0,
        _ => 4000.0,
    };
    let vol = RawVolume::from_f64(dims, ty, |p| {
        let inside = boxes
            .iter()
            .any(|(lo, hi)| (0..3).all(|a| p[a] >= lo[a] && p[a] < hi[a]));
        if inside {
            (0.2 + 0.8 * rng.unit()) * top
        } else {
            0.0
        }
    });
    vol.with_spacing([1.0, 0.5 + rng.unit(), 0.5 + rng.unit()])
}

#[test]
fn leaping_over_transparent_runs_matches_the_scalar_reference_bit_for_bit() {
    let cases = std::env::var("BRICKCAST_TRAVERSAL_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60u64);
    let kernels: Vec<Simd> = Simd::ALL.into_iter().filter(|k| k.available()).collect();
    let (mut runs, mut compared) = (0usize, 0usize);
    for case in 0..cases {
        let mut rng = Rng::new(1000 + case);
        let ty = [VoxelType::U8, VoxelType::U16, VoxelType::I16][rng.below(3) as usize];
        let vol = sparse_volume(&mut rng, ty);
        let brick = 4 + rng.below(13) as u32;
        let s = vol.store_named(
            "sparse",
            WriteOptions {
                brick,
                halo: 1,
                ..WriteOptions::default()
            },
        );
        let h = s.header();
        let grid = s.grid();
        let bricks: Vec<Option<Brick>> = (0..grid.brick_count())
            .map(|i| Some(s.read_brick(i).unwrap()))
            .collect();
        let camera = Camera {
            projection: if rng.below(3) == 0 {
                Projection::Perspective {
                    fov_degrees: 20.0 + 40.0 * rng.unit(),
                }
            } else {
                Projection::Orthographic
            },
            view: view_dir(&mut rng, &[[-1.0, 0.3, -0.8]]),
            width: 8 + rng.below(56) as u32,
            height: 8 + rng.below(56) as u32,
            step: [1.0, 0.5, 0.3 + 2.0 * rng.unit()][rng.below(3) as usize],
            ..Camera::default()
        };
        let Ok(view) = camera.view(h.dims, h.spacing) else {
            continue;
        };
        let (tf, comp) = match rng.below(8) {
            0 | 1 => (TransferFunction::Linear, Compositing::EmissionAbsorption),
            2 => (
                TransferFunction::named("viridis").unwrap(),
                Compositing::EmissionAbsorption,
            ),
            3 => (TransferFunction::Linear, Compositing::Mip),
            4 => (TransferFunction::Linear, Compositing::MinIp),
            5 => (TransferFunction::Linear, Compositing::Average),
            6 => (TransferFunction::Linear, Compositing::AttenuatedMip),
            _ => (
                TransferFunction::named("viridis").unwrap(),
                Compositing::Additive,
            ),
        };
        let full = ValueRange::default_for(h.value_min, h.value_max);
        let range = if rng.below(2) == 0 {
            let w = full.hi - full.lo;
            ValueRange {
                lo: full.lo + w * 0.5 * rng.unit(),
                hi: full.hi,
            }
        } else {
            full
        };
        let c = Classifier::new(&tf, range, comp, camera.step, h.voxel_type).unwrap();
        let transparent: Vec<bool> = s
            .index()
            .iter()
            .map(|e| c.transparent(e.min, e.max, h.voxel_type))
            .collect();
        let set = Skipping {
            bricks: &bricks,
            transparent: &transparent,
        };
        // Runs of transparent bricks: some brick must have a reach beyond itself for the
        // case to exercise leaping (counted below).
        let leap = Leaping::new(grid, &set);
        runs += (0..grid.brick_count())
            .filter(|&i| {
                leap.reach(i, &[1.0, 1.0, 1.0]) > 1 || leap.reach(i, &[-1.0, -1.0, -1.0]) > 1
            })
            .count();
        // The reference: each ray alone, brick by brick, scalar, skipping one brick at a time.
        let ch = c.channels();
        let mut want = vec![0f32; view.pixel_count() * ch];
        let mut want_samples = 0u64;
        for py in 0..view.height {
            for px in 0..view.width {
                let ray = view.ray(px, py);
                let mut st = RayState::new(&ray);
                assert_eq!(advance(&ray, &mut st, grid, &set, &c), None);
                want_samples += st.samples as u64;
                let o = (py * view.width + px) as usize * ch;
                store_pixel(&mut want[o..o + ch], &st, &c);
            }
        }
        // Skipping transparent bricks changes no value.
        let (plain, _, _) = render_resident(&view, grid, &bricks, &c, &KernelOptions::default());
        for &k in &kernels {
            for cells in [false, true] {
                let opts = KernelOptions {
                    simd: k,
                    skip_cells: cells,
                };
                let (got, counters, missing) = render_resident(&view, grid, &set, &c, &opts);
                assert!(missing.is_empty());
                let diff = (0..want.len())
                    .filter(|&i| want[i].to_bits() != got.data[i].to_bits())
                    .count();
                assert_eq!(
                    diff,
                    0,
                    "case {case}: {} kernel (cells {cells}) differs from the reference in {diff} \
                     of {} values; {ty} {:?} K={brick} {camera:?} {tf:?} {comp:?} {range:?}",
                    k.name(),
                    want.len(),
                    h.dims
                );
                if !cells {
                    // Empty cells' leapt samples count as visited; without them every kernel
                    // takes exactly the reference's samples.
                    assert_eq!(counters.samples, want_samples, "case {case}: sample counts");
                }
                compared += 1;
            }
        }
        let diff = (0..want.len())
            .filter(|&i| want[i].to_bits() != plain.data[i].to_bits())
            .count();
        assert_eq!(
            diff, 0,
            "case {case}: skipping transparent bricks changed values"
        );
    }
    assert!(compared > 0, "no case rendered");
    assert!(runs > 0, "no case had a run of transparent bricks to cross");
    eprintln!("{compared} renders compared; {runs} bricks with a reach beyond themselves");
}
