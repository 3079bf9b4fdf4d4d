//! The SIMD packet kernels give images bit-identical to the scalar kernel: random volumes of
//! every packet voxel type, brick sizes, halos, views, projections, steps, transfer functions,
//! value ranges and compositing modes; every value's f32 bits and the sample counts compared.
//! Leaping over empty cells is compared with marching through them the same way, and views
//! along z and y, where the AVX2 kernels reuse a step's corner rows, are among the views.
//! Kernels this CPU cannot run are reported and skipped (the scalar path is then all there is).

use brickcast_render::*;
use brickcast_store::*;
use brickcast_testkit::{RawVolume, Rng};

mod common;
use common::view_dir;

/// A random volume: smooth blob, noise, or mostly zero with sparse values.
fn volume(rng: &mut Rng, ty: VoxelType) -> RawVolume {
    let dims = [8 + rng.below(40), 8 + rng.below(40), 8 + rng.below(40)];
    let kind = rng.below(3);
    let (lo, hi) = match ty {
        VoxelType::U8 => (0.0, 255.0),
        VoxelType::U16 => (0.0, 65535.0),
        _ => (-32768.0, 32767.0),
    };
    let vol = RawVolume::from_f64(dims, ty, |[x, y, z]| {
        let p = [x as f64, y as f64, z as f64];
        let t = match kind {
            0 => {
                let r2: f64 = (0..3)
                    .map(|a| {
                        let x = (p[a] - dims[a] as f64 / 2.0) / (dims[a] as f64 / 2.0);
                        x * x
                    })
                    .sum();
                (1.0 - r2.sqrt()).max(0.0) * (0.8 + 0.2 * rng.unit())
            }
            1 => rng.unit(),
            _ => {
                if rng.unit() < 0.08 {
                    rng.unit()
                } else {
                    0.0
                }
            }
        };
        lo + t * (hi - lo)
    });
    vol.with_spacing([1.0, 1.0 + rng.unit(), 0.5 + rng.unit()])
}

