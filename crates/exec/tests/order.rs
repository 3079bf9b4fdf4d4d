//! Prefetch orders: permutations, the visibility property of the front-to-back order (checked
//! exhaustively over every pixel's ray), and the first-touch property of the rays traversal.

use std::time::Instant;

use brickcast_exec::order::{
    first_touch, front_to_back, prefetch_order, rays_order, sparse_rays, PrefetchOrder,
};
use brickcast_render::{owner_index, Camera, Projection, Ray, View};
use brickcast_store::BrickGrid;
use brickcast_testkit::Rng;
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn view_of(
    dims: [u64; 3],
    spacing: [f64; 3],
    dir: [f64; 3],
    fov: Option<f64>,
    w: u32,
    h: u32,
) -> View {
    Camera {
        projection: match fov {
            None => Projection::Orthographic,
            Some(f) => Projection::Perspective { fov_degrees: f },
        },
        view: dir,
        width: w,
        height: h,
        ..Camera::default()
    }
    .view(dims, spacing)
    .unwrap()
}

/// The bricks a ray's samples visit, consecutive repeats collapsed.
fn visits(grid: &BrickGrid, ray: &Ray) -> Vec<u64> {
    let mut out: Vec<u64> = Vec::new();
    for k in ray.k_begin..ray.k_end {
        let p = ray.fixed(k);
        let b = owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8]);
        if out.last() != Some(&b) {
            out.push(b);
        }
    }
    out
}

fn positions(grid: &BrickGrid, order: &[u64]) -> Vec<usize> {
    let n = grid.brick_count() as usize;
    assert_eq!(order.len(), n, "not every brick is in the order");
    let mut pos = vec![usize::MAX; n];
    for (i, &b) in order.iter().enumerate() {
        assert!((b as usize) < n, "brick {b} out of range");
        assert_eq!(pos[b as usize], usize::MAX, "brick {b} twice");
        pos[b as usize] = i;
    }
    pos
}

/// Checks the visibility property for every pixel's ray; returns the number of rays that
/// visit at least two bricks (to make sure the check is not vacuous).
fn check_visibility(grid: &BrickGrid, view: &View, order: &[u64]) -> Result<usize, String> {
    let pos = positions(grid, order);
    let mut multi = 0;
    for py in 0..view.height {
        for px in 0..view.width {
            let ray = view.ray(px, py);
            let v = visits(grid, &ray);
            if v.len() > 1 {
                multi += 1;
            }
            for w in v.windows(2) {
                if pos[w[0] as usize] >= pos[w[1] as usize] {
                    return Err(format!(
                        "pixel ({px},{py}): brick {:?} (position {}) then {:?} (position {}); \
                         visits {:?}",
                        grid.coord(w[0]),
                        pos[w[0] as usize],
                        grid.coord(w[1]),
                        pos[w[1] as usize],
                        v.iter().map(|&b| grid.coord(b)).collect::<Vec<_>>()
                    ));
                }
            }
        }
    }
    Ok(multi)
}

/// First touch by brute force: for each brick, the smallest (step, ray rank) at which a sample
/// of a ray falls in it; the bricks touched, sorted by that.
fn brute_first_touch(grid: &BrickGrid, rays: &[Ray]) -> Vec<(u64, u32, usize)> {
    let mut best = vec![(u32::MAX, usize::MAX); grid.brick_count() as usize];
    for (i, ray) in rays.iter().enumerate() {
        for k in ray.k_begin..ray.k_end {
            let p = ray.fixed(k);
            let b = owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8]) as usize;
            if (k, i) < best[b] {
                best[b] = (k, i);
            }
        }
    }
    let mut out: Vec<(u64, u32, usize)> = best
        .iter()
        .enumerate()
        .filter(|(_, &(k, _))| k != u32::MAX)
        .map(|(b, &(k, i))| (b as u64, k, i))
        .collect();
    out.sort_by_key(|&(b, k, i)| (k, i, b));
    out
}

