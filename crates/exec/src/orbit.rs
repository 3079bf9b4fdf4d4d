//! Orbits (turntables): the views of N frames around the focus, and rendering them one after
//! another through one [`Renderer`].
//!
//! The rule (`docs/rendering.md` § Orbits): with `d` and `u` the request's unit view direction
//! and true up vector (§ Camera: after the up-hint fallback, `--azimuth` and `--elevation`)
//! and `k` the unit axis (`u` itself for [`OrbitAxis::Up`]), frame `i` of `N` is
//!
//! * `i = 0`: the request itself, unchanged (bit for bit `brickcast render` of it);
//! * `i ≥ 1`: the request with `view = Rot(k, θᵢ)·d`, `up = Rot(k, θᵢ)·u`, azimuth and
//!   elevation 0, where `θᵢ = (360·i/N)°` and `Rot` is the right-handed Rodrigues rotation of
//!   § Camera, all in f64.
//!
//! The camera keeps looking at the focus, which stays where it is, so the camera circles the
//! axis through the focus. Every frame is an ordinary [`FrameRequest`]: rendering it alone (the
//! CLI: `brickcast render --view … --up …` with the `{:?}` digits of its vectors, which
//! round-trip) gives the same image as the orbit.

use brickcast_render::{Camera, Image, Projection, RenderError};
use brickcast_store::Storage;

use crate::cancel::CancelToken;
use crate::error::ExecError;
use crate::frame::FrameRequest;
use crate::renderer::Renderer;
use crate::stats::RenderStats;

/// The axis an orbit turns about (through the focus).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OrbitAxis {
    /// The camera's true up vector `u` (`docs/rendering.md` § Camera): a turntable as seen
    /// from the camera.
    Up,
    /// This world-space direction (need not be normalised; must be finite and non-zero). One
    /// parallel to the view direction rolls the camera about it.
    World([f64; 3]),
}

/// Why an orbit cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum OrbitError {
    /// An orbit of zero frames.
    #[error("an orbit needs at least one frame")]
    NoFrames,
    /// An axis that is zero or not finite.
    #[error("orbit axis {0:?} must be a finite, non-zero vector")]
    Axis([f64; 3]),
    /// The request's camera has no frame (a zero view or up vector, a non-finite angle).
    #[error(transparent)]
    Camera(#[from] RenderError),
}

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `v` rotated by `angle` radians about the unit axis `k`, right-handed (Rodrigues:
/// `v·cos θ + (k × v)·sin θ + k·(k·v)·(1 − cos θ)`), exactly as `docs/rendering.md` § Camera
/// writes it.
pub fn rotate(v: V3, k: V3, angle: f64) -> V3 {
    let (s, c) = angle.sin_cos();
    let kv = cross(k, v);
    let along = dot(k, v) * (1.0 - c);
    std::array::from_fn(|a| v[a] * c + kv[a] * s + k[a] * along)
}

/// The unit view direction `d` and true up `u` of `camera` (`docs/rendering.md` § Camera),
/// as [`Camera::view`] computes them: they do not depend on the volume, the image or the
/// projection, so a neutral copy of the camera is fixed to a one-voxel grid, and only its
/// view, up hint and angles can fail.
pub fn camera_frame(camera: &Camera) -> Result<(V3, V3), RenderError> {
    let neutral = Camera {
        projection: Projection::Orthographic,
        width: 1,
        height: 1,
        step: 1.0,
        zoom: 1.0,
        focus: None,
        crop: None,
        ..camera.clone()
    };
    let view = neutral.view([1, 1, 1], [1.0; 3])?;
    Ok((view.d, view.u))
}

/// The N frames of an orbit of one request (see the module documentation). Frames are made on
/// demand ([`Orbit::frame`]), so a long orbit of a request with a large transfer function
/// holds one copy of it, not N.
#[derive(Clone, Debug)]
pub struct Orbit {
    request: FrameRequest,
    frames: u32,
    /// The unit axis.
    axis: V3,
    /// The request's unit view direction and true up.
    d: V3,
    u: V3,
}

impl Orbit {
    /// The orbit of `frames` frames of `request` about `axis`. Fails for zero frames, an axis
    /// that is zero or not finite, and a camera without a frame (zero view or up vector).
    pub fn new(request: &FrameRequest, frames: u32, axis: OrbitAxis) -> Result<Orbit, OrbitError> {
        if frames == 0 {
            return Err(OrbitError::NoFrames);
        }
        let (d, u) = camera_frame(&request.camera)?;
        let axis = match axis {
            OrbitAxis::Up => u,
            OrbitAxis::World(k) => {
                // Scaled by its largest component first, so that neither a tiny nor a huge
                // (finite) axis under- or overflows.
                let m = k.iter().fold(0.0f64, |m, c| m.max(c.abs()));
                if !(k.iter().all(|c| c.is_finite()) && m > 0.0) {
                    return Err(OrbitError::Axis(k));
                }
                let k = k.map(|c| c / m);
                let len = dot(k, k).sqrt();
                k.map(|c| c / len)
            }
        };
        Ok(Orbit {
            request: request.clone(),
            frames,
            axis,
            d,
            u,
        })
    }

    /// The number of frames N.
    pub fn len(&self) -> u32 {
        self.frames
    }

    /// Never true: an orbit has at least one frame.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// The unit axis the camera turns about.
    pub fn axis(&self) -> [f64; 3] {
        self.axis
    }

    /// The request the orbit turns (its frame 0).
    pub fn request(&self) -> &FrameRequest {
        &self.request
    }

    /// The angle of frame `i`, in degrees: `360·i/N`.
    pub fn angle_degrees(&self, i: u32) -> f64 {
        360.0 * i as f64 / self.frames as f64
    }

    /// Frame `i` (0-based; `i` is taken modulo N): the request for `i = 0`, else the request
    /// with its view and up turned by `360·i/N` degrees about the axis (and no azimuth or
    /// elevation, which are part of the turned vectors).
    pub fn frame(&self, i: u32) -> FrameRequest {
        let i = i % self.frames;
        let mut frame = self.request.clone();
        if i == 0 {
            return frame;
        }
        let theta = self.angle_degrees(i).to_radians();
        frame.camera.view = rotate(self.d, self.axis, theta);
        frame.camera.up = rotate(self.u, self.axis, theta);
        frame.camera.azimuth = 0.0;
        frame.camera.elevation = 0.0;
        frame
    }

    /// Every frame, in order.
    pub fn frames(&self) -> impl Iterator<Item = FrameRequest> + '_ {
        (0..self.frames).map(|i| self.frame(i))
    }
}

