//! The camera: turns a pixel into a ray in world space, then into voxel space.
//!
//! Semantics (exactly as in `docs/rendering.md`): voxel (i,j,k) sits at world point
//! (i·sx, j·sy, k·sz); the volume box is [0,(nx−1)sx]×[0,(ny−1)sy]×[0,(nz−1)sz], with centre c
//! and R = half its diagonal. The view direction d points from the camera into the volume.

use crate::error::RenderError;
use crate::ray::Ray;

/// Orthographic or perspective projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    Orthographic,
    /// Full vertical/horizontal field of view (of the larger image side), degrees, in (0, 180).
    Perspective {
        fov_degrees: f64,
    },
}

/// Everything that fixes the rays of an image.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    /// View direction (need not be normalised; must not be zero).
    pub view: [f64; 3],
    /// Up hint (need not be normalised).
    pub up: [f64; 3],
    pub width: u32,
    pub height: u32,
    /// Sample distance as a multiple of the smallest voxel spacing.
    pub step: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            projection: Projection::Orthographic,
            view: [0.0, 0.0, 1.0],
            up: [0.0, 1.0, 0.0],
            width: 512,
            height: 512,
            step: 1.0,
        }
    }
}

type V3 = [f64; 3];
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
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
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// A camera fixed to one volume: the orthonormal frame and everything a pixel's ray needs.
#[derive(Clone, Debug)]
pub struct View {
    pub dims: [u64; 3],
    pub spacing: [f64; 3],
    pub width: u32,
    pub height: u32,
    /// Unit view direction d, right r, true up u.
    pub d: V3,
    pub r: V3,
    pub u: V3,
    /// Box centre c and bounding-sphere radius R (world units).
    pub centre: V3,
    pub radius: f64,
    /// Sample distance Δ in world units.
    pub delta: f64,
    /// Image-plane pixel size h (orthographic) or tangent step (perspective).
    pub pixel: f64,
    /// Eye position (perspective only).
    pub eye: Option<V3>,
    /// Largest sample index: samples k = 0..=k_max.
    pub k_max: u32,
}

impl Camera {
    /// Fixes the camera to a volume of `dims` voxels with `spacing`.
    pub fn view(&self, dims: [u64; 3], spacing: [f64; 3]) -> Result<View, RenderError> {
        if self.width == 0 || self.height == 0 || self.width > 32768 || self.height > 32768 {
            return Err(RenderError::Camera(format!(
                "image size {}x{} must be between 1x1 and 32768x32768",
                self.width, self.height
            )));
        }
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(RenderError::Camera(format!(
                "step {} must be positive",
                self.step
            )));
        }
        let vl = norm(self.view);
        if !(vl.is_finite() && vl > 0.0) {
            return Err(RenderError::Camera(
                "view direction must be a non-zero vector".into(),
            ));
        }
        let d = normalize(self.view);
        let ul = norm(self.up);
        if !(ul.is_finite() && ul > 0.0) {
            return Err(RenderError::Camera(
                "up vector must be a non-zero vector".into(),
            ));
        }
        let mut up = normalize(self.up);
        if dot(d, up).abs() > 0.999 {
            up = [0.0, 0.0, 1.0];
            // d parallel to both hints (d = ±z with up = ±z given): fall back to y.
            if dot(d, up).abs() > 0.999 {
                up = [0.0, 1.0, 0.0];
            }
        }
        let r = normalize(cross(d, up));
        let u = cross(r, d);
        let extent = [
            (dims[0] - 1) as f64 * spacing[0],
            (dims[1] - 1) as f64 * spacing[1],
            (dims[2] - 1) as f64 * spacing[2],
        ];
        let centre = scale(extent, 0.5);
        let mut radius = 0.5 * norm(extent);
        let min_spacing = spacing[0].min(spacing[1]).min(spacing[2]);
        if radius == 0.0 {
            // A single voxel: give the box a nominal size so the image is defined.
            radius = 0.5 * min_spacing;
        }
        let delta = self.step * min_spacing;
        let side = self.width.max(self.height) as f64;
        let (pixel, eye, length) = match self.projection {
            Projection::Orthographic => (2.0 * radius / side, None, 2.0 * radius),
            Projection::Perspective { fov_degrees } => {
                if !(fov_degrees > 0.0 && fov_degrees < 180.0) {
                    return Err(RenderError::Camera(format!(
                        "perspective field of view {fov_degrees} must be in (0, 180) degrees"
                    )));
                }
                let half = (fov_degrees * 0.5).to_radians();
                let dist = radius / half.sin();
                (
                    2.0 * half.tan() / side,
                    Some(sub(centre, scale(d, dist))),
                    dist + radius,
                )
            }
        };
        let k_max = (length / delta).floor();
        if k_max > (1u64 << 24) as f64 {
            return Err(RenderError::Camera(format!(
                "step {} gives {:.3e} samples per ray (at most 2^24 are supported)",
                self.step, k_max
            )));
        }
        Ok(View {
            dims,
            spacing,
            width: self.width,
            height: self.height,
            d,
            r,
            u,
            centre,
            radius,
            delta,
            pixel,
            eye,
            k_max: k_max as u32,
        })
    }
}

impl View {
    /// World-space origin and unit direction of pixel (px, py)'s ray.
    pub fn world_ray(&self, px: u32, py: u32) -> (V3, V3) {
        self.world_ray_at(px as f64 + 0.5, py as f64 + 0.5)
    }

    /// World-space ray through image-plane position `(x, y)` in pixel units (pixel centres at
    /// `px + 0.5`), so sparse rays between pixels (the prefetch traversal) use exactly the
    /// camera's expressions.
    pub fn world_ray_at(&self, x: f64, y: f64) -> (V3, V3) {
        let w = self.width as f64;
        let h = self.height as f64;
        let a = x - w / 2.0;
        let b = h / 2.0 - y;
        match self.eye {
            None => {
                let o = add(
                    add(self.centre, scale(self.r, a * self.pixel)),
                    sub(scale(self.u, b * self.pixel), scale(self.d, self.radius)),
                );
                (o, self.d)
            }
            Some(eye) => {
                let dir = normalize(add(
                    self.d,
                    add(scale(self.r, a * self.pixel), scale(self.u, b * self.pixel)),
                ));
                (eye, dir)
            }
        }
    }

    /// The voxel-space ray of pixel (px, py), with its range of samples inside the volume.
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        let (o, dir) = self.world_ray(px, py);
        Ray::new(o, dir, self.delta, self.spacing, self.dims, self.k_max)
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}
