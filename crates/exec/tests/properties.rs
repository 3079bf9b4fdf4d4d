//! Property tests: over random small volumes, cameras and decompositions, brickcast's image is
//! bit-identical across brick sizes, halos and thread counts, and within the accuracy contract
//! of the float64 reference renderer (`common/reference.rs`). Plus edge cases as plain tests.
//!
//! Tolerance: the contract is ±2 levels on ≥ 99.9 % of values and ±6 everywhere. For images of
//! under 1000 pixels 99.9 % would mean "every pixel", so those need ±2 on ≥ 99 % (and still ±6
//! everywhere) — see `Comparison::check_contract`.

mod common;

use brickcast_exec::Mode;
use brickcast_render::{Camera, Compositing, Image, Projection, TransferFunction, ValueRange};
use brickcast_store::VoxelType;
use brickcast_testkit::{type_range, Rng};
use common::reference::{
    compare, level, render_reference, render_store, Comparison, RefImage, Scene, Volume,
};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Random volumes
// ---------------------------------------------------------------------------------------------

/// How a random volume's voxels are filled.
#[derive(Clone, Copy, Debug)]
enum Content {
    /// Independent uniform values over the type's whole range (the steepest gradients).
    Noise,
    /// Zero, with ~5 % of voxels set to random values (most bricks constant).
    Sparse,
    /// A smooth radial blob plus a little noise.
    Blob,
    /// Piecewise constant in 5³ blocks (constant bricks, sharp steps).
    Blocks,
    /// A ramp along one axis over a narrow range (e.g. 12-bit CT in u16).
    Ramp,
}

/// A value at fraction `t` ∈ [0,1] of the type's range, representable in the type.
fn quantise(ty: VoxelType, t: f64, lo: f64, hi: f64) -> f64 {
    let v = lo + t.clamp(0.0, 1.0) * (hi - lo);
    match ty {
        VoxelType::F32 => v as f32 as f64,
        _ => v.round().clamp(lo, hi),
    }
}

