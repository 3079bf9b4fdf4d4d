//! Isosurfaces (`docs/rendering.md` § Isosurface): brickcast's `iso` images against the
//! float64 reference renderer (`common/reference.rs`, which finds the crossing and its
//! gradient in f64, written from the page), on synthetic volumes of every voxel type and on
//! the shared data sets; bit-identical across execution modes, kernels, thread counts, budgets,
//! prefetch orders, brick sizes and skipping; rays that never cross are background; and the
//! errors. (That bricks behind the surface are not read is `occlusion.rs`'s.)
//!
//! Tolerance (8-bit levels, every channel): against the reference with the kernel's sample
//! positions, ±2 levels on at least 99.9 % of values (observed: at least 99.97 %); against the
//! model (exact positions), on at least 99.5 % (observed: 99.87 %). Neither bounds the largest difference: a ray that grazes the surface
//! can cross it in one and not in the other (the kernel compares fixed-point values, the
//! reference f64 ones), which is the whole pixel.
//!
//! Every comparison prints one table line (run with `--nocapture`).

mod common;

use std::time::Instant;

use brickcast_exec::{
    minimum_budget, render, ExecError, FrameRequest, Mode, PrefetchOrder, RenderOptions,
    SessionOptions, MIN_SHADING_HALO,
};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, Simd, TransferFunction, ValueRange,
};
use brickcast_store::{MemStorage, Phantom, Store, VoxelType, DEFAULT_BRICK};
use brickcast_testkit::shared_datasets_or_skip;
use common::cases::{bit_identical, camera, finish, view_name, VIEWS};
use common::reference::{compare, render_reference, render_store, Scene, Volume};
use common::shapes::sphere;

const MODEL_WITHIN2: f64 = 0.995;
const KERNEL_POSITIONS_WITHIN2: f64 = 0.999;

/// The iso scene at `threshold` (data units).
fn iso(vol: &Volume, cam: Camera, threshold: f64) -> Scene {
    let mut scene = Scene::new(vol, cam);
    scene.compositing = Compositing::Iso;
    scene.iso_threshold = Some(threshold);
    scene
}

/// Renders `scene` with brickcast (data-driven mode) from `store` and with the reference
/// (model and kernel positions); prints the table lines and checks both tolerances. Returns
/// brickcast's image.
fn check_store(
    label: &str,
    store: &Store<MemStorage>,
    vol: &Volume,
    scene: &Scene,
) -> Result<Image, String> {
    let image = render_store(store, &scene.options(0));
    let reference = render_reference(vol, scene);
    let lit = reference.data.iter().filter(|&&v| v > 0.05).count();
    assert!(
        lit * 20 > reference.data.len(),
        "{label}: the reference shows almost no surface ({lit} values)"
    );
    let cmp = compare(&image, &reference);
    eprintln!("{}", cmp.line(label));
    cmp.check(label, MODEL_WITHIN2, 255)?;
    let kp = Scene {
        kernel_positions: true,
        ..scene.clone()
    };
    let cmp = compare(&image, &render_reference(vol, &kp));
    let label = format!("{label} (kernel positions)");
    eprintln!("{}", cmp.line(&label));
    cmp.check(&label, KERNEL_POSITIONS_WITHIN2, 255)?;
    Ok(image)
}

fn check(label: &str, vol: &Volume, scene: &Scene) -> Result<Image, String> {
    check_store(
        label,
        &vol.store(DEFAULT_BRICK, MIN_SHADING_HALO),
        vol,
        scene,
    )
}

fn max_of(ty: VoxelType) -> f64 {
    match ty {
        VoxelType::U8 => 255.0,
        VoxelType::U16 => 4000.0,
        VoxelType::I16 => 2000.0,
        VoxelType::F32 => 1.0,
    }
}

