//! Gradient shading (`docs/rendering.md` § BlinnPhong): brickcast's shaded images against the
//! float64 reference renderer (`common/reference.rs`, which has its own gradient, written from
//! the page), on the shared data sets and on synthetic volumes; seamless across bricks;
//! bit-identical across modes, thread counts, budgets and prefetch orders; the zero-gradient
//! rule; and the errors (halo below 2, MIP).
//!
//! Tolerance of the golden comparisons (8-bit levels, every channel), in two parts:
//!
//! * against the reference with the kernel's own sample positions (`Scene::kernel_positions`:
//!   f32 ray, positions rounded to 1/256; gradients, lighting and compositing in f64): within
//!   ±2 levels everywhere (`KERNEL_POSITIONS_MAX`; observed: at most 1);
//! * against the model itself (exact positions): within ±2 levels on at least 99.5 % of values
//!   (`MODEL_WITHIN2`; observed: at least 99.92 %), with no bound on the largest difference.
//!   The direction of a nearly vanishing gradient is ill-conditioned: moving a sample by the
//!   kernel's 1/512-voxel rounding can turn a zero gradient (ambient only) into a tiny one
//!   (fully lit), e.g. 103 levels at one pixel of lidc2 next to saturated voxels.
//!
//! Every comparison prints one table line (run with `--nocapture`).

mod common;

use std::time::Instant;

use brickcast_exec::{
    minimum_budget, render, ExecError, FrameRequest, Mode, PrefetchOrder, RenderOptions,
    SessionOptions, MIN_SHADING_HALO,
};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, ControlPoint, Projection, RenderError, TransferFunction,
    ValueRange,
};
use brickcast_store::{MemStorage, Phantom, Store, VoxelType, DEFAULT_BRICK};
use brickcast_testkit::shared_datasets_or_skip;
use common::cases::{bit_identical, camera, finish, view_name, VIEWS};
use common::reference::{compare, render_reference, render_store, Scene, Volume};
use common::shapes::sphere;

/// Share of values within ±2 levels of the model (exact sample positions).
const MODEL_WITHIN2: f64 = 0.995;
/// Largest difference in levels from the reference with the kernel's sample positions.
const KERNEL_POSITIONS_MAX: i32 = 2;

/// An opaque surface window: transparent below s = 0.35, nearly opaque above 0.5.
fn surface_tf(colour: bool) -> TransferFunction {
    let p = |s: f64, opacity: f64, rgb: [f64; 3]| ControlPoint { s, opacity, rgb };
    let points = if colour {
        vec![
            p(0.0, 0.0, [0.0; 3]),
            p(0.35, 0.0, [0.9, 0.3, 0.1]),
            p(0.5, 0.85, [1.0, 0.8, 0.4]),
            p(1.0, 1.0, [0.9, 0.9, 1.0]),
        ]
    } else {
        vec![
            p(0.0, 0.0, [0.0; 3]),
            p(0.35, 0.0, [0.6; 3]),
            p(0.5, 0.85, [0.9; 3]),
            p(1.0, 1.0, [1.0; 3]),
        ]
    };
    TransferFunction::Points {
        points,
        grey: !colour,
    }
}

fn phantom(dims: [u64; 3], ty: VoxelType) -> Volume {
    Volume::from_source(&mut Phantom::new(dims, ty, 7))
}

/// The shaded scene: default coefficients.
fn shaded(vol: &Volume, cam: Camera, tf: TransferFunction) -> Scene {
    let mut scene = Scene::new(vol, cam);
    scene.tf = tf;
    scene.shading = Some(BlinnPhong::default());
    scene
}