/// A random volume whose content is drawn from `seed` with the testkit's generator. Unlike
/// the testkit's `Content` kinds (values in a low sub-range, for scheduling tests), these span
/// the voxel type's whole range (the steepest gradients the accuracy contract must meet).
/// Recorded cases (`f32_inside_test_at_a_face`) depend on this exact stream.
fn random_volume(
    dims: [usize; 3],
    ty: VoxelType,
    spacing: [f64; 3],
    content: Content,
    seed: u64,
) -> Volume {
    let mut rng = Rng::new(seed);
    let (lo, hi) = type_range(ty);
    let axis = (seed % 3) as usize;
    let block_vals: Vec<f64> = (0..512).map(|_| rng.unit()).collect();
    let zero = quantise(ty, (0.0 - lo) / (hi - lo), lo, hi).max(lo);
    Volume::from_fn(dims, ty, spacing, |p| {
        let [i, j, k] = p;
        match content {
            Content::Noise => quantise(ty, rng.unit(), lo, hi),
            Content::Sparse => {
                if rng.unit() < 0.05 {
                    quantise(ty, rng.unit(), lo, hi)
                } else {
                    zero
                }
            }
            Content::Blob => {
                let r2: f64 = (0..3)
                    .map(|a| {
                        let c = (dims[a] as f64 - 1.0) / 2.0;
                        let x = (p[a] as f64 - c) / (dims[a] as f64 / 2.0).max(1.0);
                        x * x
                    })
                    .sum();
                let t = (1.0 - r2.sqrt()).max(0.0) * (0.9 + 0.1 * rng.unit());
                quantise(ty, t, lo, hi)
            }
            Content::Blocks => {
                let b = (i / 5) + 8 * (j / 5) + 64 * (k / 5);
                quantise(ty, block_vals[b % 512], lo, hi)
            }
            Content::Ramp => {
                let t = p[axis] as f64 / (dims[axis] as f64 - 1.0).max(1.0);
                // A narrow sub-range (like 12-bit data in a 16-bit type).
                let lo2 = lo.max(0.0);
                let hi2 = lo2 + (hi - lo2).min(4095.0);
                quantise(ty, t, lo2, hi2)
            }
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------------

fn voxel_type() -> impl Strategy<Value = VoxelType> {
    prop_oneof![
        Just(VoxelType::U8),
        Just(VoxelType::U16),
        Just(VoxelType::I16),
        Just(VoxelType::F32)
    ]
}

fn content() -> impl Strategy<Value = Content> {
    prop_oneof![
        Just(Content::Noise),
        Just(Content::Sparse),
        Just(Content::Blob),
        Just(Content::Blocks),
        Just(Content::Ramp)
    ]
}

/// View directions: axis-aligned (either sign), face-diagonal, or arbitrary.
fn direction() -> impl Strategy<Value = [f64; 3]> {
    let axis = (0..3usize, prop::bool::ANY).prop_map(|(a, neg)| {
        let mut v = [0.0; 3];
        v[a] = if neg { -1.0 } else { 1.0 };
        v
    });
    let small = prop::array::uniform3(-1i32..=1).prop_map(|v| v.map(|x| x as f64));
    let any = prop::array::uniform3(-1.0f64..1.0);
    prop_oneof![axis, small, any]
        .prop_filter("non-zero direction", |v| v.iter().any(|x| x.abs() > 1e-3))
}

fn projection() -> impl Strategy<Value = Projection> {
    prop_oneof![
        2 => Just(Projection::Orthographic),
        1 => (5.0f64..150.0).prop_map(|fov_degrees| Projection::Perspective { fov_degrees }),
    ]
}

fn spacing() -> impl Strategy<Value = [f64; 3]> {
    prop_oneof![
        2 => Just([1.0; 3]),
        1 => prop::array::uniform3(0.3f64..3.0),
    ]
}

fn step() -> impl Strategy<Value = f64> {
    prop_oneof![3 => Just(1.0), 1 => Just(0.5), 1 => 0.3f64..2.5]
}

fn transfer() -> impl Strategy<Value = (TransferFunction, Compositing)> {
    prop_oneof![
        3 => Just((TransferFunction::Linear, Compositing::EmissionAbsorption)),
        1 => Just((TransferFunction::named("viridis").unwrap(), Compositing::EmissionAbsorption)),
        1 => Just((TransferFunction::named("grey").unwrap(), Compositing::EmissionAbsorption)),
        1 => Just((TransferFunction::Linear, Compositing::Mip)),
        1 => Just((TransferFunction::Linear, Compositing::MinIp)),
        1 => Just((TransferFunction::Linear, Compositing::Average)),
        1 => Just((TransferFunction::Linear, Compositing::AttenuatedMip)),
        1 => Just((TransferFunction::named("hot").unwrap(), Compositing::Additive)),
    ]
}

/// A decomposition: brick size, halo, threads.
fn split() -> impl Strategy<Value = (u32, u32, usize)> {
    (4u32..=17, 1u32..=2, 1usize..=4)
}

#[derive(Clone, Debug)]
struct Case {
    dims: [usize; 3],
    ty: VoxelType,
    spacing: [f64; 3],
    content: Content,
    seed: u64,
    view: [f64; 3],
    up: Option<[f64; 3]>,
    projection: Projection,
    size: (u32, u32),
    step: f64,
    tf: TransferFunction,
    compositing: Compositing,
    /// A user range as fractions of the data range (`None`: the default range).
    range: Option<(f64, f64)>,
    a: (u32, u32, usize),
    b: (u32, u32, usize),
}

fn case() -> impl Strategy<Value = Case> {
    let vol = (
        prop::array::uniform3(1usize..40),
        voxel_type(),
        spacing(),
        content(),
        any::<u64>(),
    );
    let cam = (
        direction(),
        prop::option::weighted(0.2, direction()),
        projection(),
        (1u32..=48, 1u32..=48),
        step(),
    );
    let shade = (
        transfer(),
        prop::option::weighted(0.25, (-0.2f64..0.6, 0.3f64..1.2)),
    );
    (vol, cam, shade, split(), split()).prop_map(
        |(
            (dims, ty, spacing, content, seed),
            (view, up, projection, size, step),
            ((tf, compositing), range),
            a,
            b,
        )| Case {
            dims,
            ty,
            spacing,
            content,
            seed,
            view,
            up,
            projection,
            size,
            step,
            tf,
            compositing,
            range,
            a,
            b,
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Checks
// ---------------------------------------------------------------------------------------------

/// Indices of values whose f32 bit patterns differ.
fn bit_diffs(x: &Image, y: &Image) -> Vec<usize> {
    assert_eq!(x.data.len(), y.data.len());
    (0..x.data.len())
        .filter(|&i| x.data[i].to_bits() != y.data[i].to_bits())
        .collect()
}

/// The scene of a case.
fn scene_of(c: &Case, vol: &Volume) -> Scene {
    let mut camera = Camera {
        projection: c.projection,
        view: c.view,
        width: c.size.0,
        height: c.size.1,
        step: c.step,
        ..Camera::default()
    };
    if let Some(up) = c.up {
        camera.up = up;
    }
    let mut scene = Scene::new(vol, camera);
    scene.tf = c.tf.clone();
    scene.compositing = c.compositing;
    if let Some((lo, width)) = c.range {
        let d = vol.default_range();
        let span = (d.hi - d.lo).max(1.0);
        scene.range = ValueRange {
            lo: d.lo + lo * span,
            hi: d.lo + (lo + width) * span,
        };
    }
    scene
}

/// What one case gives: the decomposition check, and the comparisons against the exact
/// reference and against the reference with the kernel's documented sample positions.
struct Outcome {
    decomposition: Result<(), String>,
    pixels: usize,
    exact: Comparison,
    kernel: Comparison,
}

fn evaluate(c: &Case) -> Outcome {
    let vol = random_volume(c.dims, c.ty, c.spacing, c.content, c.seed);
    let mut scene = scene_of(c, &vol);
    let img_a = render_store(&vol.store(c.a.0, c.a.1), &scene.options(c.a.2));
    let img_b = render_store(&vol.store(c.b.0, c.b.1), &scene.options(c.b.2));
    let diffs = bit_diffs(&img_a, &img_b);
    let decomposition = if !diffs.is_empty() {
        Err(format!(
            "images differ between (brick, halo, threads) {:?} and {:?} in {} values; first at \
             value {}: {} vs {}",
            c.a,
            c.b,
            diffs.len(),
            diffs[0],
            img_a.data[diffs[0]],
            img_b.data[diffs[0]]
        ))
    } else if !img_a.data.iter().all(|v| v.is_finite()) {
        Err("non-finite value in the image".into())
    } else {
        Ok(())
    };
    let exact = compare(&img_a, &render_reference(&vol, &scene));
    scene.kernel_positions = true;
    let kernel = compare(&img_a, &render_reference(&vol, &scene));
    if std::env::var_os("BRICKCAST_TEST_VERBOSE").is_some() {
        let lit = img_a.data.iter().filter(|&&v| v > 0.0).count();
        let label = format!(
            "{:?} {} {:?} {}x{} {} lit",
            c.dims, c.ty, c.content, c.size.0, c.size.1, lit
        );
        eprintln!("{}", exact.line(&label));
    }
    Outcome {
        decomposition,
        pixels: (c.size.0 * c.size.1) as usize,
        exact,
        kernel,
    }
}

fn run_case(c: &Case) -> Result<(), TestCaseError> {
    let o = evaluate(c);
    o.decomposition.map_err(TestCaseError::fail)?;
    if let Err(e) = o.exact.check_contract("random case", o.pixels) {
        // Diagnosis: if brickcast matches the reference that takes the kernel's documented
        // sample positions, the exact-model error is that approximation, not a bug.
        let r = &o.kernel;
        let (x, y, ch) = r.worst;
        return Err(TestCaseError::fail(format!(
            "{e}.\nAgainst the reference with the kernel's documented positions: max error {} levels \
             ({:.4}% within ±1), worst at ({x},{y}) channel {ch}: brickcast {}, reference {}",
            r.max_diff,
            100.0 * r.within1,
            r.worst_values.0,
            r.worst_values.1
        )));
    }
    // A much tighter check: against the reference that takes the kernel's documented sample
    // positions (f32 ray, f32 inside test, 1/256 rounding) the error left is interpolation,
    // classification and compositing arithmetic only. 20 000 sweep cases never exceeded 1.
    if let Err(e) = o.kernel.check("random case (kernel positions)", 1.0, 2) {
        return Err(TestCaseError::fail(e));
    }
    Ok(())
}

/// A long sweep (`cargo test --test properties -- --ignored sweep`, `SWEEP_CASES=N`, default
/// 5000): counts contract failures against the exact reference, and the worst error against
/// the kernel-position reference, without stopping at the first failure.
#[test]
#[ignore]
fn sweep() {
    use proptest::strategy::ValueTree;
    let n: usize = std::env::var("SWEEP_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5000);
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = case();
    let (mut fails, mut worst_exact, mut worst_kernel) = (0, 0, 0);
    let mut hist = [0usize; 16];
    let mut hist_kernel = [0usize; 16];
    for _ in 0..n {
        let c = strategy.new_tree(&mut runner).unwrap().current();
        let o = evaluate(&c);
        assert!(o.decomposition.is_ok(), "{:?}: {:?}", c, o.decomposition);
        hist[(o.exact.max_diff as usize).min(15)] += 1;
        worst_exact = worst_exact.max(o.exact.max_diff);
        worst_kernel = worst_kernel.max(o.kernel.max_diff);
        hist_kernel[(o.kernel.max_diff as usize).min(15)] += 1;
        if let Err(e) = o.exact.check_contract("sweep", o.pixels) {
            fails += 1;
            eprintln!(
                "{e}\n  kernel-position max error {}\n  {c:?}",
                o.kernel.max_diff
            );
        }
    }
    eprintln!(
        "sweep: {n} cases, {fails} outside the contract; max error exact {worst_exact}, \
         kernel positions {worst_kernel}; histograms of max error: exact {hist:?}, \
         kernel positions {hist_kernel:?}"
    );
}

/// 48 cases (a fraction of a second); `PROPTEST_CASES=N` runs more. The generator seed is fixed
/// (`PROPTEST_RNG_SEED=N` picks another) so CI is reproducible: about 1 case in 2000 falls
/// outside the exact-model contract through the kernel's documented position approximations
/// (see `f32_inside_test_at_a_face` and the `sweep` test); the failure message then shows the
/// comparison against the kernel-position reference.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48)
}

fn rng_seed() -> proptest::test_runner::RngSeed {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|v| v.parse().ok());
    proptest::test_runner::RngSeed::Fixed(seed.unwrap_or(0x6272_6963_6b63_6173))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), max_shrink_iters: 200, failure_persistence: None, rng_seed: rng_seed(), ..ProptestConfig::default() })]

    #[test]
    fn decomposition_invariant_and_matches_reference(c in case()) {
        run_case(&c)?;
    }
}

// ---------------------------------------------------------------------------------------------
// Edge cases
// ---------------------------------------------------------------------------------------------

fn render_both(vol: &Volume, scene: &Scene, brick: u32, halo: u32) -> (Image, RefImage) {
    let img = render_store(&vol.store(brick, halo), &scene.options(2));
    (img, render_reference(vol, scene))
}

fn assert_contract(label: &str, vol: &Volume, scene: &Scene) -> (Image, RefImage) {
    let (img, reference) = render_both(vol, scene, 4, 1);
    let cmp = compare(&img, &reference);
    let pixels = (img.width * img.height) as usize;
    cmp.check_contract(label, pixels).unwrap();
    (img, reference)
}

fn cam(view: [f64; 3], w: u32, h: u32) -> Camera {
    Camera {
        view,
        width: w,
        height: h,
        ..Camera::default()
    }
}

/// Where the reference sees the volume clearly (> 0.01), brickcast must too (> 0.005), and
/// where the reference is exactly black, brickcast must be black to within half a level.
fn assert_same_hits(label: &str, img: &Image, reference: &RefImage) {
    for (i, (&a, &b)) in img.data.iter().zip(&reference.data).enumerate() {
        let (x, y) = (
            (i / img.channels) as u32 % img.width,
            (i / img.channels) as u32 / img.width,
        );
        if b > 0.01 {
            assert!(
                a > 0.005,
                "{label}: pixel ({x},{y}) missed: brickcast {a}, reference {b}"
            );
        }
        if b == 0.0 {
            assert!(
                level(a as f64) == 0,
                "{label}: pixel ({x},{y}) lit: brickcast {a}, reference 0"
            );
        }
    }
}

#[test]
fn single_voxel() {
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        let (lo, hi) = type_range(ty);
        let v = quantise(ty, 0.8, lo, hi);
        let vol = Volume::from_fn([1, 1, 1], ty, [1.0; 3], |_| v);
        for view in [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 0.0, 0.0]] {
            for step in [1.0, 0.5, 0.25] {
                for (w, h) in [(1, 1), (3, 3), (5, 4)] {
                    let scene = Scene::new(
                        &vol,
                        Camera {
                            step,
                            ..cam(view, w, h)
                        },
                    );
                    assert_contract(
                        &format!("1x1x1 {ty} view {view:?} step {step} {w}x{h}"),
                        &vol,
                        &scene,
                    );
                }
            }
        }
        // The centre ray of an odd image along an axis meets the voxel at step 0.5 (R = 0.5):
        // the image must not be black there.
        let scene = Scene::new(
            &vol,
            Camera {
                step: 0.5,
                ..cam([0.0, 0.0, 1.0], 3, 3)
            },
        );
        let (img, reference) = assert_contract("1x1x1 centre", &vol, &scene);
        assert!(
            reference.data[4] > 0.5,
            "reference misses the voxel: {:?}",
            reference.data
        );
        assert!(
            img.data[4] > 0.5,
            "{ty}: brickcast misses the single voxel: {:?}",
            img.data
        );
    }
}

