//! The camera: turns a pixel into a ray in world space, then into voxel space.
//!
//! Semantics (exactly as in `docs/rendering.md`): voxel (i,j,k) sits at world point
//! (i·sx, j·sy, k·sz); the volume box is [0,(nx−1)sx]×[0,(ny−1)sy]×[0,(nz−1)sz], with centre c
//! and R = half its diagonal. The view direction d points from the camera into the volume.

use crate::error::RenderError;
use crate::ray::{reciprocals, voxel_step, Ray};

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
    /// Sample distance as a multiple of the smallest voxel spacing (of level 0).
    pub step: f64,
    /// Magnification: 1 fits the volume's bounding sphere to the image; 2 shows half as much.
    pub zoom: f64,
    /// The point the camera looks at and orbits about (world units); `None`: the volume centre.
    pub focus: Option<[f64; 3]>,
    /// Rotation of the view about the camera's up vector, degrees (`docs/rendering.md`).
    pub azimuth: f64,
    /// Rotation of the view about the camera's right vector (after the azimuth), degrees.
    pub elevation: f64,
    /// Samples are taken only inside this box `[x0, x1, y0, y1, z0, z1]` of level-0 voxel
    /// coordinates (closed; it is intersected with the volume box); `None`: the whole volume.
    pub crop: Option<[f64; 6]>,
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
            zoom: 1.0,
            focus: None,
            azimuth: 0.0,
            elevation: 0.0,
            crop: None,
        }
    }
}

/// The voxel grid a view casts its rays into: level 0 of a volume, or a coarser level
/// (`docs/rendering.md` § Levels). The camera is always placed by level 0; a level only
/// changes where the samples are looked up and how far apart they are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleGrid {
    /// Voxels of the grid.
    pub dims: [u64; 3],
    /// World distance between its voxels (`2^l · s₀` for level l).
    pub spacing: [f64; 3],
    /// World position of its voxel 0 (`(2^l − 1)/2 · s₀` for level l; 0 for level 0).
    pub origin: [f64; 3],
    /// Sample distance factor: samples are `factor · Δ` apart (`2^l` for level l).
    pub factor: u32,
}