/// Renders `scene` with brickcast (conventional mode) from `store` and with the reference (model
/// positions and kernel positions), prints the table lines and checks both tolerances.
fn check_store(
    label: &str,
    store: &Store<MemStorage>,
    vol: &Volume,
    scene: &Scene,
) -> Result<(), String> {
    let mut opts = scene.options(0);
    opts.frame.mode = Mode::Conventional;
    let image = render_store(store, &opts);
    let reference = render_reference(vol, scene);
    assert!(
        reference.data.iter().any(|&v| v > 0.05),
        "{label}: the reference image is black (nothing to compare)"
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
    cmp.check(&label, 1.0, KERNEL_POSITIONS_MAX)
}

fn check(label: &str, vol: &Volume, scene: &Scene) -> Result<(), String> {
    check_store(
        label,
        &vol.store(DEFAULT_BRICK, MIN_SHADING_HALO),
        vol,
        scene,
    )
}

// ---------------------------------------------------------------------------------------------
// Golden: shared data sets
// ---------------------------------------------------------------------------------------------

/// Every shared data set, shaded with the default linear transfer function, and CThead with
/// the README's bone window, against the reference.
#[test]
fn shaded_shared_datasets() {
    let Some(sets) = shared_datasets_or_skip("shaded_shared_datasets") else {
        return;
    };
    let mut failures = Vec::new();
    for d in &sets {
        let vol = Volume::load(d);
        let store = vol.store(DEFAULT_BRICK, MIN_SHADING_HALO);
        for view in [VIEWS[1], VIEWS[2]] {
            let label = format!("{} shaded view {}", d.name, view_name(view));
            let scene = shaded(&vol, camera(view, 160), TransferFunction::Linear);
            failures.extend(check_store(&label, &store, &vol, &scene).err());
        }
        if d.name == "cthead" {
            let tf_file = concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../docs/examples/cthead-bone-grey.tf"
            );
            let (tf, range) = TransferFunction::from_file(tf_file.as_ref()).expect("bone tf");
            for view in [[0.0, 1.0, 0.15], VIEWS[1]] {
                let label = format!("cthead bone shaded step 0.5 view {}", view_name(view));
                let mut scene = shaded(
                    &vol,
                    Camera {
                        step: 0.5,
                        up: [0.0, 0.0, -1.0],
                        ..camera(view, 192)
                    },
                    tf.clone(),
                );
                if let Some([lo, hi]) = range {
                    scene.range = ValueRange { lo, hi };
                }
                failures.extend(check_store(&label, &store, &vol, &scene).err());
            }
        }
    }
    finish(failures);
}

// ---------------------------------------------------------------------------------------------
// Golden: synthetic volumes
// ---------------------------------------------------------------------------------------------

/// Spheres (every voxel type, anisotropic spacing, perspective, colour) and phantoms.
#[test]
fn shaded_synthetic_volumes() {
    let mut failures = Vec::new();
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        let vol = sphere([40, 36, 32], ty, [1.0; 3]);
        for view in VIEWS {
            let label = format!("sphere {ty} surface view {}", view_name(view));
            failures.extend(
                check(
                    &label,
                    &vol,
                    &shaded(&vol, camera(view, 96), surface_tf(false)),
                )
                .err(),
            );
        }
    }
    let aniso = sphere([48, 40, 20], VoxelType::U16, [0.8, 1.0, 2.0]);
    for view in [VIEWS[1], VIEWS[2]] {
        let label = format!("sphere u16 spacing 0.8,1,2 colour view {}", view_name(view));
        let scene = shaded(&aniso, camera(view, 96), surface_tf(true));
        failures.extend(check(&label, &aniso, &scene).err());
    }
    let cam = Camera {
        projection: Projection::Perspective { fov_degrees: 40.0 },
        ..camera(VIEWS[2], 96)
    };
    failures.extend(
        check(
            "sphere u16 spacing 0.8,1,2 perspective 40",
            &aniso,
            &shaded(&aniso, cam, surface_tf(false)),
        )
        .err(),
    );
    for ty in [VoxelType::U8, VoxelType::U16] {
        let vol = phantom([64, 56, 48], ty);
        for (tf, name) in [
            (TransferFunction::Linear, "linear"),
            (TransferFunction::named("bone").unwrap(), "bone"),
        ] {
            let label = format!("phantom {ty} {name} step 0.7 view 1,1,1");
            let mut scene = shaded(
                &vol,
                Camera {
                    step: 0.7,
                    ..camera(VIEWS[1], 128)
                },
                tf,
            );
            scene.shading = Some(BlinnPhong {
                ka: 0.2,
                kd: 0.6,
                ks: 0.5,
                shininess: 12.0,
            });
            failures.extend(check(&label, &vol, &scene).err());
        }
    }
    finish(failures);
}