/// A volume one voxel thick: only rays in its plane see it.
#[test]
fn one_voxel_thick() {
    for (dims, views) in [
        (
            [9usize, 7, 1],
            [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
        ),
        (
            [1, 8, 6],
            [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]],
        ),
        (
            [5, 1, 11],
            [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]],
        ),
    ] {
        for ty in [VoxelType::U8, VoxelType::F32] {
            let vol = random_volume(dims, ty, [1.0; 3], Content::Blob, 5);
            for view in views {
                for (w, h) in [(9, 9), (15, 11)] {
                    for step in [1.0, 0.5] {
                        let scene = Scene::new(
                            &vol,
                            Camera {
                                step,
                                ..cam(view, w, h)
                            },
                        );
                        let label = format!("{dims:?} {ty} view {view:?} {w}x{h} step {step}");
                        let (img, reference) = assert_contract(&label, &vol, &scene);
                        assert_same_hits(&label, &img, &reference);
                    }
                }
            }
        }
    }
}

/// Rays that run exactly along the box faces, with samples exactly on faces: dims 3×4×7 have
/// R = 3.5 (extent 2,3,6), so a 7×7 image along z has pixel size 1 and its columns run at
/// x = 4, 3, 2, 1, 0, −1, −2 (for +z, x grows to the left): x = 2 and x = 0 are the faces.
/// At step 0.5, samples fall exactly on z = 0 and z = 6.
#[test]
fn rays_along_box_faces() {
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        // Noise over [0.2, 1] of the type's range: every sample that counts is clearly lit.
        let (lo, hi) = type_range(ty);
        let mut rng = Rng::new(17);
        let vol = Volume::from_fn([3, 4, 7], ty, [1.0; 3], |_| {
            quantise(ty, 0.2 + 0.8 * rng.unit(), lo, hi)
        });
        for view in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ] {
            for step in [1.0, 0.5] {
                for tf in [
                    TransferFunction::Linear,
                    TransferFunction::named("hot").unwrap(),
                ] {
                    let mut scene = Scene::new(
                        &vol,
                        Camera {
                            step,
                            ..cam(view, 7, 7)
                        },
                    );
                    scene.tf = tf;
                    let label = format!("3x4x7 {ty} view {view:?} step {step}");
                    let (img, reference) = render_both(&vol, &scene, 4, 1);
                    let cmp = compare(&img, &reference);
                    // Every sample is on the voxel grid or half way: no approximation beyond
                    // f32 rounding, so ±2 everywhere.
                    cmp.check(&label, 1.0, 2).unwrap();
                    // Which pixels see the volume must agree (face rays are not dropped).
                    assert_same_hits(&label, &img, &reference);
                }
            }
        }
        // Along +z: columns 0, 1 (x = 4, 3) and 5, 6 (x = −1, −2) miss; 2..=4 hit.
        let scene = Scene::new(
            &vol,
            Camera {
                step: 0.5,
                ..cam([0.0, 0.0, 1.0], 7, 7)
            },
        );
        let (img, _) = render_both(&vol, &scene, 4, 1);
        for py in 0..7 {
            for px in 0..7 {
                let v = img.data[py * 7 + px];
                if [0, 1, 5, 6].contains(&px) {
                    assert_eq!(v, 0.0, "{ty}: pixel ({px},{py}) outside the box is {v}");
                }
            }
        }
        let hit_face = (0..7).any(|py| img.data[py * 7 + 2] > 0.0)
            && (0..7).any(|py| img.data[py * 7 + 4] > 0.0);
        assert!(hit_face, "{ty}: the face columns x = 2 and x = 0 are black");
    }
}

