//! The camera options of `docs/rendering.md` § Camera, § Samples and § Output — `zoom`,
//! `focus`, `azimuth`/`elevation`, `crop` and `background` — alone and combined, orthographic
//! and perspective:
//!
//! * the defaults are bit-identical to the same values given explicitly (zoom 1, the focus at
//!   the box centre, no turn, a crop of the whole box or more), so images rendered before the
//!   options existed are unchanged;
//! * against the float64 reference renderer (`common/reference.rs`, which implements the options
//!   from the page) within the accuracy contract (`Comparison::check_contract`), on generated
//!   volumes of every voxel type, random combinations from seeds, and a shared data set;
//! * against their documented meaning without the reference's reading of it: an azimuth of 90°
//!   or 180°, or an elevation of 90°, is another view direction; zoom 2 is the centre of an
//!   image twice the size; a focus moved by whole pixels moves the image by as many pixels; a
//!   background is `C + (1 − A)·bg` of the transparent image, in f32, bit for bit;
//! * every mode gives the same bits with every option (crops skip bricks);
//! * bad values are refused with an error naming the option.
//!
//! Run with `--nocapture` for one table line per comparison (see `golden.rs`).

mod common;
mod modes_common;

use std::time::Instant;

use brickcast_exec::{ExecError, Mode, RenderOptions};
use brickcast_render::{Camera, Compositing, Image, Projection, TransferFunction};
use brickcast_store::{MemStorage, Phantom, Store, VoxelType};
use brickcast_testkit::{shared_datasets_or_skip, Content, RawVolume, Rng};
use common::reference::{compare, render_reference, RefImage, Scene, Volume};
use modes_common::bit_difference;

// ---------------------------------------------------------------------------------------------
// Volumes and helpers
// ---------------------------------------------------------------------------------------------

/// A phantom of `dims` and `ty` with `spacing`.
fn phantom(dims: [u64; 3], ty: VoxelType, spacing: [f64; 3], seed: u64) -> Volume {
    let mut v = Volume::from_source(&mut Phantom::new(dims, ty, seed));
    v.spacing = spacing;
    v
}

/// The test volumes: a u16 phantom with anisotropic spacing and odd dims, an i16 volume of
/// random shapes, an f32 phantom, a u8 phantom.
fn volumes() -> Vec<(&'static str, Volume)> {
    vec![
        (
            "phantom u16 41x36x29 sp 1,1.2,0.9",
            phantom([41, 36, 29], VoxelType::U16, [1.0, 1.2, 0.9], 5),
        ),
        (
            "shapes i16 33^3",
            Volume::from_raw(&RawVolume::random(
                [33, 33, 33],
                VoxelType::I16,
                Content::Shapes,
                17,
            )),
        ),
        (
            "phantom f32 30x34x38 sp 1.5,1,1",
            phantom([30, 34, 38], VoxelType::F32, [1.5, 1.0, 1.0], 9),
        ),
        (
            "phantom u8 40^3",
            phantom([40, 40, 40], VoxelType::U8, [1.0; 3], 3),
        ),
    ]
}

fn render(store: &Store<MemStorage>, opts: &RenderOptions) -> Result<Image, ExecError> {
    brickcast_exec::render(store, opts, Instant::now()).map(|(i, _)| i)
}

/// The camera of `size`² pixels looking along `view` (other fields default).
fn cam(view: [f64; 3], size: u32, projection: Projection) -> Camera {
    Camera {
        view,
        width: size,
        height: size,
        projection,
        ..Camera::default()
    }
}

const ORTHO: Projection = Projection::Orthographic;
const PERSP: Projection = Projection::Perspective { fov_degrees: 35.0 };

/// The centre of the volume box (world units).
fn centre(vol: &Volume) -> [f64; 3] {
    [0, 1, 2].map(|a| (vol.dims[a] - 1) as f64 * vol.spacing[a] / 2.0)
}

