//! Images read in place (`Store::from_source`) through the renderer, against store files:
//!
//! * level 0 of a source is bit-identical to the store bricked from the same voxels with the
//!   same brick size and halo — in every mode, with known brick ranges (an index) and without
//!   (learned as bricks are read, so that a second frame skips what the first learned), under
//!   any budget, frame after frame through one renderer, progressive passes included;
//! * an image's own coarser levels — a factor of 3, and anisotropic factors (2, 3, 1), voxel
//!   0 where the level says — against the float64 reference of that level's voxels, with the
//!   sample factor the renderer documents (`sample_factor`: the smallest spacing ratio,
//!   rounded);
//! * the automatic level picks among the image's own levels by their spacing.

mod common;
mod modes_common;

use brickcast_exec::{
    chunk_share, CancelToken, FrameRequest, LevelChoice, Mode, Renderer, SessionOptions,
};
use brickcast_render::{Camera, Compositing, Image, Projection, TransferFunction};
use brickcast_store::{BrickRange, Phantom, Storage, Store, VoxelType};
use brickcast_testkit::bricks::{MemBricks, MemLevel};
use brickcast_testkit::RawVolume;
use common::reference::{compare, render_reference_grid, Scene, Volume};
use modes_common::bit_difference;

fn phantom(dims: [u64; 3], ty: VoxelType, seed: u64) -> RawVolume {
    let v = Volume::from_source(&mut Phantom::new(dims, ty, seed));
    v.raw()
}

fn camera(view: [f64; 3], size: u32) -> Camera {
    Camera {
        view,
        width: size,
        height: size,
        ..Camera::default()
    }
}

fn session(memory: Option<u64>) -> SessionOptions {
    SessionOptions {
        threads: 2,
        memory,
        ..SessionOptions::default()
    }
}

fn render<S: Storage>(
    r: &Renderer<S>,
    frame: &FrameRequest,
) -> (Image, brickcast_exec::RenderStats) {
    r.render(frame, &CancelToken::new())
        .unwrap_or_else(|e| panic!("render: {e}"))
}

/// The index's ranges for a source of the same bricks as `store`.
fn ranges_of<S: Storage>(store: &Store<S>) -> Vec<Vec<BrickRange>> {
    (0..store.level_count())
        .map(|l| {
            let lv = store.level(l).unwrap();
            (0..lv.index().len() as u64)
                .map(|b| lv.brick_range(b).unwrap())
                .collect()
        })
        .collect()
}

fn frames() -> Vec<FrameRequest> {
    let mut out = Vec::new();
    for (view, tf, compositing) in [
        ([0.3, -1.0, 0.6], "linear", Compositing::EmissionAbsorption),
        ([1.0, 0.4, -0.2], "viridis", Compositing::EmissionAbsorption),
        ([-0.5, 0.2, 1.0], "linear", Compositing::Mip),
    ] {
        out.push(FrameRequest {
            camera: camera(view, 40),
            transfer: TransferFunction::named(tf).unwrap(),
            compositing,
            ..FrameRequest::default()
        });
    }
    out
}