// ---------------------------------------------------------------------------------------------
// Seams, modes, rules
// ---------------------------------------------------------------------------------------------

/// No brick boundaries: a smooth sphere rendered shaded from 8³ bricks, 13³ bricks and one
/// single 64³ brick (halos 2 and 3) gives the same image bit for bit — every brick's halo
/// holds the same voxels, and the gradient is computed from them by the same arithmetic —
/// and that image is within the shaded tolerance of the reference.
#[test]
fn shading_is_seamless_across_bricks() {
    let vol = sphere([64, 64, 64], VoxelType::U16, [1.0; 3]);
    for view in [VIEWS[1], VIEWS[2]] {
        let scene = shaded(&vol, camera(view, 128), surface_tf(false));
        let mut opts = scene.options(2);
        opts.frame.mode = Mode::Conventional;
        let one = render_store(&vol.store(64, 2), &opts);
        assert_eq!(vol.store(64, 2).grid().brick_count(), 1);
        for (brick, halo) in [(8, 2), (13, 2), (8, 3), (64, 3)] {
            let img = render_store(&vol.store(brick, halo), &opts);
            if let Err(e) = bit_identical(&img, &one) {
                panic!(
                    "view {}: {brick}³ bricks (halo {halo}) differ from one 64³ brick: {e}",
                    view_name(view)
                );
            }
        }
        let label = format!("sphere 64³ seam view {}", view_name(view));
        check(&label, &vol, &scene).unwrap();
    }
}

/// Shaded images are bit-identical in every mode, with any thread count, memory budget and
/// prefetch order.
#[test]
fn shaded_images_are_identical_in_every_mode() {
    let vol = phantom([48, 40, 36], VoxelType::U16);
    let store = vol.store(8, MIN_SHADING_HALO);
    let min = minimum_budget(&store);
    for (tf, view) in [
        (surface_tf(false), VIEWS[1]),
        (TransferFunction::named("viridis").unwrap(), VIEWS[2]),
        (TransferFunction::Linear, [0.0, -1.0, 0.2]),
    ] {
        let mut base = shaded(&vol, camera(view, 61), tf).options(1);
        base.frame.camera.height = 47;
        base.frame.mode = Mode::Conventional;
        let reference = render_store(&store, &base);
        for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
            for threads in [1, 2, 3] {
                for memory in [None, Some(min), Some(3 * min)] {
                    for prefetch in PrefetchOrder::ALL {
                        if mode == Mode::Conventional
                            && (memory.is_some() || prefetch != base.frame.prefetch)
                        {
                            continue;
                        }
                        let opts = RenderOptions {
                            frame: FrameRequest {
                                mode,
                                prefetch,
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
                                 {prefetch:?}: {e}",
                                view_name(view)
                            );
                        }
                    }
                }
            }
        }
    }
}

/// BlinnPhong changes the image (the test above would pass for a shader that ignored it), and
/// lights a sphere as a headlight does: brightest where the surface faces the camera.
#[test]
fn shading_follows_the_headlight() {
    let vol = sphere([48, 48, 48], VoxelType::U8, [1.0; 3]);
    let scene = shaded(&vol, camera([0.0, 0.0, 1.0], 64), surface_tf(false));
    let store = vol.store(16, MIN_SHADING_HALO);
    let lit = render_store(&store, &scene.options(1));
    let flat = render_store(
        &store,
        &RenderOptions {
            frame: FrameRequest {
                shading: None,
                ..scene.options(1).frame.clone()
            },
            session: scene.options(1).session.clone(),
        },
    );
    assert!(
        bit_identical(&lit, &flat).is_err(),
        "shading changed nothing"
    );
    // Row through the centre: facing the light (centre) vs grazing (near the silhouette).
    let row = &lit.data[32 * 64..33 * 64];
    let centre = row[31].max(row[32]);
    let edge_x = (0..32)
        .find(|&x| row[x] > 0.3)
        .expect("the sphere is in the row");
    assert!(
        centre > 1.15 * row[edge_x + 1],
        "centre {centre} is not clearly brighter than near the rim {} (x = {})",
        row[edge_x + 1],
        edge_x + 1
    );
    // Facing the light the factor is ka + kd + ks = 1.3 on an opaque surface of grey ≈ 0.9.
    let unlit_centre = flat.data[32 * 64 + 32];
    assert!(
        lit.data[32 * 64 + 32] > 1.2 * unlit_centre,
        "centre {} vs unshaded {unlit_centre}",
        lit.data[32 * 64 + 32]
    );
}