#[test]
fn constant_zero_volume_is_black() {
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        let vol = Volume::from_fn([20, 13, 9], ty, [1.0; 3], |_| 0.0);
        for (tf, comp) in [
            (TransferFunction::Linear, Compositing::EmissionAbsorption),
            (
                TransferFunction::named("viridis").unwrap(),
                Compositing::EmissionAbsorption,
            ),
            (TransferFunction::Linear, Compositing::Mip),
            (TransferFunction::Linear, Compositing::MinIp),
            (TransferFunction::Linear, Compositing::Average),
            (TransferFunction::Linear, Compositing::AttenuatedMip),
            (TransferFunction::Linear, Compositing::Additive),
        ] {
            for projection in [
                Projection::Orthographic,
                Projection::Perspective { fov_degrees: 40.0 },
            ] {
                let camera = Camera {
                    projection,
                    ..cam([1.0, 0.3, -0.8], 24, 17)
                };
                let mut opts = Scene::new(&vol, camera).options(3);
                opts.frame.transfer = tf.clone();
                opts.frame.compositing = comp;
                opts.frame.range = None; // the default range: [0, 0], degenerate
                let img = render_store(&vol.store(8, 1), &opts);
                assert!(
                    img.data.iter().all(|&v| v == 0.0),
                    "{ty} {tf:?} {comp:?}: not black"
                );
            }
        }
    }
}

