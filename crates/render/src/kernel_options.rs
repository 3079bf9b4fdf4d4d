//! How rays are marched: which kernel, and whether empty cells are leapt. Neither changes a
//! bit of the image; both change its speed.

use brickcast_store::VoxelType;

use crate::classifier::Classifier;
use crate::simd::Simd;

/// Which kernel marches rays and whether it leaps over the empty cells of resident bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelOptions {
    /// The packet kernel to use where one applies (resolved against this CPU).
    pub simd: Simd,
    /// Leap over the empty 8³ cells of resident bricks ([`crate::advance_all`]; exact).
    pub skip_cells: bool,
}

impl Default for KernelOptions {
    fn default() -> Self {
        KernelOptions {
            simd: Simd::Auto,
            skip_cells: true,
        }
    }
}

impl KernelOptions {
    /// The kernel that marches rays of a volume of type `ty` classified by `c`: the packet
    /// kernel of [`KernelOptions::simd`] resolved against this CPU, or scalar for gradient
    /// shading and `f32` volumes, which only the scalar kernel implements.
    pub fn kernel(&self, c: &Classifier, ty: VoxelType) -> Simd {
        if ty == VoxelType::F32 {
            Simd::Scalar
        } else {
            self.packet_kernel(c)
        }
    }

    /// The packet kernel for integer voxels, or `Scalar` when none runs (no SIMD on this CPU,
    /// or gradient shading).
    pub(crate) fn packet_kernel(&self, c: &Classifier) -> Simd {
        if c.shading.is_some() || c.iso() {
            Simd::Scalar
        } else {
            self.simd.resolve()
        }
    }
}