/// Where the gradient is zero there is no normal: the sample keeps `ka` times its colour and
/// gets no highlight. A constant volume therefore renders as `ka` times its unshaded image.
#[test]
fn zero_gradient_gives_ambient_only() {
    for ty in [VoxelType::U8, VoxelType::F32] {
        let vol = Volume::from_fn([20, 18, 16], ty, [1.0, 1.5, 0.7], |_| 120.0);
        let store = vol.store(8, MIN_SHADING_HALO);
        let mut scene = shaded(
            &vol,
            camera(VIEWS[2], 40),
            TransferFunction::named("hot").unwrap(),
        );
        scene.range = ValueRange { lo: 0.0, hi: 255.0 };
        scene.shading = Some(BlinnPhong {
            ka: 0.25,
            ..BlinnPhong::default()
        });
        let lit = render_store(&store, &scene.options(1));
        let flat = render_store(
            &store,
            &RenderOptions {
                frame: FrameRequest {
                    shading: None,
                    ..scene.options(1).frame.clone()
                },
                session: scene.options(1).session.clone(),
            },
        );
        let mut covered = 0;
        for (px, (l, f)) in lit.data.chunks(4).zip(flat.data.chunks(4)).enumerate() {
            assert_eq!(
                l[3].to_bits(),
                f[3].to_bits(),
                "{ty} pixel {px}: opacity changed"
            );
            for c in 0..3 {
                assert!(
                    (l[c] - 0.25 * f[c]).abs() <= 1e-5 * f[c].max(1e-3),
                    "{ty} pixel {px} channel {c}: {} vs 0.25·{}",
                    l[c],
                    f[c]
                );
            }
            covered += (f[3] > 0.0) as usize;
        }
        assert!(
            covered > 100,
            "{ty}: the volume covers only {covered} pixels"
        );
    }
}

/// A store with a halo of 1 is refused with one line naming it and saying how to fix it; MIP
/// is refused with shading.
#[test]
fn shading_needs_halo_two_and_emission_absorption() {
    let vol = sphere([24, 24, 24], VoxelType::U8, [1.0; 3]);
    let opts = RenderOptions {
        frame: FrameRequest {
            shading: Some(BlinnPhong::default()),
            camera: camera(VIEWS[1], 16),
            ..FrameRequest::default()
        },
        session: SessionOptions::default(),
    };
    let store = vol.store(8, 1);
    for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
        let o = RenderOptions {
            frame: FrameRequest {
                mode,
                ..opts.frame.clone()
            },
            session: opts.session.clone(),
        };
        match render(&store, &o, Instant::now()) {
            Err(e @ ExecError::ShadingHalo { halo: 1, .. }) => {
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "{msg}");
                assert!(msg.starts_with("test-volume: "), "{msg}");
                assert!(msg.contains("--halo 2"), "{msg}");
            }
            other => panic!("{mode:?}: expected the halo error, got {other:?}"),
        }
    }
    let mip = RenderOptions {
        frame: FrameRequest {
            compositing: Compositing::Mip,
            ..opts.frame.clone()
        },
        session: opts.session.clone(),
    };
    match render(&vol.store(8, 2), &mip, Instant::now()) {
        Err(ExecError::Render(RenderError::Shading(m))) => assert!(m.contains("MIP"), "{m}"),
        other => panic!("expected the MIP error, got {other:?}"),
    }
    // Halo 2 renders.
    render(&vol.store(8, 2), &opts, Instant::now()).expect("halo 2 renders");
}
