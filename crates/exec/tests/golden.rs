//! Golden accuracy tests: brickcast (`Mode::Conventional`) against the float64 reference
//! renderer of `common/reference.rs`, on the shared data sets and on generated phantoms.
//!
//! The contract (`docs/rendering.md`): within ±2 grey levels on ≥ 99.9 % of pixel values and
//! within ±6 everywhere. Every comparison prints one table line (run with `--nocapture`):
//!
//! `| case | max err | % within ±1 | % within ±2 | mean |err| | mean signed err |` (levels).

mod common;

use brickcast_exec::Mode;
use brickcast_render::{Camera, Compositing, Projection, TransferFunction, ValueRange};
use brickcast_store::{Phantom, VoxelType, DEFAULT_BRICK, DEFAULT_HALO};
use brickcast_testkit::{shared_datasets_or_skip, Dataset};
use common::reference::{compare, render_reference, render_store, Scene, Volume};

/// Image side: 256 keeps CI time modest; `BRICKCAST_GOLDEN_SIZE=512` renders the CLI default.
fn size() -> u32 {
    std::env::var("BRICKCAST_GOLDEN_SIZE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}
const VIEWS: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.3, -0.8]];

fn camera(view: [f64; 3]) -> Camera {
    Camera {
        view,
        width: size(),
        height: size(),
        ..Camera::default()
    }
}

