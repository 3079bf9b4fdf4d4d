//! Synthetic volumes the golden tests share.

use brickcast_store::VoxelType;

use super::reference::Volume;

/// A smooth sphere "distance field": `v = clamp(mid + slope·(R − r), 0, max)` with r the world
/// distance from the box centre, so the iso-surfaces are spheres and the gradient is radial.
pub fn sphere(dims: [usize; 3], ty: VoxelType, spacing: [f64; 3]) -> Volume {
    let max = match ty {
        VoxelType::U8 => 255.0,
        VoxelType::U16 => 4000.0,
        VoxelType::I16 => 2000.0,
        VoxelType::F32 => 1.0,
    };
    let c: Vec<f64> = (0..3)
        .map(|a| (dims[a] - 1) as f64 * spacing[a] / 2.0)
        .collect();
    let radius = (0..3)
        .map(|a| (dims[a] - 1) as f64 * spacing[a])
        .fold(f64::INFINITY, f64::min)
        * 0.35;
    let slope = max / (radius * 0.8);
    Volume::from_fn(dims, ty, spacing, |[i, j, k]| {
        let p = [
            i as f64 * spacing[0],
            j as f64 * spacing[1],
            k as f64 * spacing[2],
        ];
        let r = (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>().sqrt();
        (max / 2.0 + slope * (radius - r)).clamp(0.0, max)
    })
}
