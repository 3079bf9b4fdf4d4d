//! Rendering a coarser level of a multiresolution store (`FrameRequest::level`):
//!
//! * level L = 1, 2, 3 of generated volumes of every voxel type, with odd dims and anisotropic
//!   spacing, against the float64 reference rendering of the box-averaged volume (the level
//!   recomputed from level 0 by the testkit's independent implementation of the level rule),
//!   within the accuracy contract: the level-0 camera, samples every `2^L·Δ` from the same ray
//!   origins, in level L's grid (spacing `2^L·s₀`, voxel 0 at `(2^L − 1)/2·s₀`), opacity
//!   corrected for `2^L·step`; with colour, MIP, shading, crops, backgrounds and the other
//!   camera options too, bit-identical in every mode;
//! * every level of a volume shows level 0's optical depth (a uniform medium looks the same at
//!   every level), which the reference does not decide for the renderer;
//! * `LevelChoice::Auto { bias }` picks the level its rule says (the finest level whose voxels
//!   are at least `bias` pixels on screen), checked numerically over zooms, image sizes,
//!   projections, spacings and biases;
//! * bad levels and biases are refused.
//!
//! Run with `--nocapture` for one table line per comparison (see `golden.rs`).

mod common;
mod modes_common;

use std::time::Instant;

use brickcast_exec::{
    CancelToken, ExecError, FrameRequest, LevelChoice, Mode, Renderer, SessionOptions,
};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{Levels, MemStorage, Phantom, Store, VoxelType};
use brickcast_testkit::{Content, RawVolume, Rng};
use common::reference::{
    compare, level_offset, reference_auto_level, render_reference_grid, Scene, Volume,
};
use modes_common::bit_difference;

const ORTHO: Projection = Projection::Orthographic;
const PERSP: Projection = Projection::Perspective { fov_degrees: 30.0 };

fn phantom(dims: [u64; 3], ty: VoxelType, spacing: [f64; 3], seed: u64) -> Volume {
    let mut v = Volume::from_source(&mut Phantom::new(dims, ty, seed));
    v.spacing = spacing;
    v
}

/// Volumes of every voxel type with odd dims (so the level rule replicates edges), and an f32
/// volume with non-finite voxels.
fn volumes() -> Vec<(&'static str, Volume)> {
    let mut nan = phantom([27, 31, 25], VoxelType::F32, [1.0, 1.0, 1.3], 4);
    let mut rng = Rng::new(31);
    for v in nan.values.iter_mut() {
        if rng.chance(2) {
            *v = f64::NAN;
        }
    }
    vec![
        (
            "phantom u8 45x37x29",
            phantom([45, 37, 29], VoxelType::U8, [1.0; 3], 2),
        ),
        (
            "shapes u16 39x33x27 sp 0.8,1.1,1.5",
            Volume::from_raw(
                &RawVolume::random([39, 33, 27], VoxelType::U16, Content::Shapes, 8)
                    .with_spacing([0.8, 1.1, 1.5]),
            ),
        ),
        (
            "phantom i16 35x41x23",
            phantom([35, 41, 23], VoxelType::I16, [1.0; 3], 6),
        ),
        ("phantom f32 with NaN 27x31x25 sp 1,1,1.3", nan),
    ]
}

fn has_nan(vol: &Volume) -> bool {
    vol.values.iter().any(|v| !v.is_finite())
}

fn cam(view: [f64; 3], size: u32, projection: Projection) -> Camera {
    Camera {
        view,
        width: size,
        height: size,
        projection,
        ..Camera::default()
    }
}

fn render(
    store: &Store<MemStorage>,
    scene: &Scene,
    mode: Mode,
) -> Result<(Image, brickcast_exec::RenderStats), ExecError> {
    let mut o = scene.options(2);
    o.frame.mode = mode;
    brickcast_exec::render(store, &o, Instant::now())
}