/// Renders `scene` in every mode (data, program, conventional), checks the three are
/// bit-identical, and compares them with the reference within the contract. A reference that
/// is black (nothing to compare) is an error unless `black_ok`, in which case brickcast must be
/// black too. Returns whether the reference image shows anything.
fn check_scene(
    label: &str,
    store: &Store<MemStorage>,
    vol: &Volume,
    scene: &Scene,
    black_ok: bool,
) -> Result<bool, String> {
    let mut images = Vec::new();
    for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
        let mut opts = scene.options(2);
        opts.frame.mode = mode;
        let img = render(store, &opts).map_err(|e| format!("{label}: {mode:?}: {e}"))?;
        images.push((mode, img));
    }
    for (mode, img) in &images[1..] {
        if let Some(d) = bit_difference(&images[0].1, img) {
            return Err(format!("{label}: {mode:?} differs from conventional: {d}"));
        }
    }
    let image = &images[0].1;
    let reference = render_reference(vol, scene);
    check_against(label, image, &reference, black_ok)?;
    Ok(reference.data.iter().any(|&v| v > 0.05))
}

/// Compares an image with a reference image within the contract, printing the table line.
fn check_against(
    label: &str,
    image: &Image,
    reference: &RefImage,
    black_ok: bool,
) -> Result<(), String> {
    let lit = reference.data.iter().any(|&v| v > 0.05);
    if !lit && !black_ok {
        return Err(format!(
            "{label}: the reference image is black (nothing to compare)"
        ));
    }
    let cmp = compare(image, reference);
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
// Defaults: the same bits as before the options existed
// ---------------------------------------------------------------------------------------------

/// `Camera::default()`'s zoom, focus, turn and crop against the same values given explicitly:
/// zoom 1, the focus at the box centre, azimuth and elevation 0 (and −0), a crop of exactly
/// the volume box and one far beyond it. Every image is bit-identical, orthographic and
/// perspective, in every mode; so is the `View` (its rays).
#[test]
fn defaults_are_bit_identical_to_the_same_values_given_explicitly() {
    let mut failures = Vec::new();
    for (name, vol) in volumes().into_iter().take(3) {
        let store = vol.store(16, 1);
        let n = vol.dims.map(|d| d as f64);
        for (view, projection) in [
            ([0.0, 0.0, 1.0], ORTHO),
            ([1.0, 0.7, -0.4], ORTHO),
            ([-0.3, 1.0, 0.5], PERSP),
        ] {
            let default = cam(view, 48, projection);
            let explicit: Vec<(&str, Camera)> = vec![
                (
                    "zoom 1",
                    Camera {
                        zoom: 1.0,
                        ..default.clone()
                    },
                ),
                (
                    "focus at the centre",
                    Camera {
                        focus: Some(centre(&vol)),
                        ..default.clone()
                    },
                ),
                (
                    "azimuth 0, elevation -0",
                    Camera {
                        azimuth: 0.0,
                        elevation: -0.0,
                        ..default.clone()
                    },
                ),
                (
                    "crop = the volume box",
                    Camera {
                        crop: Some([0.0, n[0] - 1.0, 0.0, n[1] - 1.0, 0.0, n[2] - 1.0]),
                        ..default.clone()
                    },
                ),
                (
                    "crop beyond the box",
                    Camera {
                        crop: Some([-50.0, 1e6, -1.0, n[1] + 3.0, -1e9, 1e9]),
                        ..default.clone()
                    },
                ),
                (
                    "all of them",
                    Camera {
                        zoom: 1.0,
                        focus: Some(centre(&vol)),
                        azimuth: -0.0,
                        elevation: 0.0,
                        crop: Some([0.0, n[0] - 1.0, -2.0, n[1] - 1.0, 0.0, n[2] + 0.5]),
                        ..default.clone()
                    },
                ),
            ];
            let dims = vol.dims.map(|d| d as u64);
            let v0 = default.view(dims, vol.spacing).unwrap();
            let scene = Scene::new(&vol, default.clone());
            for mode in [Mode::Conventional, Mode::Data] {
                let mut o = scene.options(2);
                o.frame.mode = mode;
                let base = render(&store, &o).unwrap();
                assert!(base.data.iter().any(|&v| v > 0.05), "{name}: black image");
                for (what, c) in &explicit {
                    let label = format!("{name} view {view:?} {projection:?} {mode:?}: {what}");
                    let v = c.view(dims, vol.spacing).unwrap();
                    let rays_same = (0..48).all(|p| v.ray(p, 47 - p) == v0.ray(p, 47 - p))
                        && v.k_max == v0.k_max
                        && (v.sample_lo, v.sample_hi) == (v0.sample_lo, v0.sample_hi);
                    if !rays_same {
                        failures.push(format!("{label}: the rays differ"));
                    }
                    let mut o = o.clone();
                    o.frame.camera = c.clone();
                    let img = render(&store, &o).unwrap();
                    if let Some(d) = bit_difference(&base, &img) {
                        failures.push(format!("{label}: {d}"));
                    }
                }
            }
        }
    }
    finish(failures);
}

// ---------------------------------------------------------------------------------------------
// Each option against the reference
// ---------------------------------------------------------------------------------------------

/// One camera option (or a background) per case, on each test volume, orthographic and
/// perspective, against the reference.
#[test]
fn each_option_against_the_reference() {
    let mut failures = Vec::new();
    for (name, vol) in volumes() {
        let store = vol.store(16, 1);
        let n = vol.dims.map(|d| d as f64);
        let c = centre(&vol);
        let ext = [0, 1, 2].map(|a| (n[a] - 1.0) * vol.spacing[a]);
        type Change = Box<dyn Fn(&mut Camera)>;
        let options: Vec<(String, Change, Option<[f64; 3]>)> = vec![
            ("zoom 0.5".into(), Box::new(|c| c.zoom = 0.5), None),
            ("zoom 2".into(), Box::new(|c| c.zoom = 2.0), None),
            ("zoom 3.3".into(), Box::new(|c| c.zoom = 3.3), None),
            (
                "focus inside, off centre".into(),
                Box::new(move |cm| {
                    cm.focus = Some([c[0] + 0.3 * ext[0], c[1] - 0.2 * ext[1], c[2] + 0.1])
                }),
                None,
            ),
            (
                "focus at a corner, zoom 1.7".into(),
                Box::new(move |cm| {
                    cm.focus = Some([0.0, ext[1], ext[2]]);
                    cm.zoom = 1.7;
                }),
                None,
            ),
            (
                "focus outside the volume".into(),
                Box::new(move |cm| cm.focus = Some([-0.2 * ext[0], c[1], 1.1 * ext[2]])),
                None,
            ),
            ("azimuth 30".into(), Box::new(|c| c.azimuth = 30.0), None),
            ("azimuth -75".into(), Box::new(|c| c.azimuth = -75.0), None),
            (
                "elevation 40".into(),
                Box::new(|c| c.elevation = 40.0),
                None,
            ),
            (
                "elevation 90 (the pole)".into(),
                Box::new(|c| c.elevation = 90.0),
                None,
            ),
            (
                "elevation 135 (past the pole)".into(),
                Box::new(|c| c.elevation = 135.0),
                None,
            ),
            (
                "azimuth 200, elevation -50".into(),
                Box::new(|c| {
                    c.azimuth = 200.0;
                    c.elevation = -50.0
                }),
                None,
            ),
            (
                "crop half in x".into(),
                Box::new(move |c| {
                    c.crop = Some([0.0, (n[0] - 1.0) / 2.0, 0.0, n[1], 0.0, n[2]]);
                }),
                None,
            ),
            (
                "crop a fractional inner box".into(),
                Box::new(move |c| {
                    c.crop = Some([
                        3.25,
                        n[0] - 6.6,
                        n[1] * 0.2 + 0.5,
                        n[1] * 0.8,
                        4.0,
                        n[2] - 4.0,
                    ])
                }),
                None,
            ),
            (
                "crop a slab of one voxel in z".into(),
                Box::new(move |c| {
                    c.crop = Some([
                        -10.0,
                        1e3,
                        -10.0,
                        1e3,
                        (n[2] / 2.0).floor(),
                        (n[2] / 2.0).floor() + 1.0,
                    ])
                }),
                None,
            ),
            (
                "crop partly outside the volume".into(),
                Box::new(move |c| {
                    c.crop = Some([-7.0, n[0] * 0.6, n[1] * 0.3, n[1] + 9.0, -1.0, n[2] * 0.7])
                }),
                None,
            ),
            ("background grey".into(), Box::new(|_| {}), Some([0.25; 3])),
            (
                "background colour".into(),
                Box::new(|_| {}),
                Some([0.1, 0.45, 0.8]),
            ),
            (
                "background white, zoom 1.4".into(),
                Box::new(|c| c.zoom = 1.4),
                Some([1.0; 3]),
            ),
        ];
        for (view, projection) in [([1.0, 0.4, 0.6], ORTHO), ([-0.5, 0.8, -1.0], PERSP)] {
            for (what, set, background) in &options {
                let mut camera = cam(view, 56, projection);
                set(&mut camera);
                let mut scene = Scene::new(&vol, camera);
                scene.background = *background;
                let label = format!("{name} {projection:?} {what}");
                failures.extend(check_scene(&label, &store, &vol, &scene, false).err());
            }
            // Colour transfer functions over a background (three channels), and MIP with a
            // crop and a turn.
            let mut scene = Scene::new(&vol, cam(view, 56, projection));
            scene.tf = TransferFunction::named("viridis").unwrap();
            scene.background = Some([0.9, 0.2, 0.1]);
            scene.camera.azimuth = 60.0;
            let label = format!("{name} {projection:?} viridis over a colour, azimuth 60");
            failures.extend(check_scene(&label, &store, &vol, &scene, false).err());
            let mut scene = Scene::new(&vol, cam(view, 56, projection));
            scene.compositing = Compositing::Mip;
            scene.camera.crop = Some([2.0, n[0] - 8.0, 0.0, n[1], 5.5, n[2]]);
            scene.camera.elevation = -30.0;
            scene.camera.zoom = 1.3;
            let label = format!("{name} {projection:?} mip, crop, elevation -30, zoom 1.3");
            failures.extend(check_scene(&label, &store, &vol, &scene, false).err());
        }
    }
    finish(failures);
}

/// A crop outside the volume leaves no samples: every pixel black and transparent (or the
/// background), in every mode, and no brick is read.
#[test]
fn a_crop_outside_the_volume_renders_nothing() {
    let (_, vol) = volumes().swap_remove(0);
    let store = vol.store(16, 1);
    let n = vol.dims[0] as f64;
    for background in [None, Some([0.2, 0.3, 0.4])] {
        let mut scene = Scene::new(&vol, cam([1.0, 1.0, 1.0], 32, ORTHO));
        scene.camera.crop = Some([n + 1.0, n + 5.0, 0.0, 100.0, 0.0, 100.0]);
        scene.background = background;
        let lit = check_scene("crop outside", &store, &vol, &scene, true).unwrap();
        assert_eq!(lit, background.is_some(), "only the background shows");
        for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
            let mut o = scene.options(1);
            o.frame.mode = mode;
            let (img, stats) = brickcast_exec::render(&store, &o, Instant::now()).unwrap();
            let expect: Vec<f32> = match background {
                None => vec![0.0],
                Some(b) => b.map(|c| c as f32).to_vec(),
            };
            assert!(
                img.data.chunks(img.channels).all(|p| p == &expect[..]),
                "{mode:?}: not the empty image"
            );
            assert_eq!(
                stats.bricks_read, 0,
                "{mode:?}: read bricks no sample needs"
            );
        }
    }
}

