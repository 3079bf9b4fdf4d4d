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
    /// Rotation about z, degrees.
    phi: f64,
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
                    phi,
                })
                .collect(),
            seed,
            row: Vec::new(),
        }
    }

    /// Density in [0, 1] at normalised position `p` ∈ [-1,1]³.
    fn density(&self, p: [f64; 3], noise: f64) -> f64 {
        let mut v = 0.0;
        for e in &self.ellipsoids {
            let (s, c) = e.phi.to_radians().sin_cos();
            let dx = p[0] - e.centre[0];
            let dy = p[1] - e.centre[1];
            let dz = p[2] - e.centre[2];
            let x = c * dx + s * dy;
            let y = -s * dx + c * dy;
            let q = (x / e.radii[0]).powi(2) + (y / e.radii[1]).powi(2) + (dz / e.radii[2]).powi(2);
            if q <= 1.0 {
                v += e.value;
            }
        }
        if v <= 0.0 {
            return 0.0;
        }
        (v * (1.0 + 0.25 * (noise - 0.5))).clamp(0.0, 1.0)
    }
}

/// Smooth value noise in [0,1): trilinear interpolation of hashed lattice values, lattice
/// spacing 6 voxels.
fn value_noise(seed: u64, x: f64, y: f64, z: f64) -> f64 {
    const CELL: f64 = 6.0;
    let (x, y, z) = (x / CELL, y / CELL, z / CELL);
    let (ix, iy, iz) = (x.floor(), y.floor(), z.floor());
    let (fx, fy, fz) = (x - ix, y - iy, z - iz);
    let h = |a: f64, b: f64, c: f64| -> f64 {
        let mut k = seed
            ^ (a as i64 as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (b as i64 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (c as i64 as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        k ^= k >> 33;
        k = k.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        k ^= k >> 33;
        (k >> 11) as f64 / (1u64 << 53) as f64
    };
    let l = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let c00 = l(h(ix, iy, iz), h(ix + 1.0, iy, iz), fx);
    let c10 = l(h(ix, iy + 1.0, iz), h(ix + 1.0, iy + 1.0, iz), fx);
    let c01 = l(h(ix, iy, iz + 1.0), h(ix + 1.0, iy, iz + 1.0), fx);
    let c11 = l(
        h(ix, iy + 1.0, iz + 1.0),
        h(ix + 1.0, iy + 1.0, iz + 1.0),
        fx,
    );
    l(l(c00, c10, fy), l(c01, c11, fy), fz)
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
        self.row.resize(nx as usize, 0.0);
        for y in 0..ny {
            for x in 0..nx {
                // The phantom's y axis points up: flip it so row 0 of the image is the top.
                let p = [norm(x, nx), -norm(y, ny), norm(z, nz)];
                let n = value_noise(self.seed, x as f64, y as f64, z as f64);
                self.row[x as usize] = self.density(p, n);
            }
            let base = (y * nx) as usize * s;
            for (i, &d) in self.row.iter().enumerate() {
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