/// Checks `first_touch` on the view's sparse rays against the brute force, and that the rays
/// order is that, followed by the rest in front-to-back order; returns how many bricks the
/// sparse rays touch.
fn check_rays(grid: &BrickGrid, view: &View) -> Result<usize, String> {
    let sparse = sparse_rays(grid, view);
    let touched = first_touch(grid, &sparse.rays);
    let brute = brute_first_touch(grid, &sparse.rays);
    let expect: Vec<u64> = brute.iter().map(|&(b, _, _)| b).collect();
    if touched != expect {
        let at = touched
            .iter()
            .zip(&expect)
            .position(|(a, b)| a != b)
            .unwrap_or(touched.len().min(expect.len()));
        return Err(format!(
            "first touch differs at {at} (lengths {} vs {}): got {:?}, expected {:?}",
            touched.len(),
            expect.len(),
            touched.get(at),
            brute.get(at)
        ));
    }
    let order = rays_order(grid, view);
    positions(grid, &order);
    if order[..touched.len()] != touched[..] {
        return Err("rays order does not start with the first-touch traversal".into());
    }
    let f2b = positions(grid, &front_to_back(grid, view));
    let rest = &order[touched.len()..];
    if rest
        .windows(2)
        .any(|w| f2b[w[0] as usize] > f2b[w[1] as usize])
    {
        return Err("the bricks no sparse ray reaches are not in front-to-back order".into());
    }
    Ok(touched.len())
}

/// A random view direction (not too short).
fn random_dir(rng: &mut Rng) -> [f64; 3] {
    loop {
        let v = [
            2.0 * rng.unit() - 1.0,
            2.0 * rng.unit() - 1.0,
            2.0 * rng.unit() - 1.0,
        ];
        if v.iter().map(|x| x * x).sum::<f64>() > 0.01 {
            return v;
        }
    }
}

fn views() -> Vec<[f64; 3]> {
    let mut v = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [1.0, 1.0, 1.0],
        [-1.0, -1.0, -1.0],
        [1.0, -1.0, 1.0],
        [-1.0, 0.3, -0.8],
        [1.0, 0.3, -0.8],
        [0.0, 1.0, 1.0],
        [1e-4, 0.0, 1.0],
    ];
    let mut rng = Rng::new(7);
    for _ in 0..8 {
        v.push(random_dir(&mut rng));
    }
    v
}

const PROJECTIONS: [Option<f64>; 6] = [
    None,
    Some(10.0),
    Some(30.0),
    Some(60.0),
    Some(90.0),
    Some(120.0),
];

/// Dims, spacing, K, width, height.
type Volume = ([u64; 3], [f64; 3], u32, u32, u32);

/// Volume and image combinations, cycled through.
fn volumes() -> Vec<Volume> {
    vec![
        ([37, 29, 45], [1.0, 1.0, 1.0], 8, 40, 32),
        ([32, 32, 32], [1.0, 1.0, 1.0], 4, 24, 24),
        ([17, 40, 9], [0.7, 1.3, 2.1], 4, 48, 40),
        ([50, 21, 33], [2.0, 0.5, 1.0], 16, 64, 48),
        ([25, 25, 25], [1.0, 1.0, 3.0], 5, 32, 64),
        ([65, 33, 17], [1.0, 1.0, 1.0], 16, 36, 30),
        ([9, 13, 11], [1.0, 2.0, 1.0], 4, 28, 28),
    ]
}

// ---------------------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------------------

#[test]
fn names() {
    assert_eq!("rays".parse::<PrefetchOrder>(), Ok(PrefetchOrder::Rays));
    assert_eq!(
        "front-to-back".parse::<PrefetchOrder>(),
        Ok(PrefetchOrder::FrontToBack)
    );
    assert_eq!(PrefetchOrder::Rays.name(), "rays");
    assert_eq!(PrefetchOrder::FrontToBack.name(), "front-to-back");
    assert!("ray".parse::<PrefetchOrder>().is_err());
}

// ---------------------------------------------------------------------------------------------
// Front to back: visibility
// ---------------------------------------------------------------------------------------------

#[test]
fn front_to_back_is_a_visibility_order_for_many_views() {
    let vols = volumes();
    let mut cases = 0;
    let mut multi = 0;
    for (vi, dir) in views().into_iter().enumerate() {
        for (pi, fov) in PROJECTIONS.into_iter().enumerate() {
            // Two volumes per view and projection, cycling through the list.
            for j in 0..2 {
                let (dims, spacing, k, w, h) = vols[(vi * 3 + pi * 2 + j) % vols.len()];
                let grid = BrickGrid::new(dims, k, 1).unwrap();
                let view = view_of(dims, spacing, dir, fov, w, h);
                let order = prefetch_order(PrefetchOrder::FrontToBack, &grid, &view);
                match check_visibility(&grid, &view, &order) {
                    Ok(m) => multi += m,
                    Err(e) => panic!("view {dir:?} fov {fov:?} dims {dims:?} K {k}: {e}"),
                }
                cases += 1;
            }
        }
    }
    assert!(multi > cases * 10, "too few rays cross bricks ({multi})");
}