#[test]
fn packet_kernels_match_scalar_bit_for_bit() {
    let kernels: Vec<Simd> = [Simd::Avx2, Simd::Avx2Loads, Simd::Avx512]
        .into_iter()
        .filter(|k| {
            let ok = k.available();
            if !ok {
                brickcast_testkit::not_tested(
                    "packet_kernels_match_scalar_bit_for_bit",
                    &format!("the {} kernel", k.name()),
                    "this CPU does not support it",
                    if *k == Simd::Avx512 {
                        brickcast_testkit::Expected::Maybe
                    } else {
                        brickcast_testkit::Expected::UnderCi
                    },
                );
            }
            ok
        })
        .collect();
    let cases = std::env::var("BRICKCAST_PACKET_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60u64);
    let mut compared = 0;
    let mut leapt = 0;
    for case in 0..cases {
        let mut rng = Rng::new(case);
        let ty = [VoxelType::U8, VoxelType::U16, VoxelType::I16][rng.below(3) as usize];
        let vol = volume(&mut rng, ty);
        let brick = 4 + rng.below(17) as u32;
        let halo = 1 + rng.below(2) as u32;
        let s = vol.store_named(
            "random",
            WriteOptions {
                brick,
                halo,
                ..WriteOptions::default()
            },
        );
        let h = s.header();
        let bricks: Vec<Option<Brick>> = (0..s.grid().brick_count())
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
            // Views along y as well as z: the kernels reuse corners along either axis.
            view: view_dir(&mut rng, &[[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]),
            width: 8 + rng.below(40) as u32,
            height: 8 + rng.below(40) as u32,
            step: [1.0, 0.5, 0.3 + 2.0 * rng.unit()][rng.below(3) as usize],
            ..Camera::default()
        };
        let Ok(view) = camera.view(h.dims, h.spacing) else {
            continue;
        };
        let (tf, comp) = match rng.below(10) {
            0 | 1 => (TransferFunction::Linear, Compositing::EmissionAbsorption),
            2 => (
                TransferFunction::named("grey").unwrap(),
                Compositing::EmissionAbsorption,
            ),
            3 => (
                TransferFunction::named("viridis").unwrap(),
                Compositing::EmissionAbsorption,
            ),
            4 => (TransferFunction::Linear, Compositing::Mip),
            5 => (TransferFunction::Linear, Compositing::MinIp),
            6 => (TransferFunction::Linear, Compositing::Average),
            7 => (TransferFunction::Linear, Compositing::AttenuatedMip),
            8 => (TransferFunction::Linear, Compositing::Additive),
            _ => (
                TransferFunction::named("viridis").unwrap(),
                Compositing::Additive,
            ),
        };
        let full = ValueRange::default_for(h.value_min, h.value_max);
        let range = if rng.below(3) == 0 {
            // A window inside the data range: zero_max > minimum, so samples are skipped.
            let w = full.hi - full.lo;
            ValueRange {
                lo: full.lo + w * 0.3 * rng.unit(),
                hi: full.lo + w * (0.4 + 0.6 * rng.unit()),
            }
        } else {
            full
        };
        let classifier = Classifier::new(&tf, range, comp, camera.step, h.voxel_type)
            .unwrap()
            .with_attenuation([0.05, 0.0, 0.5, 3.0][case as usize % 4])
            .unwrap();
        let mut opts = KernelOptions {
            simd: Simd::Scalar,
            skip_cells: true,
        };
        let (want, wc, wm) = render_resident(&view, s.grid(), &bricks, &classifier, &opts);
        assert!(wm.is_empty());
        // Leaping over empty cells is exact too.
        opts.skip_cells = false;
        let (plain, pc, _) = render_resident(&view, s.grid(), &bricks, &classifier, &opts);
        opts.skip_cells = true;
        let leaps = (0..want.data.len())
            .filter(|&i| want.data[i].to_bits() != plain.data[i].to_bits())
            .count();
        assert_eq!(
            leaps, 0,
            "case {case}: leaping over empty cells changed {leaps} values"
        );
        assert_eq!(
            pc, wc,
            "case {case}: leaping changed the count of samples visited"
        );
        // Bricks with empty cells that rays entered: where the scalar kernel leapt and
        // packets skipped loads.
        leapt += bricks
            .iter()
            .flatten()
            .filter(|b| {
                b.computed_cell_max()
                    .is_some_and(|c| c.iter().any(|&m| m <= classifier.zero_max()))
            })
            .count();
        for &k in &kernels {
            opts.simd = k;
            let (got, gc, gm) = render_resident(&view, s.grid(), &bricks, &classifier, &opts);
            assert!(gm.is_empty());
            let diff: Vec<usize> = (0..want.data.len())
                .filter(|&i| want.data[i].to_bits() != got.data[i].to_bits())
                .collect();
            assert!(
                diff.is_empty(),
                "case {case}: {} kernel differs from scalar in {} of {} values (first at {}: \
                 {} vs {}); {ty} {:?} K={brick} halo={halo} {:?} {tf:?} {comp:?} range {range:?}",
                k.name(),
                diff.len(),
                want.data.len(),
                diff[0],
                got.data[diff[0]],
                want.data[diff[0]],
                h.dims,
                camera,
            );
            // Samples visited agree: leapt samples count as visited.
            assert_eq!(
                wc,
                gc,
                "case {case}: {} kernel sample counts differ",
                k.name()
            );
            opts.skip_cells = false;
            let (got_plain, gpc, _) = render_resident(&view, s.grid(), &bricks, &classifier, &opts);
            opts.skip_cells = true;
            assert!(
                (0..want.data.len()).all(|i| got_plain.data[i].to_bits() == want.data[i].to_bits()),
                "case {case}: {} kernel without cell skipping differs",
                k.name()
            );
            assert_eq!(
                pc,
                gpc,
                "case {case}: {} kernel sample counts differ",
                k.name()
            );
            compared += 1;
        }
    }
    if !kernels.is_empty() {
        assert!(compared > 0, "no case was compared");
    }
    assert!(
        leapt > 0,
        "no brick had empty cells that rays entered: the cell comparison checked nothing"
    );
}