/// The `frames` frame requests of an orbit of `request` about `axis` ([`Orbit`], collected).
pub fn orbit_requests(
    request: &FrameRequest,
    frames: u32,
    axis: OrbitAxis,
) -> Result<Vec<FrameRequest>, OrbitError> {
    Ok(Orbit::new(request, frames, axis)?.frames().collect())
}

/// One rendered frame of an orbit, as [`render_orbit`] hands it over.
#[derive(Debug)]
pub struct OrbitFrame<'a> {
    /// Its number, 0-based.
    pub index: u32,
    /// What was rendered (its camera's `view` and `up` reproduce it).
    pub request: &'a FrameRequest,
    pub image: Image,
    pub stats: RenderStats,
}

/// Renders every frame of `orbit` through `renderer`, in order, handing each to `on_frame`
/// as soon as it is done (bricks stay in the renderer's cache between frames, within its
/// budget). Stops at the first error: of a frame (as `E`, from [`ExecError`]) or of
/// `on_frame`. Cancelling `cancel` stops it within a frame's cancellation latency with
/// [`ExecError::Interrupted`]: no frame after the cancel is handed over, and a cancelled token
/// never gives `Ok`, even when the last frame was done — so a caller that commits its outputs
/// only on `Ok` leaves nothing behind.
pub fn render_orbit<S, E>(
    renderer: &Renderer<S>,
    orbit: &Orbit,
    cancel: &CancelToken,
    mut on_frame: impl FnMut(OrbitFrame<'_>) -> Result<(), E>,
) -> Result<(), E>
where
    S: Storage,
    E: From<ExecError>,
{
    for index in 0..orbit.len() {
        if cancel.is_cancelled() {
            return Err(ExecError::Interrupted.into());
        }
        let request = orbit.frame(index);
        let (image, stats) = renderer.render(&request, cancel)?;
        if cancel.is_cancelled() {
            return Err(ExecError::Interrupted.into());
        }
        on_frame(OrbitFrame {
            index,
            request: &request,
            image,
            stats,
        })?;
    }
    if cancel.is_cancelled() {
        return Err(ExecError::Interrupted.into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SessionOptions;
    use brickcast_render::{AnimationFormat, AnimationWriter, FrameShape, TransferFunction};
    use brickcast_store::{Phantom, VoxelType, WriteOptions};
    use brickcast_testkit::memory_store;

    fn close(a: V3, b: V3, tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    fn request(view: V3, up: V3) -> FrameRequest {
        let mut r = FrameRequest::default();
        r.camera.view = view;
        r.camera.up = up;
        r.camera.width = 24;
        r.camera.height = 20;
        r
    }

    #[test]
    fn frame_zero_is_the_request_and_the_others_turn_about_the_true_up() {
        let r = request([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
        let orbit = Orbit::new(&r, 4, OrbitAxis::Up).unwrap();
        assert_eq!(orbit.frame(0), r);
        assert_eq!(orbit.axis(), [0.0, 1.0, 0.0]);
        // Right-handed about +y: +z turns to +x, then −z, then −x; up stays.
        let want = [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [-1.0, 0.0, 0.0],
        ];
        for (i, f) in orbit.frames().enumerate() {
            assert!(
                close(f.camera.view, want[i], 1e-15),
                "{i}: {:?}",
                f.camera.view
            );
            assert!(close(f.camera.up, [0.0, 1.0, 0.0], 1e-15), "{i}");
            // Everything but the camera's direction is the request's.
            assert_eq!(f.camera.width, 24);
            assert_eq!(f.transfer, r.transfer);
        }
        // Frame N is frame 0 again.
        assert_eq!(orbit.frame(4), r);
        assert_eq!(orbit.angle_degrees(3), 270.0);
    }

    #[test]
    fn each_turned_frame_renders_the_turned_camera_frame() {
        // An oblique view, an up hint that is not orthogonal to it, and a turn on top.
        let mut r = request([1.0, 0.5, 0.25], [0.2, 1.0, 0.1]);
        r.camera.azimuth = 20.0;
        r.camera.elevation = -35.0;
        let (d0, u0) = camera_frame(&r.camera).unwrap();
        for axis in [OrbitAxis::Up, OrbitAxis::World([0.0, 0.0, 3.0])] {
            let orbit = Orbit::new(&r, 7, axis).unwrap();
            let k = orbit.axis();
            for i in 1..7 {
                let f = orbit.frame(i);
                assert_eq!((f.camera.azimuth, f.camera.elevation), (0.0, 0.0));
                let theta = (360.0 * i as f64 / 7.0).to_radians();
                let (d, u) = camera_frame(&f.camera).unwrap();
                // The camera recomputes the frame from the turned vectors without a fallback.
                assert!(close(d, rotate(d0, k, theta), 1e-14), "{axis:?} {i}");
                assert!(close(u, rotate(u0, k, theta), 1e-14), "{axis:?} {i}");
                // The angle about the axis is θ: the component along k stays.
                assert!((dot(d, k) - dot(d0, k)).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn a_parallel_up_hint_falls_back_before_turning() {
        // View along +y with the default up hint +y: the camera uses the hint +z instead, and
        // the orbit turns that frame (rotating the hint itself would keep falling back).
        let r = request([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]);
        let (_, u) = camera_frame(&r.camera).unwrap();
        assert!(close(u, [0.0, 0.0, 1.0], 1e-15), "{u:?}");
        let orbit = Orbit::new(&r, 4, OrbitAxis::Up).unwrap();
        let f = orbit.frame(1);
        // About +z by 90°: +y turns to −x.
        assert!(
            close(f.camera.view, [-1.0, 0.0, 0.0], 1e-15),
            "{:?}",
            f.camera.view
        );
        assert!(close(f.camera.up, [0.0, 0.0, 1.0], 1e-15));
    }

    #[test]
    fn an_axis_along_the_view_rolls_the_camera() {
        let r = request([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
        let orbit = Orbit::new(&r, 4, OrbitAxis::World([0.0, 0.0, -2.0])).unwrap();
        for i in 0..4 {
            let f = orbit.frame(i);
            assert!(close(f.camera.view, [0.0, 0.0, 1.0], 1e-15), "{i}");
        }
        // About −z by 90°: +y turns to +x; by 180°: −y.
        assert!(close(orbit.frame(1).camera.up, [1.0, 0.0, 0.0], 1e-15));
        assert!(close(orbit.frame(2).camera.up, [0.0, -1.0, 0.0], 1e-15));
    }

    #[test]
    fn zero_frames_bad_axes_and_bad_cameras_are_refused() {
        let r = request([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
        assert!(matches!(
            Orbit::new(&r, 0, OrbitAxis::Up),
            Err(OrbitError::NoFrames)
        ));
        for k in [
            [0.0; 3],
            [-0.0, 0.0, 0.0],
            [f64::NAN, 0.0, 1.0],
            [f64::INFINITY, 0.0, 0.0],
        ] {
            let e = Orbit::new(&r, 3, OrbitAxis::World(k)).unwrap_err();
            assert!(matches!(e, OrbitError::Axis(_)), "{k:?}: {e}");
            assert!(e.to_string().contains("non-zero"), "{e}");
        }
        // Tiny and huge axes are directions like any other.
        for (k, unit) in [
            ([1e-320, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ([0.0, -1e308, 1e308], [0.0, -0.5f64.sqrt(), 0.5f64.sqrt()]),
        ] {
            let orbit = Orbit::new(&r, 3, OrbitAxis::World(k)).unwrap();
            assert!(
                close(orbit.axis(), unit, 1e-15),
                "{k:?}: {:?}",
                orbit.axis()
            );
        }
        let bad = request([0.0; 3], [0.0, 1.0, 0.0]);
        let e = Orbit::new(&bad, 3, OrbitAxis::Up).unwrap_err();
        assert!(e.to_string().contains("view direction"), "{e}");
        assert_eq!(
            orbit_requests(&r, 5, OrbitAxis::Up).unwrap().len(),
            5,
            "five requests"
        );
    }

    fn renderer() -> Renderer<brickcast_store::MemStorage> {
        let store = memory_store(
            "orbit".as_ref(),
            &mut Phantom::new([24; 3], VoxelType::U8, 3),
            WriteOptions {
                brick: 8,
                ..WriteOptions::default()
            },
        );
        Renderer::new(store, SessionOptions::default()).unwrap()
    }

    #[test]
    fn every_frame_equals_a_one_shot_render_of_its_request() {
        let renderer = renderer();
        let mut r = request([1.0, 0.3, 0.2], [0.0, 1.0, 0.0]);
        r.transfer = TransferFunction::named("hot").unwrap();
        let orbit = Orbit::new(&r, 5, OrbitAxis::Up).unwrap();
        let mut seen = Vec::new();
        render_orbit::<_, ExecError>(&renderer, &orbit, &CancelToken::new(), |f| {
            let opts = crate::RenderOptions {
                frame: f.request.clone(),
                session: SessionOptions::default(),
            };
            let (alone, _) = crate::render(renderer.store(), &opts, std::time::Instant::now())?;
            assert_eq!(alone.data, f.image.data, "frame {}", f.index);
            assert_eq!(f.stats.width, 24);
            seen.push(f.index);
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, [0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_cancelled_token_stops_the_orbit_and_its_writer_leaves_nothing() {
        let renderer = renderer();
        let orbit =
            Orbit::new(&request([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]), 6, OrbitAxis::Up).unwrap();
        let dir = tempfile::tempdir().unwrap();
        for name in ["turn.gif", "turn.apng", "frames"] {
            let out = dir.path().join(name);
            let format = AnimationFormat::for_path(&out).unwrap();
            let shape = FrameShape {
                width: 24,
                height: 20,
                channels: orbit.request().channels(),
            };
            let mut writer = AnimationWriter::create(&out, format, shape, 6, 24.0).unwrap();
            let cancel = CancelToken::new();
            let mut handed = 0;
            let r = render_orbit::<_, ExecError>(&renderer, &orbit, &cancel, |f| {
                writer
                    .push(&f.image)
                    .map_err(|e| ExecError::Invalid(e.to_string()))?;
                handed += 1;
                if f.index == 2 {
                    cancel.cancel();
                }
                Ok(())
            });
            assert!(matches!(r, Err(ExecError::Interrupted)), "{name}: {r:?}");
            assert_eq!(
                handed, 3,
                "{name}: frames after the cancel were handed over"
            );
            drop(writer);
            let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
            assert!(left.is_empty(), "{name}: left behind: {left:?}");
        }
        // A token cancelled before the start renders nothing.
        let cancel = CancelToken::new();
        cancel.cancel();
        let mut handed = 0;
        let r = render_orbit::<_, ExecError>(&renderer, &orbit, &cancel, |_| {
            handed += 1;
            Ok(())
        });
        assert!(matches!(r, Err(ExecError::Interrupted)) && handed == 0);
    }
}