#[test]
fn front_to_back_with_the_eye_on_and_near_brick_boundaries_and_inside() {
    // Views built by hand: the eye anywhere (inside the volume, on a brick boundary, within
    // rounding of one), rays fanning out over a wide field. The proof does not need the eye
    // to be where `Camera` puts it, and rays that start inside the eye's slab are the ones
    // that exercise its per-axis argument.
    let dims = [40u64, 33, 29];
    let k = 8u32;
    let grid = BrickGrid::new(dims, k, 1).unwrap();
    let (mut views, mut multi) = (0, 0);
    for spacing in [[1.0, 1.0, 1.0], [0.75, 1.5, 1.25]] {
        let kf = k as f64;
        let at = |v: [f64; 3]| [v[0] * spacing[0], v[1] * spacing[1], v[2] * spacing[2]];
        let eyes: Vec<[f64; 3]> = vec![
            at([2.0 * kf, 2.0 * kf, 2.0 * kf]),
            at([2.0 * kf - 1e-9, 2.0 * kf + 1e-9, 1.0 * kf - 1e-7]),
            at([
                2.0 * kf - 1.0 / 1024.0,
                3.0 * kf + 1.0 / 1024.0,
                2.0 * kf - 1.0 / 512.0,
            ]),
            at([2.0 * kf + 1.0 / 512.0, 1.0 * kf - 1.0 / 768.0, 1.5 * kf]),
            at([4.5 * kf, 0.0, 3.0 * kf]),
            at([-1e-9, 4.0 * kf - 1e-9, -0.3]),
            at([-10.0, 17.3, 50.0]),
            at([60.0, -kf, 2.0 * kf + 1e-10]),
        ];
        for (ei, eye) in eyes.into_iter().enumerate() {
            for dir in [
                [1.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, -1.0],
                [1.0, 1.0, 1.0],
                [-0.3, 0.9, -0.2],
            ] {
                let mut view = view_of(dims, spacing, dir, Some(150.0), 48, 40);
                let dist = ((0..3).map(|a| (eye[a] - view.centre[a]).powi(2)))
                    .sum::<f64>()
                    .sqrt();
                view.eye = Some(eye);
                view.k_max = ((dist + view.radius) / view.delta).ceil() as u32 + 1;
                let order = front_to_back(&grid, &view);
                match check_visibility(&grid, &view, &order) {
                    Ok(m) => multi += m,
                    Err(e) => panic!("eye #{ei} {eye:?} dir {dir:?} spacing {spacing:?}: {e}"),
                }
                views += 1;
            }
        }
    }
    // Rays from an eye inside the volume fan out over many bricks: the check is not vacuous.
    assert!(
        multi > views * 100,
        "too few rays cross bricks ({multi} in {views} views)"
    );
}

/// Why the eye brick is computed with the kernel's rounding: with the eye 1e-9 voxel below a
/// brick boundary, `floor(e / (K·s))` names the lower brick, while the samples next to the eye
/// round into the upper one; keying on that naive slab breaks the visibility property, the
/// order of `front_to_back` does not.
#[test]
fn the_naive_eye_slab_is_not_enough() {
    let dims = [40u64, 33, 29];
    let k = 8u32;
    let grid = BrickGrid::new(dims, k, 1).unwrap();
    let eye = [2.0 * k as f64 - 1e-9, 20.0, 12.0];
    let mut view = view_of(dims, [1.0; 3], [-1.0, 0.0, 0.0], Some(150.0), 48, 40);
    view.eye = Some(eye);
    view.k_max = 200;
    assert!(check_visibility(&grid, &view, &front_to_back(&grid, &view)).is_ok());
    // The same key with the eye's brick from the exact world position.
    let kf = k as f64;
    let mut keyed: Vec<(f64, u64, u64)> = (0..grid.brick_count())
        .map(|i| {
            let c = grid.coord(i);
            let (mut d2, mut sum) = (0.0, 0);
            for a in 0..3 {
                let x = eye[a] / (kf * view.spacing[a]);
                let e = x.floor() as i64;
                let u = x - e as f64;
                let b = c[a] as i64;
                let g = if b > e {
                    (b - e) as f64 - u
                } else if b < e {
                    (e - b - 1) as f64 + u
                } else {
                    0.0
                } * kf
                    * view.spacing[a];
                d2 += g * g;
                sum += (b - e).unsigned_abs();
            }
            (d2, sum, i)
        })
        .collect();
    keyed.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
    let naive: Vec<u64> = keyed.into_iter().map(|t| t.2).collect();
    assert!(check_visibility(&grid, &view, &naive).is_err());
}

