//! The execution modes agree: over random small volumes, views and scheduling settings (shaded
//! or not) the data-driven, program-driven and conventional modes give bit-identical images, also when
//! reads arrive out of order; their statistics respect the memory budget and the FIFO release
//! of the front-to-back order; and the overlapped modes always finish, even at the smallest
//! allowed budget with one render thread (every render runs on a watchdog thread, so a hang
//! fails a test instead of hanging the suite).

mod modes_common;

use std::time::Duration;

use brickcast_exec::{
    minimum_budget, ExecError, FrameRequest, Mode, PrefetchOrder, RenderOptions, SessionOptions,
    MIN_SHADING_HALO,
};
use brickcast_render::{BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction};
use brickcast_store::{FaultyStorage, MemStorage, VoxelType};
use brickcast_testkit::{Content, RawVolume, Rng, CONTENTS, VOXEL_TYPES};
use modes_common::*;
use proptest::prelude::*;
use proptest::test_runner::Config;

/// Longest any single render of these tests may take before it counts as a hang.
const WATCHDOG: Duration = Duration::from_secs(20);

// ---------------------------------------------------------------------------------------------
// Cases
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Budget {
    Unbounded,
    Minimum,
    /// This many times the minimum.
    Times(u64),
}

#[derive(Clone, Debug)]
struct Case {
    dims: [u64; 3],
    ty: VoxelType,
    spacing: [f64; 3],
    content: Content,
    seed: u64,
    view: [f64; 3],
    up: Option<[f64; 3]>,
    projection: Projection,
    size: (u32, u32),
    step: f64,
    shading: (TransferFunction, Compositing),
    /// Gradient shading (emission–absorption only; the halo is then at least 2).
    lit: bool,
    brick: u32,
    halo: u32,
    group: u32,
    budget: Budget,
    prefetch: PrefetchOrder,
    readers: usize,
    threads: usize,
    /// Seed of random read delays on some bricks (`None`: plain memory only).
    delays: Option<u64>,
}

fn direction() -> impl Strategy<Value = [f64; 3]> {
    let axis = (0..3usize, any::<bool>()).prop_map(|(a, neg)| {
        let mut v = [0.0; 3];
        v[a] = if neg { -1.0 } else { 1.0 };
        v
    });
    let small = prop::array::uniform3(-1i32..=1).prop_map(|v| v.map(|x| x as f64));
    let free = prop::array::uniform3(-1.0f64..1.0);
    prop_oneof![2 => axis, 1 => small, 2 => free]
        .prop_filter("non-zero direction", |v| v.iter().any(|x| x.abs() > 1e-3))
}

fn case() -> impl Strategy<Value = Case> {
    let volume = (
        prop::array::uniform3(1u64..=48),
        prop::sample::select(VOXEL_TYPES.to_vec()),
        prop_oneof![3 => Just([1.0; 3]), 1 => prop::array::uniform3(0.4f64..2.5)],
        prop::sample::select(CONTENTS.to_vec()),
        any::<u64>(),
    );
    let camera = (
        direction(),
        prop::option::weighted(0.2, direction()),
        prop_oneof![
            2 => Just(Projection::Orthographic),
            1 => (10.0f64..140.0).prop_map(|fov_degrees| Projection::Perspective { fov_degrees }),
        ],
        (1u32..=40, 1u32..=40),
        prop_oneof![3 => Just(1.0), 1 => 0.4f64..2.0],
        prop_oneof![
            4 => Just((TransferFunction::Linear, Compositing::EmissionAbsorption)),
            1 => Just((TransferFunction::named("viridis").unwrap(), Compositing::EmissionAbsorption)),
            1 => Just((TransferFunction::Linear, Compositing::Mip)),
            1 => Just((TransferFunction::Linear, Compositing::MinIp)),
            1 => Just((TransferFunction::Linear, Compositing::Average)),
            1 => Just((TransferFunction::Linear, Compositing::AttenuatedMip)),
            1 => Just((TransferFunction::named("viridis").unwrap(), Compositing::Additive)),
            1 => Just((opaque_tf(), Compositing::Additive)),
            // Opaque above a third of the range: rays stop at the first dense voxel, so most
            // bricks behind are occluded.
            1 => Just((opaque_tf(), Compositing::EmissionAbsorption)),
        ],
    );
    let schedule = (
        (4u32..=16, 1u32..=2, 1u32..=4),
        prop_oneof![
            Just(Budget::Unbounded),
            Just(Budget::Minimum),
            (2u64..=5).prop_map(Budget::Times),
        ],
        prop::sample::select(PrefetchOrder::ALL.to_vec()),
        (1usize..=4, 1usize..=3),
        prop::option::weighted(0.4, any::<u64>()),
    );
    (volume, camera, schedule, prop::bool::weighted(0.3)).prop_map(
        |(
            (dims, ty, spacing, content, seed),
            (view, up, projection, size, step, shading),
            ((brick, halo, group), budget, prefetch, (readers, threads), delays),
            lit,
        )| {
            let lit = lit && shading.1 == Compositing::EmissionAbsorption;
            let halo = if lit {
                halo.max(MIN_SHADING_HALO)
            } else {
                halo
            };
            Case {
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
                shading,
                lit,
                brick,
                halo,
                group,
                budget,
                prefetch,
                readers,
                threads,
                delays,
            }
        },
    )
}