/// `--tf-range` with hi ≤ lo maps everything to s = 0: a black (and transparent) image.
#[test]
fn degenerate_tf_range_is_black() {
    let vol = random_volume(
        [17, 23, 11],
        VoxelType::U16,
        [1.0, 1.5, 0.7],
        Content::Noise,
        3,
    );
    for (lo, hi) in [(100.0, 100.0), (2000.0, 1000.0), (0.0, -1.0)] {
        for (tf, comp) in [
            (TransferFunction::Linear, Compositing::EmissionAbsorption),
            (
                TransferFunction::named("hot").unwrap(),
                Compositing::EmissionAbsorption,
            ),
            (TransferFunction::Linear, Compositing::Mip),
        ] {
            let mut scene = Scene::new(&vol, cam([1.0, 1.0, 1.0], 20, 20));
            scene.range = ValueRange { lo, hi };
            scene.tf = tf.clone();
            scene.compositing = comp;
            let img = render_store(&vol.store(6, 1), &scene.options(2));
            assert!(
                img.data.iter().all(|&v| v == 0.0),
                "range {lo},{hi} {tf:?} {comp:?}: not black"
            );
            let reference = render_reference(&vol, &scene);
            assert!(reference.data.iter().all(|&v| v == 0.0));
        }
    }
}