/// Random combinations of every option, from seeds: volume, view, up, projection and field of
/// view, zoom, focus, turn, crop, background, transfer function, step and size.
#[test]
fn random_combinations_against_the_reference() {
    let vols = volumes();
    let stores: Vec<_> = vols.iter().map(|(_, v)| v.store(16, 1)).collect();
    let mut failures = Vec::new();
    let mut lit = 0;
    for seed in 0..16u64 {
        let mut rng = Rng::new(0xca3e_0000 + seed);
        let vi = rng.below(vols.len() as u64) as usize;
        let (name, vol) = &vols[vi];
        let n = vol.dims.map(|d| d as f64);
        let c = centre(vol);
        let ext = [0, 1, 2].map(|a| (n[a] - 1.0) * vol.spacing[a]);
        let mut sym = || 2.0 * rng.unit() - 1.0;
        let view = [sym(), sym(), sym()];
        let projection = if rng.chance(50) {
            ORTHO
        } else {
            Projection::Perspective {
                fov_degrees: 10.0 + 60.0 * rng.unit(),
            }
        };
        let w = 40 + rng.below(30) as u32;
        let h = 40 + rng.below(30) as u32;
        let mut camera = Camera {
            view,
            width: w,
            height: h,
            projection,
            step: [1.0, 0.7, 1.6][rng.below(3) as usize],
            zoom: 0.6 + 2.4 * rng.unit(),
            ..Camera::default()
        };
        if rng.chance(30) {
            camera.up = [rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5];
        }
        if rng.chance(70) {
            camera.focus = Some([0, 1, 2].map(|a| c[a] + (rng.unit() - 0.5) * ext[a]));
        }
        if rng.chance(70) {
            camera.azimuth = 360.0 * rng.unit() - 180.0;
            camera.elevation = 180.0 * rng.unit() - 90.0;
        }
        if rng.chance(50) {
            camera.crop = Some(std::array::from_fn(|i| {
                let a = i / 2;
                let t = rng.unit() * 0.45;
                if i % 2 == 0 {
                    t * n[a] - 2.0
                } else {
                    (1.0 - t) * n[a] + 1.0
                }
            }));
        }
        let mut scene = Scene::new(vol, camera);
        scene.tf =
            TransferFunction::named(["linear", "viridis", "bone", "hot"][rng.below(4) as usize])
                .unwrap();
        if rng.chance(40) {
            scene.background = Some(if rng.chance(50) {
                [rng.unit(); 3]
            } else {
                [rng.unit(), rng.unit(), rng.unit()]
            });
        }
        let label = format!("seed {seed}: {name} {:?}", scene.camera);
        // Some random views may miss the lit part of the volume (a crop and a focus at its
        // edge): then both images must be black; most must show something.
        match check_scene(&label, &stores[vi], vol, &scene, true) {
            Ok(true) => lit += 1,
            Ok(false) => {}
            Err(e) => failures.push(e),
        }
    }
    finish(failures);
    assert!(lit >= 12, "only {lit} of 16 random cases show anything");
}

