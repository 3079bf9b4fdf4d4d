//! Table 1 — kernel optimisations.

use std::fmt::Write as _;

use super::minmax;
use super::paper::PAPER_T1;
use crate::format::{ratio as fr, secs as fs, view as fmt_view};
use crate::paper::results::*;
use crate::paper::variants::VariantRow;

pub(super) fn table1(w: &mut String, res: &Results) {
    let plan = res.plan();
    let t1 = &res.table1;
    let _ = writeln!(w, "## Table 1 — kernel optimisations\n");
    let _ = writeln!(w, "Paper:\n\n{PAPER_T1}");
    let _ = writeln!(
        w,
        "Ours: memory-resident render time (s) of a {0}×{0} image on **1 thread** (the paper's single CPU), after one warm-up; `×` is the time over the default kernel's in the same run. Variants (`KernelVariant`, benchmark only; the default `march` is unchanged): **float** = trilinear interpolation of the integer voxels in `f32`; **generic** = each of the 8 neighbour addresses computed from its own (x,y,z) as `x + y·sy + z·sz` with bounds-checked loads (the compiler may still share subexpressions); **rows** = rays handed out in whole image rows instead of 16×16 tiles.\n",
        plan.t1_size
    );
    let _ = writeln!(
        w,
        "| Volume | View | Samples | Default s | Float s (×) | Generic s (×) | Rows s (×) | SIMD s (×) | ns/sample (default) |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|");
    for r in t1 {
        let c = &r.cases;
        let _ = writeln!(
            w,
            "| {} {}×{}×{} {} | {} | {:.1} M | {} | {} (×{}) | {} (×{}) | {} (×{}) | {} (×{}) | {:.2} |",
            r.volume,
            r.dims[0],
            r.dims[1],
            r.dims[2],
            r.voxel_type,
            fmt_view(r.view),
            r.samples as f64 / 1e6,
            fs(&c[0].seconds),
            fs(&c[1].seconds),
            fr(&c[1].over_default),
            fs(&c[2].seconds),
            fr(&c[2].over_default),
            fs(&c[3].seconds),
            fr(&c[3].over_default),
            fs(&c[4].seconds),
            fr(&c[4].over_default),
            c[0].seconds.median / r.samples.max(1) as f64 * 1e9
        );
    }
    let col =
        |i: usize| -> Vec<f64> { t1.iter().map(|r| r.cases[i].over_default.median).collect() };
    let (f_lo, f_hi) = minmax(&col(1));
    let (g_lo, g_hi) = minmax(&col(2));
    let (r_lo, r_hi) = minmax(&col(3));
    let (s_lo, s_hi) = minmax(&col(4));
    let _ = writeln!(w, "\nVerdicts:\n");
    let _ = writeln!(
        w,
        "- **(a) integer vs float:** float interpolation takes ×{f_lo:.2}–×{f_hi:.2} the fixed-point time. {}",
        if f_lo >= 3.5 {
            "Reproduced: integer arithmetic is several times faster."
        } else if f_hi > 1.05 {
            "Direction reproduced, size not: the paper's 4–6× came from the Pentium-II's slow FPU; on this CPU float is only slightly slower."
        } else {
            "Not reproduced: on this CPU float interpolation is as fast as fixed point (the paper's 4–6× came from the Pentium-II's slow FPU)."
        }
    );
    let _ = writeln!(
        w,
        "- **(b) fixed-offset vs generic addressing:** generic addressing takes ×{g_lo:.2}–×{g_hi:.2} the default time, i.e. the fixed offsets save up to {:.0}%. {}",
        (1.0 - 1.0 / g_hi.max(1e-9)) * 100.0,
        if g_hi >= 1.20 {
            "Reproduced, and larger than the paper's \"up to 15%\"."
        } else if g_hi >= 1.05 {
            "Consistent with the paper's \"up to 15%\"."
        } else {
            "Not reproduced beyond noise: the optimising compiler already shares the address arithmetic."
        }
    );
    let _ = writeln!(
        w,
        "- **(c) SIMD:** the packet kernel ({}, one ray per lane, bit-identical images) takes ×{s_lo:.2}–×{s_hi:.2} the scalar time: a gain of {:.0}–{:.0}%. {} (The paper's MMX was SIMD within one sample's arithmetic; here SIMD runs across rays.)",
        match res.packet_kernel().as_str() {
            "avx512" => "AVX-512, 16 rays",
            "avx2" => "AVX2, 8 rays",
            "avx2-loads" => "AVX2 with scalar loads, 8 rays",
            "scalar" => "not available on the measuring CPU: scalar",
            _ => "the widest of the measuring CPU, not recorded",
        },
        (1.0 / s_hi.max(1e-9) - 1.0) * 100.0,
        (1.0 / s_lo.max(1e-9) - 1.0) * 100.0,
        if s_hi < 0.95 {
            "Direction reproduced (the paper: 60–80% on the Pentium, 0% on the Pentium-II)."
        } else {
            "Not reproduced: no clear gain here (the paper: 60–80% on the Pentium, 0% on the Pentium-II)."
        }
    );
    let _ = writeln!(
        w,
        "- **(d) ray-at-a-time vs 16×16 tiles:** row order takes ×{r_lo:.2}–×{r_hi:.2} the tiled time. {}",
        if r_lo >= 0.9 && r_hi <= 1.1 {
            "Reproduced: grouping rays for the cache gives no obvious overall improvement (within ±10%)."
        } else if r_lo > 1.1 {
            "Not reproduced: here the tiles help by more than 10%."
        } else {
            "Mixed: the effect exceeds ±10% for some cases (see table)."
        }
    );
    let vd: Vec<String> = t1
        .chunks(2)
        .filter(|c| c.len() == 2)
        .map(|c| {
            let ns = |r: &VariantRow| r.cases[0].seconds.median / r.samples.max(1) as f64;
            format!("{} ×{:.2}", c[0].volume, ns(&c[1]) / ns(&c[0]))
        })
        .collect();
    let _ = writeln!(
        w,
        "- **View dependence** (paper: up to 30% for the same work): time per sample at 1,1,1 over 0,0,1: {}.\n",
        vd.join(", ")
    );
}