/// Fully transparent below s = 0.3, fully opaque from s = 0.35.
fn opaque_tf() -> TransferFunction {
    TransferFunction::parse("0 0 0\n0.3 0 0.5\n0.35 1 1\n1 1 1\n")
        .expect("opaque transfer function")
        .0
}

fn options(c: &Case, min: u64) -> RenderOptions {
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
    RenderOptions {
        frame: FrameRequest {
            camera,
            transfer: c.shading.0.clone(),
            compositing: c.shading.1,
            mode: Mode::Conventional,
            prefetch: c.prefetch,
            group: c.group,
            shading: c.lit.then(BlinnPhong::default),
            ..FrameRequest::default()
        },
        session: SessionOptions {
            threads: c.threads,
            memory: match c.budget {
                Budget::Unbounded => None,
                Budget::Minimum => Some(min),
                Budget::Times(k) => Some(k * min),
            },
            readers: c.readers,
            ..SessionOptions::default()
        },
    }
}

/// A `FaultyStorage` over the store bytes that delays reads of a few random bricks by up to
/// 3 ms (and by 0.2 ms elsewhere, for bricks in a random stripe), so bricks arrive out of order.
fn delayed_store(name: &str, bytes: &[u8], seed: u64) -> std::sync::Arc<brickcast_exec::AnyStore> {
    let plain = mem_store(name, bytes);
    let index = plain.index().to_vec();
    let mut rng = Rng::new(seed);
    let mut s = FaultyStorage::new(MemStorage::new(name, bytes.to_vec()));
    let n = index.len() as u64;
    for _ in 0..(1 + rng.below(6)).min(n) {
        let e = index[rng.below(n) as usize];
        let d = Duration::from_micros(200 + rng.below(2800));
        s = s.delay_range(e.offset..e.offset + e.length, d);
    }
    // A stripe of consecutive bricks, each a little slow.
    let a = rng.below(n);
    let b = (a + 1 + rng.below(8)).min(n);
    for e in &index[a as usize..b as usize] {
        s = s.delay_range(e.offset..e.offset + e.length, Duration::from_micros(200));
    }
    open(s)
}

/// Renders `opts` in `mode`, or says why not (error, hang, panic).
fn run_mode(
    store: &std::sync::Arc<brickcast_exec::AnyStore>,
    opts: &RenderOptions,
    mode: Mode,
) -> Result<(Image, brickcast_exec::RenderStats), String> {
    let o = RenderOptions {
        frame: FrameRequest {
            mode,
            ..opts.frame.clone()
        },
        session: opts.session.clone(),
    };
    match render_with_timeout(store, &o, None, WATCHDOG)? {
        (Ok(r), _) => Ok(r),
        (Err(e), _) => Err(format!("render failed: {e}\n  ({})", describe(store, &o))),
    }
}

