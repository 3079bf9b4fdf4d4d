//! Procedural volumes that look like real data: a noise-perturbed 3D Shepp–Logan head phantom,
//! generated slice by slice (so arbitrarily large volumes stream into a store).

use crate::error::InputError;
use crate::source::{VolumeMeta, VolumeSource};
use crate::voxel::VoxelType;

/// One ellipsoid of the phantom, in the unit cube [-1,1]³.
struct Ellipsoid {
    value: f64,
    radii: [f64; 3],
    centre: [f64; 3],
    /// Rotation about z: cosine and sine.
    cos: f64,
    sin: f64,
}

impl Ellipsoid {
    /// The interval of normalised x where the row at normalised (y, z) lies inside.
    fn row_interval(&self, y: f64, z: f64) -> Option<(f64, f64)> {
        // With dx = x − cx, dy = y − cy: x' = c·dx + s·dy, y' = −s·dx + c·dy, and the row is
        // inside where (x'/a)² + (y'/b)² + (dz/r)² ≤ 1, a quadratic A·dx² + B·dx + C ≤ 0.
        let (c, s) = (self.cos, self.sin);
        let (a2, b2) = (self.radii[0].powi(2), self.radii[1].powi(2));
        let dy = y - self.centre[1];
        let dz = z - self.centre[2];
        let qa = c * c / a2 + s * s / b2;
        let qb = 2.0 * c * s * dy * (1.0 / a2 - 1.0 / b2);
        let qc = dy * dy * (s * s / a2 + c * c / b2) + (dz / self.radii[2]).powi(2) - 1.0;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let r = disc.sqrt();
        Some((
            self.centre[0] + (-qb - r) / (2.0 * qa),
            self.centre[0] + (-qb + r) / (2.0 * qa),
        ))
    }
}

/// Kak & Slaney's 3D Shepp–Logan head, with the "modified" (higher-contrast) intensities.
const ELLIPSOIDS: [(f64, [f64; 3], [f64; 3], f64); 10] = [
    (1.0, [0.69, 0.92, 0.81], [0.0, 0.0, 0.0], 0.0),
    (-0.8, [0.6624, 0.874, 0.78], [0.0, -0.0184, 0.0], 0.0),
    (-0.2, [0.11, 0.31, 0.22], [0.22, 0.0, 0.0], -18.0),
    (-0.2, [0.16, 0.41, 0.28], [-0.22, 0.0, 0.0], 18.0),
    (0.1, [0.21, 0.25, 0.41], [0.0, 0.35, -0.15], 0.0),
    (0.1, [0.046, 0.046, 0.05], [0.0, 0.1, 0.25], 0.0),
    (0.1, [0.046, 0.046, 0.05], [0.0, -0.1, 0.25], 0.0),
    (0.1, [0.046, 0.023, 0.05], [-0.08, -0.605, 0.0], 0.0),
    (0.1, [0.023, 0.023, 0.02], [0.0, -0.606, 0.0], 0.0),
    (0.1, [0.023, 0.046, 0.02], [0.06, -0.605, 0.0], 0.0),
];

/// A Shepp–Logan head phantom with value noise, as a slice stream.
pub struct Phantom {
    meta: VolumeMeta,
    next_z: u64,
    ellipsoids: Vec<Ellipsoid>,
    seed: u64,
    row: Vec<f64>,
    noise: Vec<f64>,
    line: Vec<f64>,
}

impl Phantom {
    /// A phantom of `dims` voxels of `ty` (u8: 0..255, u16: 0..4095, i16: −1024..3071 like CT,
    /// f32: 0..1).
    pub fn new(dims: [u64; 3], ty: VoxelType, seed: u64) -> Phantom {
        Phantom {
            meta: VolumeMeta {
                dims,
                voxel_type: ty,
                spacing: [1.0; 3],
                origin: [0.0; 3],
            },
            next_z: 0,
            ellipsoids: ELLIPSOIDS
                .iter()
                .map(|&(value, radii, centre, phi)| Ellipsoid {
                    value,
                    radii,
                    centre,
                    cos: phi.to_radians().cos(),
                    sin: phi.to_radians().sin(),
                })
                .collect(),
            seed,
            row: Vec::new(),
            noise: Vec::new(),
            line: Vec::new(),
        }
    }
}

