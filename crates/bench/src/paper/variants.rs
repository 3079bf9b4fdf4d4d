//! Table 1: the kernel ablation — the scalar kernel against the paper's variants of it and
//! against the SIMD packet kernel, memory-resident.

use std::time::Instant;

use brickcast_exec::{load_all, thread_pool, ExecError, RenderOptions};
use brickcast_render::{
    render_resident, render_resident_variant, Camera, KernelOptions, KernelVariant, Simd,
};
use brickcast_store::{MemStorage, Store};

use crate::{BenchError, Summary};

/// One case of the Table 1 kernel ablation, against the default kernel of the same run.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct VariantCase {
    /// `default`, `float interpolation`, `generic addressing` or `ray-at-a-time (rows)`.
    pub name: String,
    pub seconds: Summary,
    /// Per run: this case's time over the default kernel's time in the same run.
    pub over_default: Summary,
}

/// One volume and view of the Table 1 ablation.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct VariantRow {
    pub volume: String,
    pub dims: [u64; 3],
    pub voxel_type: String,
    pub brick: u32,
    pub view: [f64; 3],
    pub size: u32,
    pub threads: usize,
    pub samples: u64,
    pub cases: Vec<VariantCase>,
}

/// The Table 1 cases: the scalar default kernel (through [`render_resident`] itself), the
/// paper's variants of it, and last the SIMD packet kernel (`None` too: the case's index tells
/// the two apart, see [`SIMD_CASE`]).
pub fn table1_cases() -> Vec<(&'static str, Option<KernelVariant>)> {
    vec![
        ("default (fixed point, fixed offsets, 16x16 tiles)", None),
        (
            "float interpolation",
            Some(KernelVariant {
                float_interp: true,
                ..KernelVariant::default()
            }),
        ),
        (
            "generic addressing",
            Some(KernelVariant {
                generic_addressing: true,
                ..KernelVariant::default()
            }),
        ),
        (
            "ray-at-a-time (row order, no tiles)",
            Some(KernelVariant {
                row_order: true,
                ..KernelVariant::default()
            }),
        ),
        ("SIMD packets (widest available)", None),
    ]
}

/// Index of the SIMD packet case in [`table1_cases`]; every other case runs the scalar kernel.
pub const SIMD_CASE: usize = 4;

/// Memory-resident render time of each [`table1_cases`] case, interleaved within each run
/// (order rotated per run), after one warm-up round; `threads` render threads.
pub fn bench_variants(
    name: &str,
    store: &Store<MemStorage>,
    views: &[[f64; 3]],
    size: u32,
    threads: usize,
    runs: usize,
    base: &RenderOptions,
) -> Result<Vec<VariantRow>, BenchError> {
    let h = store.header();
    let (bricks, _) = load_all(store)?;
    let pool = thread_pool(threads)?;
    // The paper's variants are of the scalar kernel, so the scalar kernel is the baseline;
    // empty-cell skipping (which the variants do not have) is off in every case, so the SIMD
    // case measures SIMD alone.
    let classifier = base.frame.classifier_for(h, 1)?;
    let scalar = KernelOptions {
        simd: Simd::Scalar,
        skip_cells: false,
    };
    let packets = KernelOptions {
        simd: Simd::Auto.resolve(),
        ..scalar
    };
    let cases = table1_cases();
    let mut rows = Vec::new();
    for &v in views {
        let camera = Camera {
            view: v,
            width: size,
            height: size,
            ..base.frame.camera.clone()
        };
        let view = camera.view(h.dims, h.spacing)?;
        let mut secs = vec![Vec::new(); cases.len()];
        let mut samples = 0;
        for run in 0..=runs {
            let mut order: Vec<usize> = (0..cases.len()).collect();
            order.rotate_left(run % cases.len());
            for &c in &order {
                let t = Instant::now();
                let (_, counters, missing) = pool.install(|| match cases[c].1 {
                    None if c == SIMD_CASE => {
                        render_resident(&view, store.grid(), &bricks, &classifier, &packets)
                    }
                    None => render_resident(&view, store.grid(), &bricks, &classifier, &scalar),
                    Some(var) => {
                        render_resident_variant(&view, store.grid(), &bricks, &classifier, var)
                    }
                });
                let dt = t.elapsed().as_secs_f64();
                if !missing.is_empty() {
                    return Err(ExecError::Incomplete(missing).into());
                }
                // The default kernel's count (the variants' kernels do not count samples).
                if c == 0 {
                    samples = counters.samples;
                }
                if run > 0 {
                    secs[c].push(dt);
                }
            }
        }
        let out = cases
            .iter()
            .zip(&secs)
            .map(|((n, _), s)| {
                let ratios: Vec<f64> = s.iter().zip(&secs[0]).map(|(a, b)| a / b).collect();
                VariantCase {
                    name: n.to_string(),
                    seconds: Summary::of(s),
                    over_default: Summary::of(&ratios),
                }
            })
            .collect();
        rows.push(VariantRow {
            volume: name.into(),
            dims: h.dims,
            voxel_type: h.voxel_type.to_string(),
            brick: h.brick,
            view: v,
            size,
            threads,
            samples,
            cases: out,
        });
    }
    Ok(rows)
}