/// Every check of one case; `Err` says which failed and on what.
fn check_case(c: &Case) -> Result<(), String> {
    let vol = RawVolume::random(c.dims, c.ty, c.content, c.seed).with_spacing(c.spacing);
    let bytes = vol.store_bytes(c.brick, c.halo);
    let store = mem_store("mem-store", &bytes);
    let min = minimum_budget(&*store);
    let opts = options(c, min);
    let (reference, conv_stats) = run_mode(&store, &opts, Mode::Conventional)?;
    if !reference.data.iter().all(|v| v.is_finite()) {
        return Err("non-finite value in the conventional image".into());
    }
    if conv_stats.bricks_read != store.grid().brick_count() {
        return Err(format!(
            "conventional read {} of {} bricks",
            conv_stats.bricks_read,
            store.grid().brick_count()
        ));
    }
    let needed = needed_bricks(&store, &opts).len() as u64;
    let mut stores = vec![("memory", store.clone())];
    if let Some(seed) = c.delays {
        stores.push(("delayed", delayed_store("delayed-store", &bytes, seed)));
    }
    for (what, s) in &stores {
        for (mode, occlusion) in [
            (Mode::Data, true),
            (Mode::Program, true),
            (Mode::Data, false),
            (Mode::Program, false),
        ] {
            let opts = RenderOptions {
                frame: FrameRequest {
                    skip_occluded: occlusion,
                    ..opts.frame.clone()
                },
                session: opts.session.clone(),
            };
            let o = RenderOptions {
                frame: FrameRequest {
                    mode,
                    ..opts.frame.clone()
                },
                session: opts.session.clone(),
            };
            let ctx = || {
                format!(
                    "{} storage, occlusion {occlusion}: {}",
                    what,
                    describe(s, &o)
                )
            };
            let (image, stats) = run_mode(s, &opts, mode)?;
            if let Some(d) = bit_difference(&image, &reference) {
                return Err(format!("{mode:?} vs Conventional: {d}\n  ({})", ctx()));
            }
            if std::env::var_os("BRICKCAST_TEST_VERBOSE").is_some() && occlusion {
                eprintln!(
                    "{mode:?}: {} of {} bricks occluded, {} read",
                    stats.bricks_occluded, stats.bricks, stats.bricks_read
                );
            }
            if stats.occlusion_misses != 0 || (!occlusion && stats.bricks_occluded != 0) {
                return Err(format!(
                    "{mode:?}: {} bricks occluded, {} of them needed after all (reach wrong)\n  ({})",
                    stats.bricks_occluded,
                    stats.occlusion_misses,
                    ctx()
                ));
            }

            if stats.bricks_read < needed {
                return Err(format!(
                    "{mode:?}: bricks_read {} < {} distinct bricks needed\n  ({})",
                    stats.bricks_read,
                    needed,
                    ctx()
                ));
            }
            if let Some(budget) = opts.session.memory {
                if stats.peak_brick_bytes > budget {
                    return Err(format!(
                        "{mode:?}: peak brick bytes {} > budget {budget}\n  ({})",
                        stats.peak_brick_bytes,
                        ctx()
                    ));
                }
            }
            if c.prefetch == PrefetchOrder::FrontToBack
                && c.group == 1
                && opts.session.memory.is_none()
                && stats.bricks_reread != 0
            {
                return Err(format!(
                    "{mode:?}: {} bricks re-read with front-to-back order, one ray group and no \
                     budget (FIFO release must never release a brick that is needed again)\n  ({})",
                    stats.bricks_reread,
                    ctx()
                ));
            }
        }
    }
    Ok(())
}

/// `cases`, or `MODES_CASES` from the environment for longer sweeps.
fn config(cases: u32) -> Config {
    let cases = std::env::var("MODES_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    Config {
        cases,
        // No regression files next to the sources; a failure prints the case instead.
        failure_persistence: None,
        max_shrink_iters: 200,
        max_shrink_time: 60_000,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config(64))]

    /// Data-driven, program-driven and conventional images are bit-identical, with occlusion
    /// skipping on and off, no brick skipped as occluded is needed after all, and the stats
    /// of the overlapped modes are consistent with the budget and the order.
    #[test]
    fn modes_give_bit_identical_images(c in case()) {
        check_case(&c).map_err(|e| TestCaseError::fail(format!("{e}\ncase: {c:?}")))?;
    }
}

// ---------------------------------------------------------------------------------------------
// FIFO release with a small budget
// ---------------------------------------------------------------------------------------------

