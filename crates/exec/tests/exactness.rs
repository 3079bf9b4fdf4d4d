//! Dense exactness: on every shared data set, for seeded random views, transfer functions,
//! value ranges and compositing modes, every execution mode × skipping on/off (transparent
//! bricks, empty cells, occluded bricks) × every kernel this CPU runs (scalar, AVX2, AVX-512)
//! gives the same image, bit for bit, as the conventional mode with the scalar kernel and no
//! skipping.
//!
//! Skips with a printed reason when `../shared/data` is absent (fails under CI: the testkit's
//! `shared_datasets_or_skip`); the random-volume tests in
//! `modes.rs`, `properties.rs` and `crates/render/tests/packet.rs` cover the same switches
//! without it. `BRICKCAST_EXACT_VIEWS=N` renders N views per data set (default 3).

mod common;

use std::time::Instant;

use brickcast_exec::{render, Mode, RenderOptions};
use brickcast_render::{Compositing, Image, Projection, Simd, TransferFunction, ValueRange};
use brickcast_testkit::{shared_datasets_or_skip, Rng};
use common::reference::Volume;

fn first_difference(a: &Image, b: &Image) -> Option<String> {
    if a.data.len() != b.data.len() {
        return Some(format!("{} vs {} values", a.data.len(), b.data.len()));
    }
    let diff: Vec<usize> = (0..a.data.len())
        .filter(|&i| a.data[i].to_bits() != b.data[i].to_bits())
        .collect();
    diff.first().map(|&i| {
        format!(
            "{} of {} values differ, first at {i}: {} vs {}",
            diff.len(),
            a.data.len(),
            a.data[i],
            b.data[i]
        )
    })
}

#[test]
fn every_mode_kernel_and_skip_setting_agrees_on_shared_data() {
    let Some(datasets) =
        shared_datasets_or_skip("every_mode_kernel_and_skip_setting_agrees_on_shared_data")
    else {
        return;
    };
    let views: u64 = std::env::var("BRICKCAST_EXACT_VIEWS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let kernels: Vec<Simd> = Simd::ALL
        .into_iter()
        .filter(|k| {
            let ok = k.available();
            if !ok {
                brickcast_testkit::not_tested(
                    "exactness",
                    &format!("the {} kernel against the reference renderer", k.name()),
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
    let mut compared = 0;
    let mut skipped_bricks = 0;
    for (n, d) in datasets.iter().enumerate() {
        let vol = Volume::load(d);
        let mut rng = Rng::new(0xE8AC7 + n as u64);
        let brick = [16, 32][n % 2];
        let store = vol.store(brick, 1);
        let h = store.header();
        for v in 0..views {
            let mut o = RenderOptions::default();
            o.frame.camera.width = 64 + (rng.next_u64() % 64) as u32;
            o.frame.camera.height = 64 + (rng.next_u64() % 64) as u32;
            o.frame.camera.view = if v == 0 {
                [0.0, 0.0, 1.0]
            } else {
                [
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0 + 1e-3,
                ]
            };
            if rng.next_u64().is_multiple_of(3) {
                o.frame.camera.projection = Projection::Perspective {
                    fov_degrees: 20.0 + 30.0 * rng.unit(),
                };
            }
            o.frame.camera.step = [1.0, 0.5, 1.7][(rng.next_u64() % 3) as usize];
            match rng.next_u64() % 8 {
                0 => {}
                1 => o.frame.transfer = TransferFunction::named("bone").unwrap(),
                2 => o.frame.transfer = TransferFunction::named("viridis").unwrap(),
                3 => o.frame.compositing = Compositing::Mip,
                4 => o.frame.compositing = Compositing::MinIp,
                5 => o.frame.compositing = Compositing::Average,
                6 => o.frame.compositing = Compositing::AttenuatedMip,
                _ => {
                    o.frame.transfer = TransferFunction::named("hot").unwrap();
                    o.frame.compositing = Compositing::Additive;
                }
            }
            if rng.next_u64().is_multiple_of(2) {
                // A window inside the data: dim bricks become transparent and are skipped.
                let w = h.value_max - h.value_min;
                let lo = h.value_min + w * (0.1 + 0.4 * rng.unit());
                o.frame.range = Some(ValueRange {
                    lo,
                    hi: lo + w * (0.2 + 0.5 * rng.unit()),
                });
            }
            let label = format!(
                "{} view {:?} {}x{} {:?} step {} {:?} {:?} range {:?}",
                d.name,
                o.frame.camera.view,
                o.frame.camera.width,
                o.frame.camera.height,
                o.frame.camera.projection,
                o.frame.camera.step,
                o.frame.transfer,
                o.frame.compositing,
                o.frame.range
            );
            let run = |mode: Mode, skip: bool, simd: Simd| {
                let mut o = o.clone();
                o.frame.mode = mode;
                o.frame.skip_empty = skip;
                // Occlusion skipping goes with the other kinds (it changes only what is read).
                o.frame.skip_occluded = skip;
                o.frame.simd = simd;
                render(&store, &o, Instant::now())
                    .unwrap_or_else(|e| panic!("{label}: {mode:?} skip={skip} {simd:?}: {e}"))
            };
            let (want, _) = run(Mode::Conventional, false, Simd::Scalar);
            assert!(
                want.data.iter().all(|x| x.is_finite()),
                "{label}: non-finite value"
            );
            for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
                for skip in [false, true] {
                    for &simd in &kernels {
                        let (got, stats) = run(mode, skip, simd);
                        if let Some(diff) = first_difference(&want, &got) {
                            panic!(
                                "{label}: {mode:?} skip={skip} kernel {} differs from \
                                 conventional/scalar/no-skip: {diff}",
                                simd.name()
                            );
                        }
                        skipped_bricks += stats.bricks_skipped;
                        compared += 1;
                    }
                }
            }
        }
    }
    eprintln!("{compared} renders compared bit for bit; {skipped_bricks} bricks skipped in all");
    assert!(compared > 0);
    assert!(
        skipped_bricks > 0,
        "no render skipped a brick: the skip-on/off comparison checked nothing"
    );
}