fn view_name(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

/// Renders `scene` both ways, prints the table line and returns the contract check.
fn check(label: &str, vol: &Volume, scene: &Scene) -> Result<(), String> {
    let store = vol.store(DEFAULT_BRICK, DEFAULT_HALO);
    check_store(label, &store, vol, scene)
}

fn check_store(
    label: &str,
    store: &brickcast_store::Store<brickcast_store::MemStorage>,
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
    cmp.check(label, 0.999, 6)
}

fn finish(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Loads the shared data sets of `test`, or explains why there are none (the test then passes,
/// except under CI: see the testkit's `shared_datasets_or_skip`).
fn datasets(test: &str) -> Option<Vec<(Dataset, Volume)>> {
    datasets_named(test, &[])
}

/// The shared data sets named in `names` (all when empty).
fn datasets_named(test: &str, names: &[&str]) -> Option<Vec<(Dataset, Volume)>> {
    let list = shared_datasets_or_skip(test)?;
    for name in names {
        assert!(
            list.iter().any(|d| d.name == *name),
            "{test}: the shared data sets have no {name}"
        );
    }
    Some(
        list.into_iter()
            .filter(|d| names.is_empty() || names.contains(&d.name.as_str()))
            .map(|d| {
                let v = Volume::load(&d);
                (d, v)
            })
            .collect(),
    )
}

/// Every shared data set × the three contract views, default linear TF and range.
#[test]
fn shared_datasets_three_views() {
    let Some(sets) = datasets("shared_datasets_three_views") else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        let store = vol.store(DEFAULT_BRICK, DEFAULT_HALO);
        for view in VIEWS {
            let label = format!("{} {} view {}", d.name, d.voxel_type, view_name(view));
            let scene = Scene::new(vol, camera(view));
            failures.extend(check_store(&label, &store, vol, &scene).err());
        }
    }
    finish(failures);
}

/// Perspective projection (field of view 30°).
#[test]
fn shared_perspective() {
    let Some(sets) = datasets_named("shared_perspective", &["bucky", "headsq", "neghip"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for view in [VIEWS[1], VIEWS[2]] {
            let label = format!("{} persp30 view {}", d.name, view_name(view));
            let cam = Camera {
                projection: Projection::Perspective { fov_degrees: 30.0 },
                ..camera(view)
            };
            failures.extend(check(&label, vol, &Scene::new(vol, cam)).err());
        }
    }
    finish(failures);
}

/// Colour transfer functions (RGBA, premultiplied: every channel compared).
#[test]
fn shared_colour_tf() {
    let Some(sets) = datasets_named("shared_colour_tf", &["neghip", "headmr", "headsq"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for name in ["viridis", "hot", "grey"] {
            let label = format!("{} tf {name} view 1,1,1", d.name);
            let mut scene = Scene::new(vol, camera(VIEWS[1]));
            scene.tf = TransferFunction::named(name).unwrap();
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// A sample step of 0.5 (opacity correction) and 1.7, linear and colour.
#[test]
fn shared_steps() {
    let Some(sets) = datasets_named("shared_steps", &["bucky", "headsq"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for (step, tf) in [(0.5, "linear"), (0.5, "bone"), (1.7, "viridis")] {
            let label = format!("{} step {step} tf {tf} view 1,0.3,-0.8", d.name);
            let mut scene = Scene::new(
                vol,
                Camera {
                    step,
                    ..camera(VIEWS[2])
                },
            );
            scene.tf = TransferFunction::named(tf).unwrap();
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// Maximum intensity projection.
#[test]
fn shared_mip() {
    let Some(sets) = datasets_named("shared_mip", &["neghip", "headsq", "cthead"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for view in [VIEWS[0], VIEWS[2]] {
            let label = format!("{} mip view {}", d.name, view_name(view));
            let mut scene = Scene::new(vol, camera(view));
            scene.compositing = Compositing::Mip;
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// Minimum intensity projection: over a range reaching as far below the data as the data
/// spans (every s in [½, 1], so background is not 0), and over the default range with a
/// central crop (rays inside the object).
#[test]
fn shared_minip() {
    let Some(sets) = datasets_named("shared_minip", &["neghip", "headsq", "cthead"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        let mut scene = Scene::new(vol, camera(VIEWS[0]));
        scene.compositing = Compositing::MinIp;
        let r = scene.range;
        scene.range = ValueRange {
            lo: r.lo - (r.hi - r.lo),
            hi: r.hi,
        };
        let label = format!("{} minip wide range view {}", d.name, view_name(VIEWS[0]));
        failures.extend(check(&label, vol, &scene).err());
        let mut scene = Scene::new(vol, camera(VIEWS[2]));
        scene.compositing = Compositing::MinIp;
        let n = vol.dims.map(|v| v as f64);
        scene.camera.crop = Some([
            n[0] * 0.35,
            n[0] * 0.65,
            n[1] * 0.35,
            n[1] * 0.65,
            n[2] * 0.35,
            n[2] * 0.65,
        ]);
        let label = format!("{} minip crop view {}", d.name, view_name(VIEWS[2]));
        failures.extend(check(&label, vol, &scene).err());
    }
    finish(failures);
}

/// MIP and minip rays stop where their value can no longer change (a maximum of 1, a minimum
/// of 0): over windows that saturate most rays the images match the reference, and the
/// renderer takes fewer samples than over ranges where hardly any ray saturates.
#[test]
fn mip_and_minip_stop_where_they_saturate() {
    let vol = common::shapes::sphere([64, 56, 48], VoxelType::U16, [1.0; 3]);
    let store = vol.store(DEFAULT_BRICK, DEFAULT_HALO);
    let (lo, hi) = vol.min_max();
    let mut failures = Vec::new();
    let w = hi - lo;
    // The baselines: MIP over a range beyond every value (never 1), minip over one starting
    // below every value (never 0).
    for (comp, base, window) in [
        (Compositing::Mip, [lo, hi + w], [lo, lo + 0.3 * w]),
        (Compositing::MinIp, [lo - w, hi], [lo + 0.5 * w, hi]),
    ] {
        let mut scene = Scene::new(&vol, camera(VIEWS[1]));
        scene.compositing = comp;
        scene.range = ValueRange {
            lo: base[0],
            hi: base[1],
        };
        if comp == Compositing::MinIp {
            // Inside the sphere (its background is 0, where every minimum ends): rays through
            // the middle stay above the window, those near the crop's corners do not.
            let n = vol.dims.map(|v| v as f64);
            scene.camera.crop = Some([
                n[0] * 0.3,
                n[0] * 0.7,
                n[1] * 0.3,
                n[1] * 0.7,
                n[2] * 0.3,
                n[2] * 0.7,
            ]);
        }
        let samples = |scene: &Scene| {
            let opts = scene.options(1);
            brickcast_exec::render(&store, &opts, std::time::Instant::now())
                .expect("render")
                .1
                .samples
        };
        let full = samples(&scene);
        scene.range = ValueRange {
            lo: window[0],
            hi: window[1],
        };
        let saturated = samples(&scene);
        assert!(
            saturated < full,
            "{comp:?}: {saturated} samples over the window, {full} over the full range"
        );
        let label = format!("sphere u16 {comp:?} saturating window view 1,1,1");
        failures.extend(check_store(&label, &store, &vol, &scene).err());
    }
    finish(failures);
}

/// The average of s along the ray, over the default range and over a window inside it.
#[test]
fn shared_average() {
    let Some(sets) = datasets_named("shared_average", &["neghip", "headsq", "cthead"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for view in [VIEWS[0], VIEWS[2]] {
            let label = format!("{} average view {}", d.name, view_name(view));
            let mut scene = Scene::new(vol, camera(view));
            scene.compositing = Compositing::Average;
            failures.extend(check(&label, vol, &scene).err());
        }
        let mut scene = Scene::new(vol, camera(VIEWS[1]));
        scene.compositing = Compositing::Average;
        let r = scene.range;
        scene.range = ValueRange {
            lo: r.lo + 0.2 * (r.hi - r.lo),
            hi: r.lo + 0.6 * (r.hi - r.lo),
        };
        let label = format!("{} average window view {}", d.name, view_name(VIEWS[1]));
        failures.extend(check(&label, vol, &scene).err());
    }
    finish(failures);
}

/// napari's attenuated MIP at its default attenuation and a strong one, at step 1 and 0.5
/// (the sum is of s·step, so halving the step keeps the attenuation per voxel).
#[test]
fn shared_attenuated_mip() {
    let Some(sets) = datasets_named("shared_attenuated_mip", &["neghip", "headsq", "cthead"])
    else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for (view, attenuation, step) in [
            (VIEWS[0], 0.05, 1.0),
            (VIEWS[2], 0.05, 0.5),
            (VIEWS[1], 0.5, 1.0),
        ] {
            let label = format!(
                "{} attenuated mip {attenuation} step {step} view {}",
                d.name,
                view_name(view)
            );
            let mut scene = Scene::new(vol, camera(view));
            scene.camera.step = step;
            scene.compositing = Compositing::AttenuatedMip;
            scene.attenuation = attenuation;
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// Additive compositing, grey and in colour (the colour maps' α = s: dense rays saturate,
/// which emission–absorption would stop at and additive does not), at step 1 and 0.5.
#[test]
fn shared_additive() {
    let Some(sets) = datasets_named("shared_additive", &["neghip", "headsq", "cthead"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for (view, tf, step) in [
            (VIEWS[0], "linear", 1.0),
            (VIEWS[2], "viridis", 0.5),
            (VIEWS[1], "hot", 1.0),
        ] {
            let label = format!(
                "{} additive {tf} step {step} view {}",
                d.name,
                view_name(view)
            );
            let mut scene = Scene::new(vol, camera(view));
            scene.camera.step = step;
            scene.tf = TransferFunction::named(tf).unwrap();
            scene.compositing = Compositing::Additive;
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// A user range (a CT bone window) on cthead (spacing 1,1,2) and headsq (3.2,3.2,1.5).
#[test]
fn shared_tf_range() {
    let Some(sets) = datasets_named("shared_tf_range", &["cthead", "headsq"]) else {
        return;
    };
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        let label = format!("{} range 1000,2600 view 1,1,1", d.name);
        let mut scene = Scene::new(vol, camera(VIEWS[1]));
        scene.range = ValueRange {
            lo: 1000.0,
            hi: 2600.0,
        };
        failures.extend(check(&label, vol, &scene).err());
    }
    finish(failures);
}

/// The opaque bone window of `docs/rendering.md` (a TF file with a `range` line) on cthead:
/// steep opacity (0 → 0.9 over Δs = 0.1), so position and value errors are amplified.
#[test]
fn shared_tf_file_bone_window() {
    let Some(sets) = datasets_named("shared_tf_file_bone_window", &["cthead"]) else {
        return;
    };
    let text = "range 0 3272\n0.00 0.0  0 0 0\n0.35 0.0  0.9 0.8 0.7\n0.45 0.9  1 1 0.95\n1.00 1.0  1 1 1\n";
    let (tf, range) = TransferFunction::parse(text).unwrap();
    let [lo, hi] = range.unwrap();
    let mut failures = Vec::new();
    for (d, vol) in &sets {
        for view in VIEWS {
            let label = format!("{} tf bone-window file view {}", d.name, view_name(view));
            let mut scene = Scene::new(vol, camera(view));
            scene.tf = tf.clone();
            scene.range = ValueRange { lo, hi };
            failures.extend(check(&label, vol, &scene).err());
        }
    }
    finish(failures);
}

/// Generated phantoms in every voxel type (u16/i16/f32 are the only such volumes: every shared
/// data set is u8 or u16), isotropic and anisotropic.
#[test]
fn phantoms_every_voxel_type() {
    let mut failures = Vec::new();
    for (ty, seed) in [
        (VoxelType::U8, 3),
        (VoxelType::U16, 7),
        (VoxelType::I16, 11),
        (VoxelType::F32, 13),
    ] {
        let vol = Volume::from_source(&mut Phantom::new([64; 3], ty, seed));
        let store = vol.store(DEFAULT_BRICK, DEFAULT_HALO);
        for view in VIEWS {
            let label = format!("phantom64 {ty} view {}", view_name(view));
            failures
                .extend(check_store(&label, &store, &vol, &Scene::new(&vol, camera(view))).err());
        }
        // Colour and MIP on the same store.
        let mut scene = Scene::new(&vol, camera(VIEWS[1]));
        scene.tf = TransferFunction::named("coolwarm").unwrap();
        failures.extend(
            check_store(
                &format!("phantom64 {ty} tf coolwarm view 1,1,1"),
                &store,
                &vol,
                &scene,
            )
            .err(),
        );
        let mut scene = Scene::new(&vol, camera(VIEWS[2]));
        scene.compositing = Compositing::Mip;
        failures.extend(
            check_store(
                &format!("phantom64 {ty} mip view 1,0.3,-0.8"),
                &store,
                &vol,
                &scene,
            )
            .err(),
        );

        // Anisotropic spacing, non-cubic dims, odd brick size.
        let mut vol = Volume::from_source(&mut Phantom::new([48, 40, 30], ty, seed + 1));
        vol.spacing = [0.8, 1.3, 2.1];
        for view in [VIEWS[1], VIEWS[2]] {
            let label = format!(
                "phantom48x40x30 {ty} sp 0.8,1.3,2.1 view {}",
                view_name(view)
            );
            let store = vol.store(13, 2);
            failures
                .extend(check_store(&label, &store, &vol, &Scene::new(&vol, camera(view))).err());
        }
    }
    finish(failures);
}