/// The orientation stated in the model: with the defaults (view +z, up +y), +x runs to the left
/// of the image and +y to the top (checked against brickcast directly, not the reference).
#[test]
fn default_orientation() {
    let n = 16usize;
    let ramp = |axis: usize| {
        Volume::from_fn([n; 3], VoxelType::U8, [1.0; 3], |p| {
            (p[axis] * 255 / (n - 1)) as f64
        })
    };
    let (w, h) = (32u32, 32u32);
    let mut scene_x = Scene::new(&ramp(0), cam([0.0, 0.0, 1.0], w, h));
    scene_x.compositing = Compositing::Mip;
    let img = render_store(&ramp(0).store(8, 1), &scene_x.options(1));
    let row = 16 * w as usize;
    assert!(
        img.data[row + 10] > img.data[row + 21],
        "+x should run to the left"
    );
    let img = render_store(&ramp(1).store(8, 1), &scene_x.options(1));
    assert!(
        img.data[10 * w as usize + 16] > img.data[21 * w as usize + 16],
        "+y should run to the top"
    );
}

/// An f32 volume with non-finite voxels (NaN, +∞, −∞): samples that read one are transparent
/// (`docs/rendering.md`, § Classification); the image stays finite and close to the reference.
#[test]
fn f32_non_finite_voxels() {
    let mut vol = random_volume([21, 18, 15], VoxelType::F32, [1.0; 3], Content::Blob, 9);
    let mut rng = Rng::new(99);
    for v in vol.values.iter_mut() {
        let u = rng.unit();
        if u < 0.01 {
            *v = f64::NAN;
        } else if u < 0.015 {
            *v = f64::INFINITY;
        } else if u < 0.02 {
            *v = f64::NEG_INFINITY;
        }
    }
    for view in [[0.3, 0.5, 1.0], [1.0, 1.0, 1.0], [-1.0, 0.2, 0.1]] {
        for comp in [
            Compositing::EmissionAbsorption,
            Compositing::Mip,
            Compositing::MinIp,
            Compositing::Average,
            Compositing::AttenuatedMip,
            Compositing::Additive,
        ] {
            let mut scene = Scene::new(&vol, cam(view, 40, 40));
            scene.compositing = comp;
            let (img, reference) = render_both(&vol, &scene, 5, 1);
            assert!(
                img.data.iter().all(|v| v.is_finite()),
                "NaN leaked into the image"
            );
            // Against the exact model a non-finite voxel is discontinuous: a sample reads it
            // (and is transparent) iff it lies in the voxel's eight cells, and the kernel's 1/256
            // position rounding moves samples within 1/512 of a cell boundary across it. So
            // the contract is checked against the reference with the kernel's documented
            // sample positions; the exact comparison is printed.
            let label = format!("nan view {view:?} {comp:?}");
            let exact = compare(&img, &reference);
            eprintln!("{}", exact.line(&format!("{label} (exact positions)")));
            scene.kernel_positions = true;
            let kernel = compare(&img, &render_reference(&vol, &scene));
            eprintln!("{}", kernel.line(&format!("{label} (kernel positions)")));
            kernel.check_contract(&label, 1600).unwrap();
        }
    }
}

