//! Table 5 — ray group size.

use std::fmt::Write as _;

use super::paper::PAPER_T5;
use super::{embed, Plot};
use crate::format::{ratio as fr, secs as fs, view as fmt_view};
use crate::paper::results::*;
use crate::summary::median;

pub(super) fn table5(w: &mut String, res: &Results, plots: &[Plot]) {
    let plan = res.plan();
    let t5 = &res.table5;
    let _ = writeln!(w, "## Table 5 — ray group size\n");
    let _ = writeln!(w, "Paper:\n\n{PAPER_T5}");
    let _ = writeln!(
        w,
        "Ours: data-driven, cold, {0}×{0} image split into N×N ray groups rendered one after another (`RenderOptions.group` = N; N = {1} gives 16×16-pixel groups); seconds, and the time over N = 1 (whole image) in the same round.\n",
        plan.e2e_size,
        plan.t5_groups.last().unwrap_or(&1)
    );
    let _ = writeln!(
        w,
        "| Volume | Device | View | Group (pixels) | Total | × of whole image | stall s |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|---|");
    for r in t5 {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {}² | {} | ×{} | {:.3} |",
            r.volume,
            r.device,
            fmt_view(r.view),
            r.group_pixels,
            fs(&r.total_s),
            fr(&r.over_group1),
            r.stall_s
        );
    }
    let lastg = *plan.t5_groups.last().unwrap_or(&1);
    let worst: Vec<String> = t5
        .iter()
        .filter(|r| r.group == lastg)
        .map(|r| {
            format!(
                "{} {} {} ×{:.2}",
                r.volume,
                r.device,
                fmt_view(r.view),
                r.over_group1.median
            )
        })
        .collect();
    let wv: Vec<f64> = t5
        .iter()
        .filter(|r| r.group == lastg)
        .map(|r| r.over_group1.median)
        .collect();
    let _ = writeln!(
        w,
        "\nVerdict: smallest groups over whole image: {} (paper ×1.24–×1.33). {}\n",
        worst.join("; "),
        if median(&wv) > 1.05 {
            "Reproduced: larger ray groups are faster."
        } else {
            "Not reproduced: group size makes no clear difference here."
        }
    );
    embed(w, plots, "table5");
}