// ---------------------------------------------------------------------------------------------
// Permutations and the rays traversal
// ---------------------------------------------------------------------------------------------

#[test]
fn every_order_is_a_permutation() {
    let vols = volumes();
    for (vi, dir) in views().into_iter().enumerate() {
        for (pi, fov) in PROJECTIONS.into_iter().enumerate() {
            let (dims, spacing, k, w, h) = vols[(vi + pi) % vols.len()];
            let grid = BrickGrid::new(dims, k, 1).unwrap();
            let view = view_of(dims, spacing, dir, fov, w, h);
            for o in [PrefetchOrder::Rays, PrefetchOrder::FrontToBack] {
                positions(&grid, &prefetch_order(o, &grid, &view));
            }
        }
    }
    // A single brick, a single voxel, a sliver.
    for dims in [[1u64, 1, 1], [4, 4, 4], [1, 30, 1], [100, 1, 3]] {
        let grid = BrickGrid::new(dims, 4, 1).unwrap();
        for fov in [None, Some(60.0)] {
            let view = view_of(dims, [1.0; 3], [1.0, 0.5, 0.2], fov, 16, 16);
            for o in [PrefetchOrder::Rays, PrefetchOrder::FrontToBack] {
                positions(&grid, &prefetch_order(o, &grid, &view));
            }
            check_visibility(&grid, &view, &front_to_back(&grid, &view)).unwrap();
        }
    }
}

#[test]
fn rays_order_is_the_first_touch_of_its_sparse_rays() {
    let vols = volumes();
    for (vi, dir) in views().into_iter().enumerate() {
        for (pi, fov) in PROJECTIONS.into_iter().enumerate() {
            let (dims, spacing, k, w, h) = vols[(vi * 2 + pi) % vols.len()];
            let grid = BrickGrid::new(dims, k, 1).unwrap();
            let view = view_of(dims, spacing, dir, fov, w, h);
            match check_rays(&grid, &view) {
                Ok(touched) => {
                    // The sparse rays must touch several bricks for the order to say anything.
                    assert!(
                        touched > 1,
                        "view {dir:?} fov {fov:?} dims {dims:?} K {k}: sparse rays touch \
                         {touched} brick(s)"
                    );
                }
                Err(e) => panic!("view {dir:?} fov {fov:?} dims {dims:?} K {k}: {e}"),
            }
        }
    }
}

#[test]
fn sparse_rays_are_the_views_rays_at_their_positions() {
    // B < 2 pixels: the sparse rays sit exactly at the pixel centres and are the image's rays
    // (the view is made with step 1, so the sample distance is the same too).
    let dims = [100u64, 100, 100];
    let grid = BrickGrid::new(dims, 4, 1).unwrap();
    for fov in [None, Some(40.0)] {
        for dir in [[0.0, 0.0, 1.0], [1.0, 0.3, -0.8]] {
            let view = view_of(dims, [1.0; 3], dir, fov, 64, 48);
            let sparse = sparse_rays(&grid, &view);
            assert!(sparse.brick_pixels < 2.0, "{}", sparse.brick_pixels);
            assert_eq!(sparse.spacing, 1.0);
            assert_eq!((sparse.columns, sparse.rows), (64, 48));
            assert_eq!(sparse.rays.len(), 64 * 48);
            for (p, s) in sparse.positions.iter().zip(&sparse.rays) {
                let (px, py) = ((p[0] - 0.5) as u32, (p[1] - 0.5) as u32);
                assert_eq!([px as f64 + 0.5, py as f64 + 0.5], *p);
                let r = view.ray(px, py);
                assert_eq!((r.o, r.d, r.k_begin), (s.o, s.d, s.k_begin));
                // The sparse rays may run on for a sample past the view's ray length.
                assert!(s.k_end == r.k_end || (r.k_end == view.k_max + 1 && s.k_end >= r.k_end));
            }
        }
    }
    // Larger bricks: at most B/2 pixels apart, half a spacing from the edges, and no more
    // than 4·W·H/B² rays.
    let dims = [64u64, 40, 50];
    for k in [4u32, 8, 16] {
        let grid = BrickGrid::new(dims, k, 1).unwrap();
        for fov in [None, Some(20.0), Some(100.0)] {
            let view = view_of(dims, [1.0, 0.8, 1.2], [1.0, 1.0, 1.0], fov, 128, 96);
            let s = sparse_rays(&grid, &view);
            let (cw, ch) = (128.0 / s.columns as f64, 96.0 / s.rows as f64);
            assert!(cw <= s.spacing && ch <= s.spacing);
            assert!(s.spacing == 1.0 || s.spacing <= s.brick_pixels / 2.0 + 1e-9);
            // ⌈W/S⌉·⌈H/S⌉ rays with S = max(1, B/2).
            assert_eq!(s.rays.len(), (s.columns * s.rows) as usize);
            assert_eq!(s.columns as f64, (128.0 / s.spacing).ceil());
            assert_eq!(s.rows as f64, (96.0 / s.spacing).ceil());
            let bound = (2.0 * 128.0 / s.brick_pixels + 1.0) * (2.0 * 96.0 / s.brick_pixels + 1.0);
            assert!(s.spacing == 1.0 || s.rays.len() as f64 <= bound);
            for p in &s.positions {
                assert!(p[0] >= cw / 2.0 - 1e-9 && p[0] <= 128.0 - cw / 2.0 + 1e-9);
                assert!(p[1] >= ch / 2.0 - 1e-9 && p[1] <= 96.0 - ch / 2.0 + 1e-9);
            }
            // Nearest the centre first.
            let d = |p: &[f64; 2]| (p[0] - 64.0).powi(2) + (p[1] - 48.0).powi(2);
            assert!(s.positions.windows(2).all(|w| d(&w[0]) <= d(&w[1])));
        }
    }
}