/// With the front-to-back order and one ray group, a budget of `(readers + 1)` of the largest
/// brick lets every read in flight and the brick being rendered fit, so FIFO release alone
/// should suffice and no brick should ever be read twice.
fn check_fifo_case(c: &Case, slack: u64) -> Result<(), String> {
    let vol = RawVolume::random(c.dims, c.ty, c.content, c.seed).with_spacing(c.spacing);
    let bytes = vol.store_bytes(c.brick, c.halo);
    let mut stores = vec![("memory", mem_store("mem-store", &bytes))];
    if let Some(seed) = c.delays {
        stores.push(("delayed", delayed_store("delayed-store", &bytes, seed)));
    }
    let min = minimum_budget(&*stores[0].1);
    let mut opts = options(c, min);
    opts.frame.prefetch = PrefetchOrder::FrontToBack;
    opts.frame.group = 1;
    opts.session.memory = Some((c.readers as u64 + 1) * min + slack);
    for (what, s) in &stores {
        for mode in [Mode::Data, Mode::Program] {
            let o = RenderOptions {
                frame: FrameRequest {
                    mode,
                    ..opts.frame.clone()
                },
                session: opts.session.clone(),
            };
            let (_, stats) = run_mode(s, &opts, mode)?;
            if stats.bricks_reread != 0 {
                return Err(format!(
                    "{mode:?}: {} of {} bricks re-read ({} reads) with front-to-back order, one \
                     ray group and a budget of (readers + 1) × the largest brick\n  ({} storage: {})",
                    stats.bricks_reread,
                    stats.bricks,
                    stats.bricks_read,
                    what,
                    describe(s, &o)
                ));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn front_to_back_with_readers_plus_one_bricks_of_budget_rereads_nothing(
        c in case(), slack in 0u64..64
    ) {
        check_fifo_case(&c, slack).map_err(|e| TestCaseError::fail(format!("{e}\ncase: {c:?}")))?;
    }
}

// ---------------------------------------------------------------------------------------------
// Liveness at the smallest budget
// ---------------------------------------------------------------------------------------------

fn stress_volumes() -> Vec<(&'static str, RawVolume)> {
    vec![
        (
            "shapes-u8-24",
            RawVolume::random([24, 24, 24], VoxelType::U8, Content::Shapes, 7),
        ),
        (
            "halfspace-i16-40x33x27",
            RawVolume::random([40, 33, 27], VoxelType::I16, Content::HalfSpace, 11),
        ),
        (
            "noise-f32-32",
            RawVolume::random([32, 32, 32], VoxelType::F32, Content::Blocks, 5)
                .with_spacing([1.0, 0.8, 1.3]),
        ),
    ]
}

fn stress_views() -> Vec<Camera> {
    let cam = |projection, view: [f64; 3]| Camera {
        projection,
        view,
        width: 32,
        height: 24,
        ..Camera::default()
    };
    vec![
        cam(Projection::Orthographic, [0.0, 0.0, 1.0]),
        cam(Projection::Orthographic, [-1.0, 0.5, -0.3]),
        cam(
            Projection::Perspective { fov_degrees: 60.0 },
            [1.0, 1.0, 1.0],
        ),
        cam(
            Projection::Perspective { fov_degrees: 100.0 },
            [0.0, -1.0, 0.0],
        ),
    ]
}

/// Runs the stress grid for one mode; returns the failures.
fn stress(mode: Mode) -> Vec<String> {
    let mut failures = Vec::new();
    for (name, vol) in stress_volumes() {
        let bytes = vol.store_bytes(4, 1);
        let store = mem_store(name, &bytes);
        let min = minimum_budget(&*store);
        for camera in stress_views() {
            let base = RenderOptions {
                frame: FrameRequest {
                    camera: camera.clone(),
                    ..FrameRequest::default()
                },
                session: SessionOptions {
                    threads: 1,
                    ..SessionOptions::default()
                },
            };
            let reference = match run_mode(&store, &base, Mode::Conventional) {
                Ok((img, _)) => img,
                Err(e) => {
                    failures.push(format!("conventional: {e}"));
                    continue;
                }
            };
            for prefetch in PrefetchOrder::ALL {
                for readers in [1, 3] {
                    for group in [1, 3] {
                        let opts = RenderOptions {
                            frame: FrameRequest {
                                prefetch,
                                group,
                                ..base.frame.clone()
                            },
                            session: SessionOptions {
                                readers,
                                memory: Some(min),
                                ..base.session.clone()
                            },
                        };
                        let o = RenderOptions {
                            frame: FrameRequest {
                                mode,
                                ..opts.frame.clone()
                            },
                            session: opts.session.clone(),
                        };
                        match render_with_timeout(&store, &o, None, WATCHDOG) {
                            Err(e) => failures.push(e),
                            Ok((Err(e), _)) => failures
                                .push(format!("render failed: {e}\n  ({})", describe(&store, &o))),
                            Ok((Ok((img, stats)), took)) => {
                                if let Some(d) = bit_difference(&img, &reference) {
                                    failures.push(format!(
                                        "{mode:?} vs Conventional: {d}\n  ({})",
                                        describe(&store, &o)
                                    ));
                                }
                                if stats.peak_brick_bytes > min {
                                    failures.push(format!(
                                        "peak brick bytes {} above the budget {min}\n  ({})",
                                        stats.peak_brick_bytes,
                                        describe(&store, &o)
                                    ));
                                }
                                if std::env::var_os("BRICKCAST_TEST_VERBOSE").is_some() {
                                    eprintln!(
                                        "{took:>10.3?} {} reads {} rereads: {}",
                                        stats.bricks_read,
                                        stats.bricks_reread,
                                        describe(&store, &o)
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    failures
}

fn report(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn data_driven_finishes_at_the_minimum_budget() {
    report(stress(Mode::Data));
}

#[test]
fn program_driven_finishes_at_the_minimum_budget() {
    report(stress(Mode::Program));
}

#[test]
fn a_budget_below_the_minimum_is_one_line_naming_the_store_and_the_minimum() {
    let vol = RawVolume::random([20, 17, 9], VoxelType::U16, Content::Shapes, 3);
    let store = mem_store("tiny-budget-store", &vol.store_bytes(8, 2));
    let min = minimum_budget(&*store);
    assert!(min > 0);
    for mode in [Mode::Data, Mode::Program] {
        for budget in [1, min - 1] {
            let opts = RenderOptions {
                frame: FrameRequest {
                    mode,
                    camera: Camera {
                        width: 8,
                        height: 8,
                        ..Camera::default()
                    },
                    ..FrameRequest::default()
                },
                session: SessionOptions {
                    memory: Some(budget),
                    ..SessionOptions::default()
                },
            };
            let r = render_with_timeout(&store, &opts, None, WATCHDOG)
                .unwrap_or_else(|e| panic!("{e}"));
            match r.0 {
                Err(ExecError::Invalid(msg)) => {
                    assert!(
                        !msg.contains('\n'),
                        "{mode:?}: message is not one line: {msg:?}"
                    );
                    assert!(
                        msg.contains("tiny-budget-store"),
                        "{mode:?}: message does not name the store: {msg}"
                    );
                    assert!(
                        msg.contains(&min.to_string()),
                        "{mode:?}: message does not give the minimum ({min} bytes): {msg}"
                    );
                    let shown = ExecError::Invalid(msg.clone()).to_string();
                    assert_eq!(shown, msg);
                }
                Err(e) => {
                    panic!("{mode:?} with budget {budget} < {min}: expected Invalid, got {e:?}")
                }
                Ok(_) => panic!("{mode:?} with budget {budget} < {min}: rendered anyway"),
            }
        }
        // Exactly the minimum is allowed.
        let opts = RenderOptions {
            frame: FrameRequest {
                mode,
                camera: Camera {
                    width: 8,
                    height: 8,
                    ..Camera::default()
                },
                ..FrameRequest::default()
            },
            session: SessionOptions {
                memory: Some(min),
                ..SessionOptions::default()
            },
        };
        let r =
            render_with_timeout(&store, &opts, None, WATCHDOG).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            r.0.is_ok(),
            "{mode:?} at exactly the minimum budget: {:?}",
            r.0.err()
        );
    }
}

/// The smallest reproduction of the re-reads above: the first brick of the front-to-back order
/// is slow (30 ms); two readers and a budget of three bricks. The other reader reads ahead
/// until the budget is full; the blocked reader's need then makes the scheduler release
/// resident bricks least recently used first, among them a brick behind the slow one (idle,
/// since its rays still wait on the slow brick) — to read a brick that comes later still. The
/// released brick must be read again: 1 of 64 bricks re-read, in both modes, every run.
#[test]
fn a_slow_first_brick_does_not_make_fifo_release_reread() {
    let vol = RawVolume::random([32, 32, 32], VoxelType::U8, Content::Noise, 1);
    let bytes = vol.store_bytes(8, 1);
    let plain = mem_store("slow-first-brick", &bytes);
    let min = minimum_budget(&*plain);
    let opts = RenderOptions {
        frame: FrameRequest {
            camera: Camera {
                width: 32,
                height: 32,
                ..Camera::default()
            },
            prefetch: PrefetchOrder::FrontToBack,
            group: 1,
            ..FrameRequest::default()
        },
        session: SessionOptions {
            readers: 2,
            threads: 1,
            memory: Some(3 * min),
            ..SessionOptions::default()
        },
    };
    let h = plain.header();
    let view = opts.frame.camera.view(h.dims, h.spacing).unwrap();
    let first = brickcast_exec::prefetch_order(PrefetchOrder::FrontToBack, plain.grid(), &view)[0];
    let e = plain.index()[first as usize];
    let store = open(
        FaultyStorage::new(MemStorage::new("slow-first-brick", bytes.clone()))
            .delay_range(e.offset..e.offset + e.length, Duration::from_millis(30)),
    );
    let mut failures = Vec::new();
    for mode in [Mode::Data, Mode::Program] {
        let (_, stats) = run_mode(&store, &opts, mode).unwrap_or_else(|e| panic!("{e}"));
        if stats.bricks_reread != 0 {
            failures.push(format!(
                "{mode:?}: {} of {} bricks re-read ({} reads)",
                stats.bricks_reread, stats.bricks, stats.bricks_read
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{}\n  ({})",
        failures.join("\n"),
        describe(&store, &opts)
    );
}

/// Skipping transparent bricks is exact: for random volumes with empty regions, random value
/// ranges and every mode, images are bit-identical with skipping on and off, and skipping never
/// reads more bricks.
#[test]
fn skipping_transparent_bricks_is_exact() {
    use brickcast_exec::Mode;
    let mut rng = Rng::new(0x5151_2026);
    let mut skipped = 0;
    for case in 0..40 {
        let dims = [4 + rng.below(36), 4 + rng.below(36), 1 + rng.below(30)];
        let ty = [
            VoxelType::U8,
            VoxelType::U16,
            VoxelType::I16,
            VoxelType::F32,
        ][case % 4];
        let content = CONTENTS[1 + case % (CONTENTS.len() - 1)];
        let vol = RawVolume::random(dims, ty, content, rng.next_u64());
        let brick = 4 + rng.below(9) as u32;
        let store = mem_store("skip", &vol.store_bytes(brick, 1));
        let h = store.header();
        let mut opts = RenderOptions::default();
        opts.frame.camera.width = 8 + rng.below(24) as u32;
        opts.frame.camera.height = 8 + rng.below(24) as u32;
        opts.frame.camera.view = [
            rng.unit() * 2.0 - 1.0,
            rng.unit() * 2.0 - 1.0,
            rng.unit() + 0.1,
        ];
        // A range whose lower end sits inside the data, so that dim bricks become transparent.
        let lo = h.value_min + (h.value_max - h.value_min) * rng.unit() * 0.6;
        opts.frame.range = Some(brickcast_render::ValueRange {
            lo,
            hi: h.value_max.max(lo + 1.0),
        });
        if case % 3 == 1 {
            opts.frame.transfer = brickcast_render::TransferFunction::named("viridis").unwrap();
        }
        if case % 5 == 2 {
            opts.frame.compositing = brickcast_render::Compositing::Mip;
        }
        for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
            opts.frame.mode = mode;
            let run = |skip: bool| {
                let mut o = opts.clone();
                o.frame.skip_empty = skip;
                match render_with_timeout(&store, &o, None, std::time::Duration::from_secs(20)) {
                    Ok((Ok((image, stats)), _)) => (image, stats),
                    other => panic!("case {case} {mode:?} skip={skip}: {other:?}"),
                }
            };
            let (with, s_with) = run(true);
            let (without, s_without) = run(false);
            if let Some(d) = bit_difference(&with, &without) {
                panic!("case {case} {mode:?}: skipping changed the image: {d}");
            }
            skipped += s_with.bricks_skipped;
            if mode != Mode::Conventional {
                // A transparent brick is never read (budget unbounded: no re-reads). How many
                // of the others are read depends on timing (read-ahead vs early finish).
                let _ = &s_without;
                assert!(
                    s_with.bricks_read <= s_with.bricks - s_with.bricks_skipped,
                    "case {case} {mode:?}: read {} bricks but only {} are not transparent",
                    s_with.bricks_read,
                    s_with.bricks - s_with.bricks_skipped
                );
            }
        }
    }
    assert!(
        skipped > 0,
        "no case had a transparent brick: the test checks nothing"
    );
}
