//! The screen footprint of a box of sample positions: the pixels whose rays can take a
//! sample inside it (conservatively), the only pixels a rank's partial image holds.

use brickcast_render::View;

use crate::rect::Rect;

/// Pixels of margin around the projected box.
const MARGIN: f64 = 2.0;

/// The pixels of `view` whose rays may take samples in the closed box `lo ≤ p ≤ hi` of the
/// view's grid voxel coordinates (already within the view's sample box). The box, one voxel
/// wider on each side, is projected onto the image plane through its eight corners (along the
/// view direction, or through the eye), with `MARGIN` (2) pixels more; a perspective box that
/// reaches the eye's plane covers the whole image. An empty box has an empty footprint.
pub fn footprint(view: &View, lo: [f32; 3], hi: [f32; 3]) -> Rect {
    if (0..3).any(|a| lo[a].partial_cmp(&hi[a]).is_none_or(|o| o.is_gt())) {
        return Rect::default();
    }
    let (w, h) = (view.width as f64, view.height as f64);
    let full = Rect::full(view.width, view.height);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (mut xs, mut ys) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for corner in 0..8 {
        let p: [f64; 3] = std::array::from_fn(|a| {
            let v = if corner & (1 << a) == 0 {
                lo[a] as f64 - 1.0
            } else {
                hi[a] as f64 + 1.0
            };
            view.origin[a] + v * view.spacing[a]
        });
        // Image-plane coordinates in pixels, pixel centres at integers.
        let (x, y) = match view.eye {
            None => {
                let q = [
                    p[0] - view.centre[0],
                    p[1] - view.centre[1],
                    p[2] - view.centre[2],
                ];
                (
                    dot(q, view.r) / view.pixel + w / 2.0 - 0.5,
                    h / 2.0 - 0.5 - dot(q, view.u) / view.pixel,
                )
            }
            Some(e) => {
                let q = [p[0] - e[0], p[1] - e[1], p[2] - e[2]];
                let z = dot(q, view.d);
                if z.partial_cmp(&(1e-9 * view.radius.max(1e-30)))
                    .is_none_or(|o| o.is_le())
                {
                    return full;
                }
                (
                    dot(q, view.r) / z / view.pixel + w / 2.0 - 0.5,
                    h / 2.0 - 0.5 - dot(q, view.u) / z / view.pixel,
                )
            }
        };
        if !(x.is_finite() && y.is_finite()) {
            return full;
        }
        xs = (xs.0.min(x), xs.1.max(x));
        ys = (ys.0.min(y), ys.1.max(y));
    }
    let clamp = |v: f64, n: f64| v.clamp(0.0, n) as u32;
    Rect {
        x0: clamp((xs.0 - MARGIN).floor(), w),
        y0: clamp((ys.0 - MARGIN).floor(), h),
        x1: clamp((xs.1 + MARGIN).ceil() + 1.0, w),
        y1: clamp((ys.1 + MARGIN).ceil() + 1.0, h),
    }
    .intersect(&full)
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_render::{Camera, Projection};

    /// Every pixel whose ray has a sample in the box lies in the footprint.
    fn check(camera: &Camera, dims: [u64; 3], lo: [f32; 3], hi: [f32; 3]) {
        let view = camera.view(dims, [1.0, 1.5, 0.8]).unwrap();
        let fp = footprint(&view, lo, hi);
        let mut hits = 0;
        for py in 0..view.height {
            for px in 0..view.width {
                let (o, d) = view.world_ray(px, py);
                let ray = brickcast_render::Ray::new_in(
                    o,
                    d,
                    view.delta,
                    view.spacing,
                    lo,
                    hi,
                    view.k_max,
                );
                if ray.sample_count() > 0 {
                    hits += 1;
                    assert!(
                        px >= fp.x0 && px < fp.x1 && py >= fp.y0 && py < fp.y1,
                        "pixel {px},{py} outside {fp:?}"
                    );
                }
            }
        }
        assert!(hits > 0, "the box is seen");
        assert!(
            fp.area() < (view.width * view.height) as usize,
            "{fp:?} is not the image"
        );
    }

    #[test]
    fn footprint_holds_every_ray_with_samples_in_the_box() {
        let mut cam = Camera {
            width: 48,
            height: 40,
            view: [1.0, 0.4, -0.7],
            ..Camera::default()
        };
        let dims = [40, 30, 50];
        check(&cam, dims, [0.0, 0.0, 0.0], [15.9, 29.0, 20.0]);
        check(&cam, dims, [16.0, 5.0, 20.0], [39.0, 12.0, 49.0]);
        cam.projection = Projection::Perspective { fov_degrees: 40.0 };
        check(&cam, dims, [0.0, 0.0, 0.0], [15.9, 29.0, 20.0]);
        check(&cam, dims, [16.0, 5.0, 20.0], [39.0, 12.0, 49.0]);
    }

    #[test]
    fn empty_box_has_no_footprint() {
        let view = Camera::default().view([8, 8, 8], [1.0; 3]).unwrap();
        assert!(footprint(&view, [3.0; 3], [2.0; 3]).is_empty());
    }
}