/// Spheres of every voxel type (the surface at a third and at two thirds of the range),
/// anisotropic spacing, perspective, a coloured transfer function, a non-default shading and
/// a phantom, against the reference.
#[test]
fn iso_matches_the_reference() {
    let mut failures = Vec::new();
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        let vol = sphere([40, 36, 32], ty, [1.0; 3]);
        for (view, frac) in [(VIEWS[0], 0.33), (VIEWS[1], 0.67), (VIEWS[2], 0.5)] {
            let t = frac * max_of(ty);
            let label = format!("sphere {ty} iso {t} view {}", view_name(view));
            failures.extend(check(&label, &vol, &iso(&vol, camera(view, 96), t)).err());
        }
    }
    let aniso = sphere([48, 40, 20], VoxelType::U16, [0.8, 1.0, 2.0]);
    let mut scene = iso(&aniso, camera(VIEWS[2], 96), 1500.0);
    scene.tf = TransferFunction::named("viridis").unwrap();
    failures.extend(
        check(
            "sphere u16 spacing 0.8,1,2 viridis iso 1500",
            &aniso,
            &scene,
        )
        .map(|img| assert_eq!(img.channels, 4, "a coloured surface is RGBA"))
        .err(),
    );
    let mut scene = iso(
        &aniso,
        Camera {
            projection: Projection::Perspective { fov_degrees: 40.0 },
            step: 0.5,
            ..camera(VIEWS[1], 96)
        },
        2500.0,
    );
    scene.shading = Some(BlinnPhong {
        ka: 0.1,
        kd: 0.6,
        ks: 0.6,
        shininess: 8.0,
    });
    failures.extend(
        check(
            "sphere u16 perspective 40 step 0.5 iso 2500",
            &aniso,
            &scene,
        )
        .err(),
    );
    let ph = Volume::from_source(&mut Phantom::new([64, 56, 48], VoxelType::U8, 7));
    failures.extend(
        check(
            "phantom u8 iso 100 view 1,1,1",
            &ph,
            &iso(&ph, camera(VIEWS[1], 128), 100.0),
        )
        .err(),
    );
    finish(failures);
}

/// Every shared data set at a threshold a third of the way up its range, and CThead's bone.
#[test]
fn iso_on_shared_datasets() {
    let Some(sets) = shared_datasets_or_skip("iso_on_shared_datasets") else {
        return;
    };
    let mut failures = Vec::new();
    for d in &sets {
        let vol = Volume::load(d);
        let store = vol.store(DEFAULT_BRICK, MIN_SHADING_HALO);
        let (lo, hi) = vol.min_max();
        let t = if d.name == "cthead" {
            1150.0
        } else {
            lo + (hi - lo) / 3.0
        };
        let label = format!("{} iso {t} view {}", d.name, view_name(VIEWS[1]));
        failures
            .extend(check_store(&label, &store, &vol, &iso(&vol, camera(VIEWS[1], 160), t)).err());
    }
    finish(failures);
}