#[test]
fn rays_order_starts_at_the_front_near_the_image_centre() {
    // A cube, so that the nearest corner of the diagonal views is at the image centre too.
    let dims = [44u64, 44, 44];
    for k in [4u32, 8] {
        let grid = BrickGrid::new(dims, k, 1).unwrap();
        for fov in [None, Some(30.0), Some(90.0)] {
            for dir in [
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0, 0.0, 0.0],
                [0.0, -1.0, 0.0],
                [1.0, 1.0, 1.0],
                [-1.0, 1.0, -1.0],
            ] {
                let (w, h) = (64u32, 64u32);
                let view = view_of(dims, [1.0; 3], dir, fov, w, h);
                let order = rays_order(&grid, &view);
                let b = sparse_rays(&grid, &view).brick_pixels.max(2.0);
                let mut found = false;
                for py in 0..h {
                    for px in 0..w {
                        let (x, y) = (
                            px as f64 + 0.5 - w as f64 / 2.0,
                            py as f64 + 0.5 - h as f64 / 2.0,
                        );
                        if x * x + y * y > b * b {
                            continue;
                        }
                        let v = visits(&grid, &view.ray(px, py));
                        if v.first() == Some(&order[0]) {
                            found = true;
                        }
                    }
                }
                assert!(
                    found,
                    "K {k} fov {fov:?} dir {dir:?}: first brick {:?} is not where a ray near \
                     the centre enters",
                    grid.coord(order[0])
                );
            }
        }
    }
}