/// Renders `scene` (at its level) in every mode, checks they agree bit for bit and that the
/// stats name the level, and compares with the reference of the recomputed level `grid`
/// within the contract. Volumes with non-finite voxels are compared with the reference at the
/// kernel's documented sample positions (a sample reads a NaN voxel or not depending on which
/// side of a cell boundary it falls: see `properties.rs`, `f32_non_finite_voxels`).
fn check(
    label: &str,
    store: &Store<MemStorage>,
    vol: &Volume,
    grid: &Volume,
    scene: &Scene,
) -> Result<(), String> {
    let mut images = Vec::new();
    for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
        let (img, stats) = render(store, scene, mode).map_err(|e| format!("{label}: {e}"))?;
        if stats.level != scene.level {
            return Err(format!(
                "{label}: {mode:?} rendered level {} instead of {}",
                stats.level, scene.level
            ));
        }
        images.push((mode, img));
    }
    for (mode, img) in &images[1..] {
        if let Some(d) = bit_difference(&images[0].1, img) {
            return Err(format!("{label}: {mode:?} differs from conventional: {d}"));
        }
    }
    let scene = Scene {
        kernel_positions: has_nan(vol),
        ..scene.clone()
    };
    let reference = render_reference_grid(vol, grid, &scene);
    if !reference.data.iter().any(|&v| v > 0.05) {
        return Err(format!("{label}: the reference image is black"));
    }
    let image = &images[0].1;
    let cmp = compare(image, &reference);
    eprintln!("{}", cmp.line(label));
    cmp.check_contract(label, (image.width * image.height) as usize)
}