/// A shared data set (neghip, 66³ u8, and headmr with 4 mm voxels): the options combined.
#[test]
fn shared_dataset_camera_options() {
    let Some(sets) = shared_datasets_or_skip("shared_dataset_camera_options") else {
        return;
    };
    let names = ["neghip", "headmr"];
    for name in names {
        assert!(
            sets.iter().any(|d| d.name == name),
            "the shared data sets have no {name}"
        );
    }
    let mut failures = Vec::new();
    for d in sets.iter().filter(|d| names.contains(&d.name.as_str())) {
        let vol = Volume::load(d);
        let store = vol.store(32, 1);
        let n = vol.dims.map(|v| v as f64);
        let c = centre(&vol);
        let cases: Vec<(&str, Camera, Option<[f64; 3]>)> = vec![
            (
                "zoom 2.5, focus off centre, azimuth 35, elevation 20",
                Camera {
                    zoom: 2.5,
                    focus: Some([c[0] * 0.7, c[1] * 1.2, c[2]]),
                    azimuth: 35.0,
                    elevation: 20.0,
                    ..cam([0.0, 0.0, 1.0], 96, ORTHO)
                },
                None,
            ),
            (
                "perspective, crop, background",
                Camera {
                    crop: Some([0.0, n[0] * 0.55, 0.0, n[1], n[2] * 0.2, n[2]]),
                    ..cam([1.0, 0.3, -0.8], 96, PERSP)
                },
                Some([0.15, 0.15, 0.3]),
            ),
            (
                "perspective, zoom 1.5, elevation -60, crop",
                Camera {
                    zoom: 1.5,
                    elevation: -60.0,
                    crop: Some([n[0] * 0.25, n[0] * 0.75, -5.0, n[1] * 0.6, 0.0, n[2]]),
                    ..cam([1.0, 1.0, 1.0], 96, PERSP)
                },
                None,
            ),
        ];
        for (what, camera, background) in cases {
            let mut scene = Scene::new(&vol, camera);
            scene.background = background;
            let label = format!("{} {what}", d.name);
            failures.extend(check_scene(&label, &store, &vol, &scene, false).err());
        }
    }
    finish(failures);
}