impl SampleGrid {
    /// Level 0 of a volume: the grid itself.
    pub fn base(dims: [u64; 3], spacing: [f64; 3]) -> SampleGrid {
        SampleGrid {
            dims,
            spacing,
            origin: [0.0; 3],
            factor: 1,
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
///
/// `dims` and `spacing` are those of the grid rays are cast into (the level); the camera's
/// frame (`centre`, `radius`, `pixel`, `eye`) is always that of level 0.
#[derive(Clone, Debug)]
pub struct View {
    pub dims: [u64; 3],
    pub spacing: [f64; 3],
    /// World position of the grid's voxel 0 (non-zero for coarser levels).
    pub origin: [f64; 3],
    /// The box rays take samples in, in the grid's voxel coordinates (closed): the volume
    /// box `[0, n−1]`, or the crop box intersected with it.
    pub sample_lo: [f32; 3],
    pub sample_hi: [f32; 3],
    pub width: u32,
    pub height: u32,
    /// Unit view direction d, right r, true up u.
    pub d: V3,
    pub r: V3,
    pub u: V3,
    /// Focus f (the box centre c unless given) and the distance `R' = R + |f − c|` from it
    /// at which orthographic rays start, R being the bounding sphere's radius (world units).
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
    /// Orthographic views: every ray's step `d` (f32, as [`Ray::new_in`] rounds it) and its
    /// reciprocals, computed once instead of per ray (the same values: every ray of an
    /// orthographic view has direction `d` and distance `delta`).
    ortho_step: Option<([f32; 3], [f64; 3])>,
}

impl Camera {
    /// Fixes the camera to a volume of `dims` voxels with `spacing` (level 0).
    pub fn view(&self, dims: [u64; 3], spacing: [f64; 3]) -> Result<View, RenderError> {
        self.view_of(dims, spacing, &SampleGrid::base(dims, spacing))
    }

    /// Fixes the camera to a volume of `dims` voxels with `spacing` (level 0, which places
    /// the camera) and casts its rays into `grid` (level 0 itself, or a coarser level).
    pub fn view_of(
        &self,
        dims: [u64; 3],
        spacing: [f64; 3],
        grid: &SampleGrid,
    ) -> Result<View, RenderError> {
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
        if !(self.zoom.is_finite() && self.zoom > 0.0) {
            return Err(RenderError::Camera(format!(
                "zoom {:.3e} must be positive",
                self.zoom
            )));
        }
        if !(self.azimuth.is_finite() && self.elevation.is_finite()) {
            return Err(RenderError::Camera(
                "azimuth and elevation must be finite".into(),
            ));
        }
        if grid.factor == 0 || grid.dims.contains(&0) {
            return Err(RenderError::Camera("empty sample grid".into()));
        }
        let vl = norm(self.view);
        if !(vl.is_finite() && vl > 0.0) {
            return Err(RenderError::Camera(
                "view direction must be a non-zero vector".into(),
            ));
        }
        let mut d = normalize(self.view);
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
        let mut r = normalize(cross(d, up));
        let mut u = cross(r, d);
        if self.azimuth != 0.0 || self.elevation != 0.0 {
            // Azimuth about the true up, then elevation about the (new) right.
            d = rotate(d, u, self.azimuth.to_radians());
            r = normalize(cross(d, u));
            d = rotate(d, r, self.elevation.to_radians());
            u = rotate(u, r, self.elevation.to_radians());
            r = normalize(cross(d, u));
            u = cross(r, d);
        }
        let extent = [
            (dims[0] - 1) as f64 * spacing[0],
            (dims[1] - 1) as f64 * spacing[1],
            (dims[2] - 1) as f64 * spacing[2],
        ];
        let box_centre = scale(extent, 0.5);
        let mut radius = 0.5 * norm(extent);
        let min_spacing = spacing[0].min(spacing[1]).min(spacing[2]);
        if radius == 0.0 {
            // A single voxel: give the box a nominal size so the image is defined.
            radius = 0.5 * min_spacing;
        }
        let centre = match self.focus {
            None => box_centre,
            Some(f) => {
                if !f.iter().all(|v| v.is_finite()) {
                    return Err(RenderError::Camera("focus must be a finite point".into()));
                }
                f
            }
        };
        // Rays start R' from the focus, outside the volume wherever the focus is.
        let reach = radius + norm(sub(centre, box_centre));
        let delta = self.step * min_spacing * grid.factor as f64;
        let side = self.width.max(self.height) as f64;
        let (pixel, eye, length) = match self.projection {
            Projection::Orthographic => (2.0 * radius / side / self.zoom, None, 2.0 * reach),
            Projection::Perspective { fov_degrees } => {
                if !(fov_degrees > 0.0 && fov_degrees < 180.0) {
                    return Err(RenderError::Camera(format!(
                        "perspective field of view {fov_degrees:.3e} must be in (0, 180) degrees"
                    )));
                }
                let half = (fov_degrees * 0.5).to_radians();
                let dist = radius / half.sin();
                (
                    2.0 * half.tan() / side / self.zoom,
                    Some(sub(centre, scale(d, dist))),
                    dist + reach,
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
        let n = grid.dims;
        let mut sample_lo = [0.0f32; 3];
        let mut sample_hi: [f32; 3] = std::array::from_fn(|a| (n[a] - 1) as f32);
        if let Some(c) = self.crop {
            if !c.iter().all(|v| v.is_finite()) {
                return Err(RenderError::Camera("crop box must be finite".into()));
            }
            for a in 0..3 {
                let (c0, c1) = (c[2 * a], c[2 * a + 1]);
                if c0 > c1 {
                    return Err(RenderError::Camera(format!(
                        "crop box: {} {c0} is above {} {c1}",
                        ["x0", "y0", "z0"][a],
                        ["x1", "y1", "z1"][a]
                    )));
                }
                // Level-0 voxel coordinates to this grid's voxel coordinates.
                let to_grid = |v: f64| (v * spacing[a] - grid.origin[a]) / grid.spacing[a];
                sample_lo[a] = sample_lo[a].max(to_grid(c0) as f32);
                sample_hi[a] = sample_hi[a].min(to_grid(c1) as f32);
            }
        }
        Ok(View {
            dims: grid.dims,
            spacing: grid.spacing,
            origin: grid.origin,
            sample_lo,
            sample_hi,
            width: self.width,
            height: self.height,
            d,
            r,
            u,
            centre,
            radius: reach,
            delta,
            pixel,
            ortho_step: eye.is_none().then(|| {
                let step = voxel_step(d, delta, grid.spacing);
                (step, reciprocals(step))
            }),
            eye,
            k_max: k_max as u32,
        })
    }
}

/// `v` rotated by `angle` radians about the unit axis `k` (right-handed; Rodrigues).
fn rotate(v: V3, k: V3, angle: f64) -> V3 {
    let (s, c) = angle.sin_cos();
    add(
        add(scale(v, c), scale(cross(k, v), s)),
        scale(k, dot(k, v) * (1.0 - c)),
    )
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

    /// The voxel-space ray of pixel (px, py), with its range of samples inside the sample box.
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        let (o, dir) = self.world_ray(px, py);
        let Some((d, inv_d)) = self.ortho_step else {
            return self.voxel_ray(o, dir, self.delta, self.k_max);
        };
        // `voxel_ray` with the view's step: the same origin and step, bit for bit.
        let o = sub(o, self.origin);
        let ray = Ray {
            o: std::array::from_fn(|a| (o[a] / self.spacing[a]) as f32),
            d,
            k_begin: 0,
            k_end: 0,
        };
        ray.in_box(self.sample_lo, self.sample_hi, self.k_max, inv_d)
    }

    /// The ray from world origin `o` along unit `dir` with samples `delta` apart, k = 0..=k_max,
    /// in this view's grid, with its range of samples inside the sample box.
    pub fn voxel_ray(&self, o: V3, dir: V3, delta: f64, k_max: u32) -> Ray {
        let o = sub(o, self.origin);
        Ray::new_in(
            o,
            dir,
            delta,
            self.spacing,
            self.sample_lo,
            self.sample_hi,
            k_max,
        )
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A view's rays (orthographic: the step and reciprocals computed once per view) are the
    /// general path's (`voxel_ray` of the pixel's world ray) bit for bit, and each one's range
    /// is exactly the run of samples inside the view's sample box (every k tested).
    #[test]
    fn view_rays_are_the_general_rays_and_their_runs_are_exact() {
        let mut rng = brickcast_testkit::Rng::new(0x0dd_ba11);
        let mut rnd = move || rng.unit();
        for case in 0..300 {
            let dims = [
                2 + (rnd() * 30.0) as u64,
                2 + (rnd() * 30.0) as u64,
                2 + (rnd() * 30.0) as u64,
            ];
            let spacing = [0.4 + rnd(), 0.4 + rnd(), 0.4 + rnd()];
            let mut view = [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5];
            if case % 5 == 0 {
                view = [0.0, 0.0, 0.0];
                view[case % 3] = 1.0;
            }
            let crop = (case % 3 == 1).then(|| {
                let mut c = [0.0; 6];
                for a in 0..3 {
                    let n = dims[a] as f64;
                    c[2 * a] = rnd() * n * 0.4 - 1.0;
                    c[2 * a + 1] = n * (0.5 + rnd() * 0.6);
                }
                c
            });
            let camera = Camera {
                projection: if case % 4 == 3 {
                    Projection::Perspective { fov_degrees: 40.0 }
                } else {
                    Projection::Orthographic
                },
                view,
                up: [rnd() - 0.5, 1.0, rnd() - 0.5],
                width: 9,
                height: 7,
                step: [1.0, 0.5, 0.3 + rnd()][case % 3],
                zoom: 0.8 + rnd(),
                crop,
                ..Camera::default()
            };
            let Ok(v) = camera.view(dims, spacing) else {
                continue;
            };
            for py in 0..v.height {
                for px in 0..v.width {
                    let ray = v.ray(px, py);
                    let (o, dir) = v.world_ray(px, py);
                    assert_eq!(ray, v.voxel_ray(o, dir, v.delta, v.k_max), "case {case}");
                    let inside: Vec<u32> = (0..=v.k_max)
                        .filter(|&k| ray.inside_box(k, v.sample_lo, v.sample_hi))
                        .collect();
                    let (b, e) = match (inside.first(), inside.last()) {
                        (Some(&f), Some(&l)) => (f, l + 1),
                        _ => (0, 0),
                    };
                    assert_eq!((ray.k_begin, ray.k_end), (b, e), "case {case}: {ray:?}");
                    assert_eq!(inside.len() as u32, e - b, "case {case}: not contiguous");
                }
            }
        }
    }
}