/// Lattice spacing of the value noise, in voxels.
const NOISE_CELL: u64 = 6;

/// A hashed lattice value in [0,1).
fn lattice(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let mut k = seed
        ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ c.wrapping_mul(0x1656_67B1_9E37_79F9);
    k ^= k >> 33;
    k = k.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    k ^= k >> 33;
    (k >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise along one row (y, z): trilinear interpolation of lattice values, computed
/// as one line of lattice values (bilinear in y, z) interpolated along x.
fn noise_row(seed: u64, y: u64, z: u64, out: &mut [f64], line: &mut Vec<f64>) {
    let (iy, iz) = (y / NOISE_CELL, z / NOISE_CELL);
    let fy = (y % NOISE_CELL) as f64 / NOISE_CELL as f64;
    let fz = (z % NOISE_CELL) as f64 / NOISE_CELL as f64;
    let cells = out.len() as u64 / NOISE_CELL + 2;
    line.clear();
    line.extend((0..cells).map(|ix| {
        let l = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let v0 = l(lattice(seed, ix, iy, iz), lattice(seed, ix, iy + 1, iz), fy);
        let v1 = l(
            lattice(seed, ix, iy, iz + 1),
            lattice(seed, ix, iy + 1, iz + 1),
            fy,
        );
        l(v0, v1, fz)
    }));
    for (x, o) in out.iter_mut().enumerate() {
        let x = x as u64;
        let (ix, fx) = (
            (x / NOISE_CELL) as usize,
            (x % NOISE_CELL) as f64 / NOISE_CELL as f64,
        );
        *o = line[ix] + (line[ix + 1] - line[ix]) * fx;
    }
}

impl VolumeSource for Phantom {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let [nx, ny, nz] = self.meta.dims;
        let z = self.next_z;
        self.next_z += 1;
        let norm = |i: u64, n: u64| {
            if n <= 1 {
                0.0
            } else {
                2.0 * i as f64 / (n - 1) as f64 - 1.0
            }
        };
        let ty = self.meta.voxel_type;
        let s = ty.size();
        let nxu = nx as usize;
        self.row.resize(nxu, 0.0);
        self.noise.resize(nxu, 0.0);
        let zn = norm(z, nz);
        let x_of = |t: f64| (t + 1.0) * (nx.max(2) - 1) as f64 / 2.0;
        for y in 0..ny {
            // The phantom's y axis points up: flip it so row 0 of the image is the top.
            let yn = -norm(y, ny);
            self.row.iter_mut().for_each(|v| *v = 0.0);
            let mut any = false;
            for e in &self.ellipsoids {
                if let Some((lo, hi)) = e.row_interval(yn, zn) {
                    let a = x_of(lo).ceil().max(0.0);
                    let b = x_of(hi).floor().min((nx - 1) as f64);
                    if a <= b {
                        any = true;
                        for v in &mut self.row[a as usize..=b as usize] {
                            *v += e.value;
                        }
                    }
                }
            }
            if any {
                noise_row(self.seed, y, z, &mut self.noise, &mut self.line);
            }
            let base = (y * nx) as usize * s;
            for (i, &v) in self.row.iter().enumerate() {
                let d = if v <= 1e-9 {
                    0.0
                } else {
                    (v * (1.0 + 0.25 * (self.noise[i] - 0.5))).clamp(0.0, 1.0)
                };
                let o = base + i * s;
                match ty {
                    VoxelType::U8 => buf[o] = (d * 255.0).round() as u8,
                    VoxelType::U16 => {
                        buf[o..o + 2].copy_from_slice(&((d * 4095.0).round() as u16).to_le_bytes())
                    }
                    VoxelType::I16 => buf[o..o + 2]
                        .copy_from_slice(&((d * 4095.0).round() as i16 - 1024).to_le_bytes()),
                    VoxelType::F32 => buf[o..o + 4].copy_from_slice(&(d as f32).to_le_bytes()),
                }
            }
        }
        Ok(())
    }
}
