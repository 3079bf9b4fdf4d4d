//! What the renderer tests (`renderer.rs`, `renderer_cancel.rs`) share: the stores, frames,
//! session and the watchdog every render runs under.
#![allow(dead_code)] // each test file uses its own part

use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use brickcast_exec::{
    CancelToken, ExecError, FrameRequest, LevelChoice, Mode, PrefetchOrder, RenderOptions,
    RenderStats, Renderer, SessionOptions,
};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{Levels, MemStorage, Storage, Store, VoxelType, WriteOptions};
use brickcast_testkit::{Content, RawVolume};

/// Longest any render of these tests may take before it counts as a hang.
pub const WATCHDOG: Duration = Duration::from_secs(30);

// ---------------------------------------------------------------------------------------------
// Stores, frames, watchdog
// ---------------------------------------------------------------------------------------------

/// A 60×44×36 u16 volume of random shapes with two coarser levels, bricks of 8 with a halo of
/// 2 (shading): 8×6×5 bricks at level 0, 4×3×3 (partial ones too) at level 1, 2×2×2 at 2.
pub fn volume() -> RawVolume {
    RawVolume::random([60, 44, 36], VoxelType::U16, Content::Shapes, 21)
        .with_spacing([1.0, 1.0, 1.2])
}

pub fn mem_store() -> Store<MemStorage> {
    volume().store_named(
        "renderer-test",
        WriteOptions {
            brick: 8,
            halo: 2,
            levels: Levels::Count(2),
            ..WriteOptions::default()
        },
    )
}

pub fn camera(view: [f64; 3], w: u32, h: u32) -> Camera {
    Camera {
        view,
        width: w,
        height: h,
        ..Camera::default()
    }
}

/// A sequence of different frames: every kind of change a viewer makes between two frames.
pub fn frames() -> Vec<(&'static str, FrameRequest)> {
    let base = FrameRequest {
        camera: camera([0.3, -0.4, 1.0], 40, 32),
        // Faint enough that rays cross most of the volume.
        range: Some(ValueRange {
            lo: 0.0,
            hi: 6000.0,
        }),
        ..FrameRequest::default()
    };
    let f = |what, set: &dyn Fn(&mut FrameRequest)| {
        let mut frame = base.clone();
        set(&mut frame);
        (what, frame)
    };
    vec![
        f("base", &|_| {}),
        f("another view", &|f| f.camera.view = [1.0, 1.0, 1.0]),
        f("program mode, rays order", &|f| {
            f.mode = Mode::Program;
            f.prefetch = PrefetchOrder::Rays;
            f.camera.view = [-1.0, 0.2, 0.1];
        }),
        f("conventional, viridis", &|f| {
            f.mode = Mode::Conventional;
            f.transfer = TransferFunction::named("viridis").unwrap();
        }),
        f("level 1", &|f| f.level = LevelChoice::Fixed(1)),
        f("mip, level 2", &|f| {
            f.compositing = Compositing::Mip;
            f.level = LevelChoice::Fixed(2);
        }),
        f("shaded, opaque", &|f| {
            f.shading = Some(BlinnPhong::default());
            f.range = Some(ValueRange {
                lo: 0.0,
                hi: 1500.0,
            });
            f.transfer = TransferFunction::named("bone").unwrap();
        }),
        f("crop, zoom, background", &|f| {
            f.camera.crop = Some([4.0, 40.0, 0.0, 30.0, 5.0, 1e3]);
            f.camera.zoom = 1.6;
            f.background = Some([0.1, 0.2, 0.3]);
        }),
        f("perspective, turned, level auto", &|f| {
            f.camera.projection = Projection::Perspective { fov_degrees: 40.0 };
            f.camera.azimuth = 40.0;
            f.camera.elevation = 20.0;
            f.level = LevelChoice::Auto { bias: 1.5 };
        }),
        f("conventional level 1 shaded", &|f| {
            f.mode = Mode::Conventional;
            f.level = LevelChoice::Fixed(1);
            f.shading = Some(BlinnPhong::default());
        }),
        f("program, groups, focus", &|f| {
            f.mode = Mode::Program;
            f.group = 3;
            f.camera.focus = Some([10.0, 30.0, 20.0]);
        }),
        f("data, no skipping, step 0.7", &|f| {
            f.skip_empty = false;
            f.skip_occluded = false;
            f.camera.step = 0.7;
        }),
        f("base again", &|_| {}),
        f("level 2 again, data", &|f| f.level = LevelChoice::Fixed(2)),
    ]
}

/// Runs `f` on its own thread, failing the test if it takes longer than [`WATCHDOG`].
pub fn watched<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("watched".into())
        .spawn(move || {
            let _ = tx.send(f());
        })
        .expect("spawn");
    match rx.recv_timeout(WATCHDOG) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => {
            crate::modes_common::dump_threads();
            panic!("{what}: did not finish within {WATCHDOG:?} (hang?)")
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{what}: panicked"),
    }
}

pub type Result2 = Result<(Image, RenderStats), ExecError>;

pub fn render_on<S: Storage + 'static>(
    r: &Arc<Renderer<S>>,
    frame: &FrameRequest,
    cancel: &CancelToken,
) -> Result2 {
    let (r, frame, cancel) = (Arc::clone(r), frame.clone(), cancel.clone());
    watched("renderer frame", move || r.render(&frame, &cancel))
}

/// The one-shot image of `frame` (a fresh renderer, unbounded).
pub fn one_shot<S: Storage>(store: &Store<S>, frame: &FrameRequest) -> Image {
    let opts = RenderOptions {
        frame: frame.clone(),
        session: SessionOptions {
            threads: 2,
            ..SessionOptions::default()
        },
    };
    brickcast_exec::render(store, &opts, Instant::now())
        .unwrap_or_else(|e| panic!("one-shot render of {frame:?}: {e}"))
        .0
}

pub fn session(memory: Option<u64>) -> SessionOptions {
    SessionOptions {
        memory,
        threads: 2,
        readers: 3,
        ..SessionOptions::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Frame sequences
// ---------------------------------------------------------------------------------------------