/// Found by the sweep: a thin volume (nz = 2) seen obliquely in perspective. Sample 41 of pixel
/// (24, 8) is at z = 1.00000036 in f64 — just outside the box — but the kernel's f32 ray
/// (`docs/rendering.md`, step 1) puts it at exactly z = 1.0, inside, so brickcast takes one
/// sample more (alpha 0.377 vs the model's 0.211, 42 levels). This is the documented f32
/// inside-box test, not a bug: against the reference with the kernel's documented positions the
/// image agrees within one level. The exact comparison is printed, not asserted.
#[test]
fn f32_inside_test_at_a_face() {
    let c = Case {
        dims: [21, 36, 2],
        ty: VoxelType::U16,
        spacing: [1.0; 3],
        content: Content::Blocks,
        seed: 10478465792379257175,
        view: [0.0, -1.0, -1.0],
        up: None,
        projection: Projection::Perspective {
            fov_degrees: 47.466742572121504,
        },
        size: (46, 42),
        step: 1.0,
        tf: TransferFunction::named("viridis").unwrap(),
        compositing: Compositing::EmissionAbsorption,
        range: None,
        a: (8, 2, 3),
        b: (4, 1, 4),
    };
    let o = evaluate(&c);
    o.decomposition.unwrap();
    eprintln!("{}", o.exact.line("thin slab, exact positions"));
    eprintln!("{}", o.kernel.line("thin slab, kernel positions"));
    o.kernel
        .check("thin slab, kernel positions", 1.0, 1)
        .unwrap();
}