fn finish(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Levels against the reference
// ---------------------------------------------------------------------------------------------

/// Levels 1–3 of each volume, orthographic and perspective, linear and colour transfer
/// functions, MIP, against the reference of the box-averaged volume.
#[test]
fn levels_against_the_reference_of_the_box_averaged_volume() {
    let mut failures = Vec::new();
    for (name, vol) in volumes() {
        let store = vol.store_with_levels(8, 1, Levels::Count(3));
        assert_eq!(store.level_count(), 4);
        for l in 1..=3u32 {
            let grid = vol.level(l);
            // The store's level has the dims, spacing and offset the reference computed.
            let info = &store.levels()[l as usize];
            assert_eq!(info.dims, grid.dims.map(|d| d as u64), "{name} level {l}");
            assert_eq!(info.spacing, grid.spacing, "{name} level {l}");
            assert_eq!(
                info.offset,
                level_offset(vol.spacing, l),
                "{name} level {l}"
            );
            for (view, projection) in [
                ([0.0, 0.0, 1.0], ORTHO),
                ([1.0, 0.3, -0.8], ORTHO),
                ([-0.4, 1.0, 0.7], PERSP),
            ] {
                let mut scene = Scene::new(&vol, cam(view, 48, projection));
                scene.level = l;
                let label = format!("{name} level {l} {projection:?} view {view:?}");
                failures.extend(check(&label, &store, &vol, &grid, &scene).err());
            }
            let mut scene = Scene::new(&vol, cam([1.0, 1.0, 1.0], 48, PERSP));
            scene.level = l;
            scene.tf = TransferFunction::named("viridis").unwrap();
            scene.camera.step = 0.6;
            let label = format!("{name} level {l} viridis step 0.6");
            failures.extend(check(&label, &store, &vol, &grid, &scene).err());
            let mut scene = Scene::new(&vol, cam([0.2, -1.0, 0.5], 48, ORTHO));
            scene.level = l;
            scene.compositing = Compositing::Mip;
            let label = format!("{name} level {l} mip");
            failures.extend(check(&label, &store, &vol, &grid, &scene).err());
        }
    }
    finish(failures);
}

/// Levels with the camera options: zoom, focus, a turn, a crop (level-0 voxel coordinates) and
/// a background, and with gradient shading (halo 2).
#[test]
fn levels_with_camera_options_and_shading() {
    let mut failures = Vec::new();
    for (name, vol) in volumes().into_iter().take(3) {
        let store = vol.store_with_levels(8, 2, Levels::Count(2));
        let n = vol.dims.map(|d| d as f64);
        for l in 1..=2u32 {
            let grid = vol.level(l);
            let mut scene = Scene::new(&vol, cam([0.7, 0.4, 1.0], 48, ORTHO));
            scene.level = l;
            scene.camera.zoom = 1.8;
            scene.camera.focus = Some([n[0] * 0.4, n[1] * 0.6, n[2] * 0.5]);
            scene.camera.azimuth = 25.0;
            scene.camera.elevation = -35.0;
            scene.camera.crop = Some([2.5, n[0] - 7.0, 0.0, n[1] * 0.7, 3.0, 1e3]);
            let label = format!("{name} level {l} zoom, focus, turn, crop");
            failures.extend(check(&label, &store, &vol, &grid, &scene).err());

            let mut scene = Scene::new(&vol, cam([-1.0, 0.5, 0.2], 48, PERSP));
            scene.level = l;
            scene.background = Some([0.1, 0.2, 0.5]);
            scene.camera.crop = Some([-3.0, n[0] * 0.5 + 0.3, -3.0, 1e3, -3.0, 1e3]);
            let label = format!("{name} level {l} perspective, crop, background");
            failures.extend(check(&label, &store, &vol, &grid, &scene).err());

            let mut scene = Scene::new(&vol, cam([1.0, 0.8, 0.6], 48, ORTHO));
            scene.level = l;
            scene.shading = Some(BlinnPhong::default());
            scene.tf = TransferFunction::named("bone").unwrap();
            let label = format!("{name} level {l} shaded");
            failures.extend(check(&label, &store, &vol, &grid, &scene).err());
        }
    }
    finish(failures);
}

/// Every level shows level 0's optical depth: a uniform medium (every voxel the same) seen
/// along an axis gives `1 − (1 − α)^(length/min s₀)` at every level, because level L samples
/// `2^L` times further apart and corrects opacity for `2^L·step`. With `n₀ = 33 = 2^L·m + 1`
/// voxels every level's box is 32 long (its voxels span `[o_L, o_L + (n_L − 1)·2^L·s₀]`), and
/// the rays along z start at `z = 16 − R = −11.71…`, so every level takes exactly the samples
/// that cover those 32 units (32 at level 0, 16, 8 and 4 below): all four images have
/// `A = 1 − 0.95^32`, and `C = s·A` (the linear transfer function's grey is s), at every pixel
/// whose ray crosses the middle of the box.
#[test]
fn every_level_shows_level_zeros_optical_depth() {
    let n = 33u64;
    let vol = Volume::from_raw(&RawVolume::from_fn([n, n, n], |_| 40u8));
    let store = vol.store_with_levels(8, 1, Levels::Count(3));
    // s = 40/800 = 0.05 = α per unit length with the linear transfer function.
    let range = ValueRange { lo: 0.0, hi: 800.0 };
    let expected = 0.05 * (1.0 - 0.95f64.powi(32));
    for l in 0..=3u32 {
        let mut scene = Scene::new(&vol, cam([0.0, 0.0, 1.0], 16, ORTHO));
        scene.range = range;
        scene.level = l;
        let (img, _) = render(&store, &scene, Mode::Data).unwrap();
        // The centre 4×4 pixels' rays run along z through the middle of the box.
        for y in 6..10 {
            for x in 6..10 {
                let c = img.data[y * 16 + x] as f64;
                assert!(
                    (c - expected).abs() < 1e-4,
                    "level {l}: pixel ({x}, {y}) is {c}, level 0's optical depth gives C = {expected}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The automatic level
// ---------------------------------------------------------------------------------------------

/// `LevelChoice::Auto { bias }` against the documented rule, numerically, over volumes of
/// different spacings, projections, zooms, image sizes and biases: `Renderer::resolve_level`
/// and the level a render reports. Cases within 10⁻⁶ of a threshold are left out (the rule is a
/// comparison of real numbers; the renderer allows 10⁻⁹ of rounding), and every level must be
/// chosen somewhere.
#[test]
fn the_automatic_level_follows_its_rule() {
    let vols = [
        Volume::from_raw(&RawVolume::random(
            [61, 47, 33],
            VoxelType::U8,
            Content::Blocks,
            3,
        )),
        Volume::from_raw(
            &RawVolume::random([40, 40, 64], VoxelType::U16, Content::Shapes, 5)
                .with_spacing([0.5, 0.7, 2.0]),
        ),
    ];
    let mut rng = Rng::new(0x1e7e1);
    let mut chosen = [0u32; 8];
    let mut checked = 0;
    let mut rendered = 0;
    let mut mismatches = Vec::new();
    for vol in &vols {
        let store = vol.store_with_levels(8, 1, Levels::Auto);
        let count = store.level_count();
        assert!(count >= 4, "want several levels, got {count}");
        let renderer = Renderer::new(
            store,
            SessionOptions {
                threads: 1,
                ..SessionOptions::default()
            },
        )
        .unwrap();
        for _ in 0..300 {
            let size = [1u32, 7, 64, 100, 333, 1024, 4000][rng.below(7) as usize];
            let (w, h) = if rng.chance(50) {
                (size, 1 + rng.below(size as u64) as u32)
            } else {
                (1 + rng.below(size as u64) as u32, size)
            };
            let projection = if rng.chance(50) {
                ORTHO
            } else {
                Projection::Perspective {
                    fov_degrees: 5.0 + 150.0 * rng.unit(),
                }
            };
            let zoom = 2f64.powf(8.0 * rng.unit() - 4.0);
            let bias = [0.25, 0.5, 1.0, 1.5, 2.0, 4.0, 10.0][rng.below(7) as usize];
            let mut camera = cam([rng.unit() - 0.5, rng.unit() - 0.5, 1.0], 1, projection);
            camera.width = w;
            camera.height = h;
            camera.zoom = zoom;
            if rng.chance(30) {
                camera.focus = Some([rng.unit() * 40.0, rng.unit() * 40.0, rng.unit() * 40.0]);
            }
            if near_threshold(vol, &camera, bias, count) {
                continue;
            }
            let expected = reference_auto_level(vol.dims, vol.spacing, &camera, bias, count);
            chosen[expected as usize] += 1;
            checked += 1;
            let frame = FrameRequest {
                camera: camera.clone(),
                level: LevelChoice::Auto { bias },
                ..FrameRequest::default()
            };
            let got = renderer.resolve_level(&frame).unwrap();
            if got != expected {
                mismatches.push(format!(
                    "{:?} {w}x{h} zoom {zoom} bias {bias} focus {:?}: level {got}, rule says \
                     {expected}",
                    camera.projection, camera.focus
                ));
            }
            // A render reports the level it chose (small images only: this is about the
            // choice, not the pixels).
            if w * h <= 64 * 64 {
                let (_, stats) = renderer.render(&frame, &CancelToken::new()).unwrap();
                assert_eq!(stats.level, got, "the render's level is the resolved one");
                rendered += 1;
            }
        }
    }
    assert!(
        mismatches.is_empty(),
        "{} of {checked} cases differ from the rule:\n{}",
        mismatches.len(),
        mismatches.join("\n")
    );
    assert!(checked >= 500, "only {checked} cases away from a threshold");
    assert!(rendered >= 20, "only {rendered} cases rendered");
    eprintln!("levels chosen (0, 1, …): {chosen:?}");
    for (l, &c) in chosen.iter().take(4).enumerate() {
        assert!(c > 0, "level {l} was never chosen: {chosen:?}");
    }
}

/// Whether the rule's comparison for some level is within 10⁻⁶ (relative) of equality.
fn near_threshold(vol: &Volume, camera: &Camera, bias: f64, count: u32) -> bool {
    // The level chosen with a bias a little above and a little below: different means close.
    let lo = reference_auto_level(vol.dims, vol.spacing, camera, bias * (1.0 - 1e-6), count);
    let hi = reference_auto_level(vol.dims, vol.spacing, camera, bias * (1.0 + 1e-6), count);
    lo != hi
}

/// Hand-computed cases of the rule: a 64³ volume (spacing 1, so `R = 63·√3/2`) at 100×50
/// pixels orthographic has a pixel of `2R/100 ≈ 1.09`: level 0's voxels are smaller, level 1's
/// (2) are not, so bias 1 picks level 1, bias 0.9 level 0, bias 1.9 level 2 (its voxels are 4),
/// zoom 4 level 0 even at bias 3 (pixel 0.27, voxels 1 ≥ 0.82), and a bias beyond every
/// level the coarsest. Perspective at 60° and zoom 1: the pixel at the focus is `2·tan 30°/100
/// · R/sin 30° ≈ 1.26`.
#[test]
fn the_automatic_level_by_hand() {
    let vol = Volume::from_raw(&RawVolume::from_fn([64, 64, 64], |[x, y, z]| {
        ((x ^ y ^ z) & 0xff) as u8
    }));
    let store = vol.store_with_levels(8, 1, Levels::Auto);
    assert_eq!(store.level_count(), 4); // 64, 32, 16, 8
    let renderer = Renderer::new(store, SessionOptions::default()).unwrap();
    let r = 63.0 * 3f64.sqrt() / 2.0;
    let pixel = 2.0 * r / 100.0;
    assert!((pixel - 1.0911).abs() < 1e-3);
    let persp_pixel = 2.0 * 30f64.to_radians().tan() / 100.0 * r / 30f64.to_radians().sin();
    assert!((persp_pixel - 1.2599).abs() < 1e-3);
    let cases = [
        (ORTHO, 1.0, 1.0, 1),
        (ORTHO, 1.0, 0.9, 0),
        (ORTHO, 1.0, 1.9, 2),
        (ORTHO, 1.0, 3.5, 2),
        (ORTHO, 1.0, 3.7, 3),
        (ORTHO, 4.0, 3.0, 0),
        (ORTHO, 4.0, 4.0, 1),
        (ORTHO, 1.0, 100.0, 3),
        (ORTHO, 0.01, 1.0, 3),
        (Projection::Perspective { fov_degrees: 60.0 }, 1.0, 1.0, 1),
        (Projection::Perspective { fov_degrees: 60.0 }, 1.0, 0.79, 0),
        (Projection::Perspective { fov_degrees: 60.0 }, 1.0, 0.8, 1),
        (Projection::Perspective { fov_degrees: 60.0 }, 1.3, 1.0, 0),
    ];
    for (projection, zoom, bias, expected) in cases {
        let camera = Camera {
            width: 100,
            height: 50,
            zoom,
            projection,
            ..Camera::default()
        };
        let frame = FrameRequest {
            camera: camera.clone(),
            level: LevelChoice::Auto { bias },
            ..FrameRequest::default()
        };
        assert_eq!(
            reference_auto_level(vol.dims, vol.spacing, &camera, bias, 4),
            expected,
            "the reference rule, {projection:?} zoom {zoom} bias {bias}"
        );
        assert_eq!(
            renderer.resolve_level(&frame).unwrap(),
            expected,
            "{projection:?} zoom {zoom} bias {bias}"
        );
    }
    // A store without coarser levels: always level 0.
    let flat = Renderer::new(
        vol.store_with_levels(8, 1, Levels::Count(0)),
        SessionOptions::default(),
    )
    .unwrap();
    for bias in [0.1, 1.0, 1e6] {
        let frame = FrameRequest {
            level: LevelChoice::Auto { bias },
            ..FrameRequest::default()
        };
        assert_eq!(flat.resolve_level(&frame).unwrap(), 0);
    }
}

/// A level the store lacks, and a bias that is not positive and finite, are refused with an
/// error that says so; level 0 always exists.
#[test]
fn bad_levels_and_biases_are_refused() {
    let vol = phantom([20, 20, 20], VoxelType::U8, [1.0; 3], 1);
    let renderer = Renderer::new(
        vol.store_with_levels(8, 1, Levels::Count(1)),
        SessionOptions::default(),
    )
    .unwrap();
    let mut frame = FrameRequest::default();
    frame.camera.width = 8;
    frame.camera.height = 8;
    for (level, words) in [
        (LevelChoice::Fixed(2), &["level 2", "2 levels"][..]),
        (LevelChoice::Fixed(u32::MAX), &["does not exist"][..]),
        (LevelChoice::Auto { bias: 0.0 }, &["bias"][..]),
        (LevelChoice::Auto { bias: -1.0 }, &["bias"][..]),
        (LevelChoice::Auto { bias: f64::NAN }, &["bias"][..]),
        (
            LevelChoice::Auto {
                bias: f64::INFINITY,
            },
            &["bias"][..],
        ),
    ] {
        let f = FrameRequest {
            level,
            ..frame.clone()
        };
        for mode in [Mode::Data, Mode::Conventional] {
            let f = FrameRequest { mode, ..f.clone() };
            let e = renderer
                .render(&f, &CancelToken::new())
                .err()
                .unwrap_or_else(|| panic!("{level:?} rendered"));
            let msg = e.to_string();
            for w in words {
                assert!(msg.contains(w), "{level:?}: `{msg}` does not say `{w}`");
            }
            let e = renderer
                .render_progressive(&f, &CancelToken::new(), |_, _, _| {})
                .err()
                .unwrap_or_else(|| panic!("{level:?} rendered progressively"));
            assert_eq!(e.to_string(), msg);
        }
    }
    for l in 0..2 {
        let f = FrameRequest {
            level: LevelChoice::Fixed(l),
            ..frame.clone()
        };
        renderer.render(&f, &CancelToken::new()).unwrap();
    }
}