#[test]
fn sparse_rays_cover_every_brick_orthographic() {
    // Rays at most half a brick apart reach every full brick (paper §3.2): with dims a
    // multiple of K, a square image (the whole bounding sphere is in view) and K ≥ 8, nothing
    // is left for the front-to-back remainder.
    for (dims, spacing, k) in [
        ([64u64, 64, 64], [1.0, 1.0, 1.0], 8u32),
        ([48, 32, 64], [1.0, 1.5, 0.8], 8),
        ([64, 64, 32], [1.0, 1.0, 1.0], 16),
    ] {
        let grid = BrickGrid::new(dims, k, 1).unwrap();
        for dir in views() {
            let view = view_of(dims, spacing, dir, None, 40, 40);
            let s = sparse_rays(&grid, &view);
            let touched = first_touch(&grid, &s.rays);
            assert_eq!(
                touched.len() as u64,
                grid.brick_count(),
                "dims {dims:?} K {k} dir {dir:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Random cases
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct Case {
    dims: [u64; 3],
    spacing: [f64; 3],
    k: u32,
    dir: [f64; 3],
    up: [f64; 3],
    fov: Option<f64>,
    w: u32,
    h: u32,
}

fn case() -> impl Strategy<Value = Case> {
    (
        [1u64..60, 1u64..60, 1u64..60],
        [0.3f64..3.0, 0.3f64..3.0, 0.3f64..3.0],
        4u32..=16,
        [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0],
        [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0],
        prop_oneof![Just(None), (10.0f64..120.0).prop_map(Some)],
        8u32..48,
        8u32..48,
    )
        .prop_filter("non-zero vectors", |c| {
            c.3.iter().map(|x| x * x).sum::<f64>() > 1e-3
                && c.4.iter().map(|x| x * x).sum::<f64>() > 1e-3
        })
        .prop_map(|(dims, spacing, k, dir, up, fov, w, h)| Case {
            dims,
            spacing,
            k,
            dir,
            up,
            fov,
            w,
            h,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_cases(c in case()) {
        let grid = BrickGrid::new(c.dims, c.k, 1).unwrap();
        let view = Camera {
            projection: match c.fov {
                None => Projection::Orthographic,
                Some(f) => Projection::Perspective { fov_degrees: f },
            },
            view: c.dir,
            up: c.up,
            width: c.w,
            height: c.h,
            ..Camera::default()
        }
        .view(c.dims, c.spacing)
        .unwrap();
        let f2b = prefetch_order(PrefetchOrder::FrontToBack, &grid, &view);
        prop_assert!(check_visibility(&grid, &view, &f2b).is_ok(), "{:?}", check_visibility(&grid, &view, &f2b));
        let r = check_rays(&grid, &view);
        prop_assert!(r.is_ok(), "{:?}", r);
    }
}

// ---------------------------------------------------------------------------------------------
// Timing
// ---------------------------------------------------------------------------------------------

/// CPU time of the calling thread (from /proc/thread-self/schedstat, in ns), if available:
/// the shared test machine is often oversubscribed, so wall times alone mislead.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Runs `f` `runs` times, returning its last result and the smallest wall and thread-CPU
/// milliseconds (CPU NaN if unknown; it may be counted in scheduler ticks).
fn timed<T>(runs: usize, mut f: impl FnMut() -> T) -> (T, f64, f64) {
    let (mut best_wall, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
    let mut out = None;
    for _ in 0..runs {
        let c0 = thread_cpu_ns();
        let t = Instant::now();
        out = Some(f());
        best_wall = best_wall.min(t.elapsed().as_secs_f64() * 1e3);
        best_cpu = match (c0, thread_cpu_ns()) {
            (Some(a), Some(b)) => best_cpu.min((b - a) as f64 / 1e6),
            _ => f64::NAN,
        };
    }
    (out.unwrap(), best_wall, best_cpu)
}

/// 2048³ voxels in bricks of 32³: 262144 bricks. Prints, does not assert, the times (the
/// best of a few runs, wall and CPU of this thread). A timing loop, not a test: out of
/// `cargo test`, run it with `cargo test -p brickcast-exec --test order -- --ignored
/// --nocapture timing_2048_cubed`.
#[test]
#[ignore = "a timing loop (seconds of CPU): run with -- --ignored"]
fn timing_2048_cubed() {
    const RUNS: usize = 3;
    let dims = [2048u64; 3];
    let grid = BrickGrid::new(dims, 32, 1).unwrap();
    assert_eq!(grid.brick_count(), 262144);
    for fov in [None, Some(30.0), Some(90.0)] {
        for dir in [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 0.3, -0.8]] {
            let view = view_of(dims, [1.0; 3], dir, fov, 512, 512);
            let (f2b, f2b_wall, f2b_cpu) = timed(RUNS, || front_to_back(&grid, &view));
            let (rays, rays_wall, rays_cpu) = timed(RUNS, || rays_order(&grid, &view));
            let (sparse, sparse_wall, sparse_cpu) = timed(RUNS, || sparse_rays(&grid, &view));
            let (touched, touch_wall, touch_cpu) =
                timed(RUNS, || first_touch(&grid, &sparse.rays).len());
            assert_eq!(f2b.len(), 262144);
            assert_eq!(rays.len(), 262144);
            println!(
                "2048³ K=32 512² fov {fov:?} view {dir:?}: front-to-back {f2b_wall:.1} ms \
                 (cpu {f2b_cpu:.1}); rays {rays_wall:.1} ms (cpu {rays_cpu:.1}; {} sparse rays, \
                 B = {:.2} px, {touched} bricks touched; making them {sparse_wall:.1} ms (cpu \
                 {sparse_cpu:.1}), first touch {touch_wall:.1} ms (cpu {touch_cpu:.1}))",
                sparse.rays.len(),
                sparse.brick_pixels,
            );
        }
    }
}