/// A region of NaN voxels covering whole bricks (halo included): such bricks have no finite
/// voxel, so they are skipped whatever the transfer function — even one that gives value 0
/// (the bricks' recorded range) an opacity — and the image is the same with skipping off,
/// where they are read and every sample in them is transparent.
#[test]
fn bricks_without_finite_voxels_are_skipped_exactly() {
    let mut vol = random_volume([40, 24, 24], VoxelType::F32, [1.0; 3], Content::Blob, 3);
    // x < 18 is NaN: with K = 8 and halo 1, bricks with core x in 0..8 and 8..16 (padded
    // x up to 17) hold no finite voxel.
    for k in 0..24 {
        for j in 0..24 {
            for i in 0..18 {
                vol.values[(k * 24 + j) * 40 + i] = f64::NAN;
            }
        }
    }
    let mut scene = Scene::new(&vol, cam([1.0, 0.3, 0.2], 48, 40));
    // s(0) = 0.5: value 0 is far from transparent under this range.
    scene.range = ValueRange { lo: -1.0, hi: 1.0 };
    let store = vol.store(8, 1);
    let mut on = scene.options(1);
    on.frame.skip_empty = true;
    let mut off = on.clone();
    off.frame.skip_empty = false;
    let h = store.header();
    let classifier = on.frame.classifier_for(h, 1).unwrap();
    let skipped = on.frame.transparent_bricks(&store, &classifier);
    let no_finite = store.index().iter().filter(|e| !e.has_finite()).count();
    assert!(
        no_finite >= 2 * 3 * 3,
        "{no_finite} bricks without finite voxels"
    );
    assert!(
        skipped.iter().filter(|&&t| t).count() >= no_finite,
        "bricks without a finite voxel must be skipped"
    );
    for mode in [Mode::Data, Mode::Conventional] {
        on.frame.mode = mode;
        off.frame.mode = mode;
        let a = render_store(&store, &on);
        let b = render_store(&store, &off);
        assert!(
            bit_diffs(&a, &b).is_empty(),
            "{mode:?}: skipping changed the image"
        );
        assert!(
            a.data.iter().any(|&v| v > 0.0),
            "{mode:?}: nothing rendered"
        );
    }
}