// ---------------------------------------------------------------------------------------------
// The documented meaning, without the reference
// ---------------------------------------------------------------------------------------------

/// A turn is another view direction (`docs/rendering.md` § Camera: azimuth about the camera's
/// up vector, then elevation about its new right vector, both right-handed): from view d with
/// frame (r, u), azimuth 90° looks along `u × d` with the same up, azimuth 180° along −d, and
/// elevation 90° along u with up −d. brickcast's turned image against the reference of the
/// equivalent plain camera.
#[test]
fn turns_are_other_view_directions() {
    let mut failures = Vec::new();
    for (name, vol) in volumes().into_iter().take(2) {
        let store = vol.store(16, 1);
        // The default frame of view +z, up +y: r = −x, u = +y.
        let cases = [
            (90.0, 0.0, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            (180.0, 0.0, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
            (-90.0, 0.0, [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            (0.0, 90.0, [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
            (0.0, -90.0, [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
            // Azimuth 90 (now looking along +x, right = +z), then elevation 90 about +z:
            // looking along +y with up −x.
            (90.0, 90.0, [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]),
        ];
        for projection in [ORTHO, PERSP] {
            for (az, el, view, up) in cases {
                let turned = Camera {
                    azimuth: az,
                    elevation: el,
                    ..cam([0.0, 0.0, 1.0], 48, projection)
                };
                let plain = Camera {
                    up,
                    ..cam(view, 48, projection)
                };
                let mut o = Scene::new(&vol, turned).options(2);
                o.frame.mode = Mode::Conventional;
                let img = render(&store, &o).unwrap();
                let reference = render_reference(&vol, &Scene::new(&vol, plain));
                let label =
                    format!("{name} {projection:?} azimuth {az} elevation {el} = view {view:?}");
                failures.extend(check_against(&label, &img, &reference, false).err());
            }
        }
    }
    finish(failures);
}

/// Zoom 2 at W×H shows the centre W×H pixels of zoom 1 at 2W×2H (`docs/rendering.md`: the
/// pixel size, or the tangent step, is divided by Z): brickcast's zoomed image against the
/// centre window of the reference's large one, orthographic and perspective.
#[test]
fn zoom_two_is_the_centre_of_an_image_twice_the_size() {
    let mut failures = Vec::new();
    for (name, vol) in volumes().into_iter().take(2) {
        let store = vol.store(16, 1);
        for projection in [ORTHO, PERSP] {
            let (w, h) = (40u32, 30u32);
            let zoomed = Camera {
                zoom: 2.0,
                width: w,
                height: h,
                ..cam([0.6, -0.5, 1.0], 0, projection)
            };
            let big = Camera {
                width: 2 * w,
                height: 2 * h,
                ..zoomed.clone()
            };
            let big = Camera { zoom: 1.0, ..big };
            let mut o = Scene::new(&vol, zoomed).options(2);
            o.frame.mode = Mode::Conventional;
            let img = render(&store, &o).unwrap();
            let full = render_reference(&vol, &Scene::new(&vol, big));
            let window = window(&full, w / 2, h / 2, w, h);
            let label = format!("{name} {projection:?} zoom 2 = centre of 2x image");
            failures.extend(check_against(&label, &img, &window, false).err());
        }
    }
    finish(failures);
}

/// The `w`×`h` pixels of `img` from (x0, y0).
fn window(img: &RefImage, x0: u32, y0: u32, w: u32, h: u32) -> RefImage {
    let ch = img.channels;
    let mut data = Vec::with_capacity((w * h) as usize * ch);
    for y in y0..y0 + h {
        let row = (y * img.width + x0) as usize * ch;
        data.extend_from_slice(&img.data[row..row + w as usize * ch]);
    }
    RefImage {
        width: w,
        height: h,
        channels: ch,
        data,
    }
}

/// The `w`×`h` pixels of `img` from (x0, y0).
fn window_image(img: &Image, x0: u32, y0: u32, w: u32, h: u32) -> Image {
    let ch = img.channels;
    let mut out = Image::new(w, h, ch);
    for y in 0..h {
        let src = ((y + y0) * img.width + x0) as usize * ch;
        let dst = (y * w) as usize * ch;
        out.data[dst..dst + w as usize * ch].copy_from_slice(&img.data[src..src + w as usize * ch]);
    }
    out
}

/// An orthographic focus moved by m pixels along r and n along u moves the image by m pixels
/// left and n up (`o = f + (…)·h·r + (…)·h·u − R'·d`). With the pixel size equal to the sample
/// distance and a shift of whole samples (m, n a Pythagorean pair, so `|f − c| = 5h`), the rays
/// start `R' = R + 5h` behind the focus: their samples are the unshifted rays' samples, five
/// sample indices later, so the two brickcast images agree pixel for pixel on the overlap
/// (within one level: only the f32 rounding of the positions differs). A focus moved along d
/// gives the same rays (`f − R'·d = c − R·d` for `f = c + t·d`, `t > 0`).
#[test]
fn moving_the_focus_moves_the_image() {
    let (name, vol) = volumes().swap_remove(1);
    let store = vol.store(16, 1);
    let (w, h) = (64u32, 64u32);
    let base = cam([0.3, 0.2, 1.0], w, ORTHO);
    let v0 = base.view(vol.dims.map(|d| d as u64), vol.spacing).unwrap();
    // Pixel size = sample distance (step 1, spacing 1): zoom = h₁/Δ with h₁ the zoom-1 pixel.
    let zoom = v0.pixel / v0.delta;
    let base = Camera { zoom, ..base };
    let v0 = base.view(vol.dims.map(|d| d as u64), vol.spacing).unwrap();
    let px = v0.pixel;
    assert!(
        (px - v0.delta).abs() < 1e-12 * v0.delta,
        "pixel {px} vs Δ {}",
        v0.delta
    );
    let c = centre(&vol);
    let render_cam = |camera: &Camera| {
        let mut o = Scene::new(&vol, camera.clone()).options(2);
        o.frame.mode = Mode::Data;
        render(&store, &o).unwrap()
    };
    let plain = render_cam(&base);
    assert!(plain.data.iter().any(|&v| v > 0.05), "{name}: black image");
    for (m, n) in [(3i32, 4i32), (-4, 3), (0, 5), (5, 0)] {
        let f = [0, 1, 2].map(|a| c[a] + m as f64 * px * v0.r[a] + n as f64 * px * v0.u[a]);
        let moved = render_cam(&Camera {
            focus: Some(f),
            ..base.clone()
        });
        // Moved pixel (x, y) sees what plain pixel (x + m, y − n) sees.
        let (ow, oh) = (w - m.unsigned_abs(), h - n.unsigned_abs());
        let (mx, my) = ((-m).max(0) as u32, n.max(0) as u32);
        let (px0, py0) = (m.max(0) as u32, (-n).max(0) as u32);
        let a = window_image(&moved, mx, my, ow, oh);
        let b = window_image(&plain, px0, py0, ow, oh);
        let worst = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| {
                (common::reference::level(*x as f64) - common::reference::level(*y as f64)).abs()
            })
            .max()
            .unwrap();
        assert!(
            worst <= 1,
            "{name}: focus moved by ({m}, {n}) pixels: {worst} levels from the shifted image"
        );
    }
    // Along d: the same rays, so the same image (the samples' f32 positions may round
    // differently: within one level).
    let moved = render_cam(&Camera {
        focus: Some([0, 1, 2].map(|a| c[a] + 7.5 * v0.d[a])),
        ..base.clone()
    });
    let worst = moved
        .data
        .iter()
        .zip(&plain.data)
        .map(|(x, y)| {
            (common::reference::level(*x as f64) - common::reference::level(*y as f64)).abs()
        })
        .max()
        .unwrap();
    assert!(worst <= 1, "{name}: focus moved along d: {worst} levels");
}

/// `--background`: each pixel over the colour, `out = C + (1 − A)·bg` per channel in f32
/// (`docs/rendering.md` § Output). With a colour transfer function the transparent RGBA image
/// holds C and A, so the background image is that formula of it, bit for bit, in every mode
/// and over grey and colour backgrounds.
#[test]
fn a_background_is_c_plus_one_minus_a_times_it_bit_for_bit() {
    for (name, vol) in volumes().into_iter().take(3) {
        let store = vol.store(16, 1);
        let mut scene = Scene::new(&vol, cam([1.0, -0.3, 0.5], 40, PERSP));
        scene.tf = TransferFunction::named("coolwarm").unwrap();
        scene.camera.crop = Some([2.0, 1e3, 0.0, 1e3, 3.0, 20.0]);
        let mut o = scene.options(2);
        let rgba = render(&store, &o).unwrap();
        assert_eq!(rgba.channels, 4);
        for bg in [[0.0, 0.0, 0.0], [0.3, 0.3, 0.3], [0.9, 0.1, 0.45]] {
            for mode in [Mode::Conventional, Mode::Data] {
                o.frame.mode = mode;
                o.frame.background = Some(bg);
                let img = render(&store, &o).unwrap();
                assert_eq!(
                    img.channels, 3,
                    "{name}: a colour image over a colour is RGB"
                );
                let expect: Vec<f32> = rgba
                    .data
                    .chunks(4)
                    .flat_map(|p| {
                        let t = 1.0 - p[3];
                        [0, 1, 2].map(|ch| p[ch] + t * bg[ch] as f32)
                    })
                    .collect();
                let expect = Image {
                    data: expect,
                    ..Image::new(img.width, img.height, 3)
                };
                if let Some(d) = bit_difference(&expect, &img) {
                    panic!("{name} {mode:?} background {bg:?}: {d}");
                }
            }
        }
    }
}

/// Bad values are refused before anything renders, naming the option.
#[test]
fn bad_camera_values_are_refused() {
    let (_, vol) = volumes().swap_remove(3);
    let store = vol.store(16, 1);
    let base = Scene::new(&vol, cam([0.0, 0.0, 1.0], 16, ORTHO));
    type Change = Box<dyn Fn(&mut RenderOptions)>;
    let cases: Vec<(Change, &str)> = vec![
        (Box::new(|o| o.frame.camera.zoom = 0.0), "zoom"),
        (Box::new(|o| o.frame.camera.zoom = -2.0), "zoom"),
        (Box::new(|o| o.frame.camera.zoom = f64::NAN), "zoom"),
        (Box::new(|o| o.frame.camera.zoom = f64::INFINITY), "zoom"),
        (
            Box::new(|o| o.frame.camera.focus = Some([0.0, f64::NAN, 1.0])),
            "focus",
        ),
        (
            Box::new(|o| o.frame.camera.azimuth = f64::INFINITY),
            "azimuth",
        ),
        (
            Box::new(|o| o.frame.camera.elevation = f64::NAN),
            "elevation",
        ),
        (
            Box::new(|o| o.frame.camera.crop = Some([5.0, 4.0, 0.0, 1.0, 0.0, 1.0])),
            "crop",
        ),
        (
            Box::new(|o| o.frame.camera.crop = Some([0.0, 4.0, 0.0, f64::INFINITY, 0.0, 1.0])),
            "crop",
        ),
        (
            Box::new(|o| o.frame.background = Some([0.5, 1.5, 0.0])),
            "background",
        ),
        (
            Box::new(|o| o.frame.background = Some([0.5, -0.1, 0.0])),
            "background",
        ),
        (
            Box::new(|o| {
                o.frame.compositing = Compositing::Mip;
                o.frame.background = Some([0.5; 3])
            }),
            "background",
        ),
    ];
    for (set, word) in cases {
        let mut o = base.options(1);
        set(&mut o);
        for mode in [Mode::Conventional, Mode::Data] {
            o.frame.mode = mode;
            match render(&store, &o) {
                Ok(_) => panic!("{mode:?}: rendered with a bad {word}: {:?}", o.frame),
                Err(e) => assert!(
                    e.to_string().contains(word),
                    "{mode:?}: the error for a bad {word} does not name it: {e}"
                ),
            }
        }
    }
}