#[test]
fn level_0_in_place_is_bit_identical_to_the_store() {
    let mut failures = Vec::new();
    for (name, raw) in [
        ("u8", phantom([37, 29, 33], VoxelType::U8, 3)),
        ("u16", phantom([30, 35, 27], VoxelType::U16, 5)),
        ("i16", phantom([33, 26, 31], VoxelType::I16, 7)),
        ("f32", phantom([28, 31, 29], VoxelType::F32, 9)),
    ] {
        for (brick, halo) in [(8, 1), (16, 2), (32, 1)] {
            let store = raw.store(brick, halo);
            let h = store.header();
            let range = [h.value_min, h.value_max];
            let levels = || {
                vec![MemLevel {
                    volume: raw.clone(),
                    spacing: h.spacing,
                    offset: [0.0; 3],
                }]
            };
            let level0_ranges = vec![ranges_of(&store)[0].clone()];
            for known in [false, true] {
                let (src_store, src) = MemBricks::store(
                    levels(),
                    brick,
                    halo,
                    range,
                    known.then(|| level0_ranges.clone()),
                );
                let small = 3 * store.decoded_sizes().into_iter().max().unwrap() * 4 / 3 + 1;
                for memory in [None, Some(small)] {
                    let file = Renderer::new(store.clone(), session(memory)).unwrap();
                    let in_place = Renderer::new(src_store.clone(), session(memory)).unwrap();
                    for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
                        for (i, f) in frames().iter().enumerate() {
                            let f = FrameRequest { mode, ..f.clone() };
                            let (a, _) = render(&file, &f);
                            // Twice: the second frame uses the ranges the first learned.
                            for pass in 0..2 {
                                let (b, _) = render(&in_place, &f);
                                let label = format!(
                                    "{name} K={brick} h={halo} known={known} memory={memory:?} \
                                     {mode:?} frame {i} pass {pass}"
                                );
                                if let Some(d) = bit_difference(&a, &b) {
                                    failures.push(format!("{label}: {d}"));
                                }
                            }
                        }
                    }
                }
                assert!(src.reads.load(std::sync::atomic::Ordering::Relaxed) > 0);
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Without an index nothing is skipped as transparent in the first frame; the ranges learned
/// then let the second frame skip every brick the store's index lets it skip.
#[test]
fn ranges_are_learned_from_bricks_read() {
    // Half the volume is zero (transparent under the linear function from 0).
    let raw = RawVolume::from_fn([32, 32, 32], |[x, _, _]| if x < 16 { 0u8 } else { 200u8 });
    let store = raw.store(8, 1);
    let h = store.header();
    let (src_store, _) = MemBricks::store(
        vec![MemLevel {
            volume: raw.clone(),
            spacing: h.spacing,
            offset: [0.0; 3],
        }],
        8,
        1,
        [h.value_min, h.value_max],
        None,
    );
    let f = FrameRequest {
        camera: camera([0.0, 0.0, 1.0], 32),
        mode: Mode::Data,
        ..FrameRequest::default()
    };
    let file = Renderer::new(store, session(None)).unwrap();
    let in_place = Renderer::new(src_store.clone(), session(None)).unwrap();
    let (a, sa) = render(&file, &f);
    assert!(sa.bricks_skipped > 0, "the store skips transparent bricks");
    let (b1, s1) = render(&in_place, &f);
    assert_eq!(s1.bricks_skipped, 0, "nothing is known before reading");
    let (b2, s2) = render(&in_place, &f);
    assert_eq!(
        s2.bricks_skipped, sa.bricks_skipped,
        "learned ranges skip as the index does"
    );
    assert!(bit_difference(&a, &b1).is_none() && bit_difference(&a, &b2).is_none());
    // Every range learned is the store index's (bricks behind opaque matter may never have
    // been read: their ranges stay unknown).
    let file = raw.store(8, 1);
    let mut learned = 0;
    for b in 0..src_store.index().len() as u64 {
        if let Some(r) = src_store.brick_range(b) {
            assert_eq!(Some(r), file.brick_range(b), "brick {b}");
            learned += 1;
        }
    }
    assert!(learned >= sa.bricks_skipped, "{learned} ranges learned");
}

/// Level `factor` of `raw`: every `factor[a]`-th voxel from `first[a]` on each axis.
fn subsample(raw: &RawVolume, factor: [u64; 3], first: [u64; 3]) -> RawVolume {
    let n = raw.dims();
    let dims: [u64; 3] = std::array::from_fn(|a| (n[a] - first[a]).div_ceil(factor[a]));
    let values: Vec<f64> = (0..dims[2])
        .flat_map(|z| (0..dims[1]).flat_map(move |y| (0..dims[0]).map(move |x| [x, y, z])))
        .map(|p| raw.at(std::array::from_fn(|a| first[a] + p[a] * factor[a])))
        .collect();
    RawVolume::from_values(dims, raw.voxel_type(), &values)
}

/// An image's own levels (factor 3; anisotropic 2, 3, 1) against the float64 reference of
/// each level's voxels, placed where the level says.
#[test]
fn own_levels_against_the_reference() {
    let raw = phantom([45, 42, 39], VoxelType::U8, 11);
    let s0 = [1.0, 1.0, 1.0];
    let vol = Volume::from_raw(&raw);
    let cases: [([u64; 3], [u64; 3]); 2] = [([3, 3, 3], [1, 1, 1]), ([2, 3, 1], [0, 1, 0])];
    let mut levels = vec![MemLevel {
        volume: raw.clone(),
        spacing: s0,
        offset: [0.0; 3],
    }];
    for (factor, first) in cases {
        levels.push(MemLevel {
            volume: subsample(&raw, factor, first),
            spacing: std::array::from_fn(|a| s0[a] * factor[a] as f64),
            offset: std::array::from_fn(|a| first[a] as f64 * s0[a]),
        });
    }
    let grids: Vec<Volume> = levels[1..]
        .iter()
        .map(|l| {
            let mut v = Volume::from_raw(&l.volume);
            v.spacing = l.spacing;
            v
        })
        .collect();
    let offsets: Vec<[f64; 3]> = levels[1..].iter().map(|l| l.offset).collect();
    let (lo, hi) = vol.min_max();
    let (store, _) = MemBricks::store(levels, 8, 1, [lo, hi], None);
    let r = Renderer::new(store.clone(), session(None)).unwrap();
    let mut failures = Vec::new();
    for (i, (factor, _)) in cases.iter().enumerate() {
        let l = i as u32 + 1;
        let info = &store.levels()[l as usize];
        let want_factor = *factor.iter().min().unwrap() as u32;
        assert_eq!(
            brickcast_exec::sample_factor(&store.levels()[0], info),
            want_factor
        );
        for (view, projection) in [
            ([0.0, 0.0, 1.0], Projection::Orthographic),
            ([1.0, 0.3, -0.8], Projection::Orthographic),
            (
                [-0.4, 1.0, 0.7],
                Projection::Perspective { fov_degrees: 30.0 },
            ),
        ] {
            let mut scene = Scene::new(
                &vol,
                Camera {
                    projection,
                    ..camera(view, 48)
                },
            );
            scene.level = l;
            scene.level_grid = Some((offsets[i], want_factor));
            let mut images = Vec::new();
            for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
                let mut f = scene.options(2).frame;
                f.mode = mode;
                images.push(render(&r, &f).0);
            }
            for img in &images[1..] {
                if let Some(d) = bit_difference(&images[0], img) {
                    failures.push(format!("level {l} {view:?}: modes differ: {d}"));
                }
            }
            let reference = render_reference_grid(&vol, &grids[i], &scene);
            assert!(reference.data.iter().any(|&v| v > 0.05), "black reference");
            let cmp = compare(&images[0], &reference);
            let label = format!("own level {l} factor {factor:?} {projection:?} {view:?}");
            eprintln!("{}", cmp.line(&label));
            failures.extend(cmp.check_contract(&label, (48 * 48) as usize).err());
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The automatic level compares the levels' own spacings: with pixels about 2 voxels wide,
    // level 1 (smallest spacing 3) is the finest that fits, not level 0 or 2 (smallest 1).
    let f = FrameRequest {
        camera: Camera {
            zoom: 0.55,
            ..camera([0.0, 0.0, 1.0], 64)
        },
        level: LevelChoice::Auto { bias: 1.0 },
        ..FrameRequest::default()
    };
    assert_eq!(r.resolve_level(&f).unwrap(), 1);
}

#[test]
fn the_chunk_cache_takes_a_quarter_of_the_budget() {
    assert_eq!(chunk_share(Some(1 << 30)), 1 << 28);
    assert_eq!(chunk_share(None), brickcast_exec::DEFAULT_CHUNK_CACHE);
}

/// A budget too small for the bricks once the chunk cache has its quarter is refused naming
/// the session budget that works, and that budget works.
#[test]
fn the_budget_minimum_counts_the_chunk_share() {
    let raw = phantom([20, 20, 20], VoxelType::U8, 1);
    let (store, _) = MemBricks::store(
        vec![MemLevel {
            volume: raw,
            spacing: [1.0; 3],
            offset: [0.0; 3],
        }],
        8,
        1,
        [0.0, 255.0],
        None,
    );
    let largest = store.decoded_sizes().into_iter().max().unwrap();
    let err = Renderer::new(store.clone(), session(Some(largest))).unwrap_err();
    let msg = err.to_string();
    let need: u64 = msg
        .split("minimum of ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{msg}"));
    assert!(need > largest && msg.contains("chunk cache"), "{msg}");
    Renderer::new(store.clone(), session(Some(need))).unwrap();
    assert!(Renderer::new(store, session(Some(need - 1))).is_err());
}