/// The same image in every execution mode, thread count, memory budget, prefetch order and
/// kernel request, with skipping and occlusion on and off, and from other brick sizes.
#[test]
fn iso_images_are_identical_everywhere() {
    let vol = Volume::from_source(&mut Phantom::new([48, 40, 36], VoxelType::U16, 7));
    let store = vol.store(8, MIN_SHADING_HALO);
    let min = minimum_budget(&store);
    let (lo, hi) = vol.min_max();
    for (view, tf) in [
        (VIEWS[1], TransferFunction::Linear),
        (VIEWS[2], TransferFunction::named("hot").unwrap()),
    ] {
        let mut scene = iso(&vol, camera(view, 61), lo + 0.4 * (hi - lo));
        scene.tf = tf;
        scene.range = ValueRange { lo, hi };
        scene.camera.height = 47;
        let mut base = scene.options(1);
        base.frame.mode = Mode::Conventional;
        let reference = render_store(&store, &base);
        assert!(reference.data.iter().any(|&v| v > 0.1), "no surface");
        for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
            for threads in [1, 2, 3] {
                for memory in [None, Some(min), Some(3 * min)] {
                    for prefetch in PrefetchOrder::ALL {
                        for (skip_empty, skip_occluded) in [(true, true), (false, false)] {
                            if mode == Mode::Conventional
                                && (memory.is_some() || prefetch != base.frame.prefetch)
                            {
                                continue;
                            }
                            let opts = RenderOptions {
                                frame: FrameRequest {
                                    mode,
                                    prefetch,
                                    skip_empty,
                                    skip_occluded,
                                    simd: if threads == 2 {
                                        Simd::Scalar
                                    } else {
                                        Simd::Auto
                                    },
                                    group: if threads == 3 { 2 } else { 1 },
                                    ..base.frame.clone()
                                },
                                session: SessionOptions {
                                    threads,
                                    memory,
                                    ..base.session.clone()
                                },
                            };
                            let img = render_store(&store, &opts);
                            if let Err(e) = bit_identical(&img, &reference) {
                                panic!(
                                    "view {}: {mode:?}, {threads} threads, memory {memory:?}, \
                                     {prefetch:?}, skipping {skip_empty}: {e}",
                                    view_name(view)
                                );
                            }
                        }
                    }
                }
            }
        }
        // With a halo of 3 every crossing's gradient comes from the brick that finds it, so
        // the image does not depend on where bricks end (with 2 it may, `iso.rs` in the
        // render crate says where).
        let halo3 = render_store(&vol.store(8, 3), &base);
        for brick in [13, 16, 64] {
            let img = render_store(&vol.store(brick, 3), &base);
            if let Err(e) = bit_identical(&img, &halo3) {
                panic!("{brick}³ bricks (halo 3) differ from 8³: {e}");
            }
        }
        let cmp = compare(&reference, &render_reference(&vol, &scene));
        cmp.check("phantom u16 iso (halo 2)", MODEL_WITHIN2, 255)
            .unwrap();
    }
}

/// Rays that never reach the threshold are background: transparent black, or the background
/// colour; a threshold above every value gives an empty image.
#[test]
fn rays_that_never_cross_are_background() {
    let vol = sphere([32, 32, 32], VoxelType::U8, [1.0; 3]);
    let store = vol.store(8, MIN_SHADING_HALO);
    let scene = iso(&vol, camera(VIEWS[1], 48), 300.0);
    let img = render_store(&store, &scene.options(1));
    assert!(img.data.iter().all(|&v| v == 0.0), "nothing crosses 300");
    let mut with_bg = iso(&vol, camera(VIEWS[1], 48), 128.0);
    with_bg.background = Some([0.25, 0.5, 0.75]);
    let img = render_store(&store, &with_bg.options(1));
    assert_eq!(img.channels, 3);
    // The corner pixel misses the sphere: exactly the background.
    assert_eq!(&img.data[..3], &[0.25, 0.5, 0.75]);
    let cmp = compare(&img, &render_reference(&vol, &with_bg));
    cmp.check("sphere over a background", MODEL_WITHIN2, 255)
        .unwrap();
}

/// A store with a halo of 1 is refused (the surface is always shaded), in one line naming the
/// store and the fix; a non-finite threshold is refused.
#[test]
fn iso_needs_halo_two_and_a_finite_threshold() {
    let vol = sphere([24, 24, 24], VoxelType::U8, [1.0; 3]);
    let opts = iso(&vol, camera(VIEWS[1], 16), 100.0).options(1);
    match render(&vol.store(8, 1), &opts, Instant::now()) {
        Err(e @ ExecError::ShadingHalo { halo: 1, .. }) => {
            let msg = e.to_string();
            assert!(!msg.contains('\n') && msg.contains("--halo 2"), "{msg}");
        }
        other => panic!("expected the halo error, got {other:?}"),
    }
    let mut bad = opts.clone();
    bad.frame.iso_threshold = Some(f64::NAN);
    assert!(render(&vol.store(8, 2), &bad, Instant::now()).is_err());
}
