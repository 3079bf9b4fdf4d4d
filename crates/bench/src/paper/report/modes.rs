//! Tables 3 and 4 — conventional vs bound vs data-driven, and data- vs program-driven.

use std::fmt::Write as _;

use super::paper::{PAPER_T3, PAPER_T4};
use super::{embed, minmax, Plot};
use crate::e2e::E2eRow;
use crate::format::throttle_name;
use crate::format::{mib, secs as fs, view as fmt_view};
use crate::paper::plan::*;
use crate::paper::results::*;
use crate::summary::median;

pub(super) fn table3(w: &mut String, res: &Results, t6_bytes: u64, plots: &[Plot]) {
    let plan = res.plan();
    let t3: Vec<(u32, &E2eRow)> = res
        .table3_4
        .iter()
        .map(|s| (s.pixel_stride, &s.row))
        .collect();
    let t6 = &res.table6;
    let throttle = throttle_name(res.throttle_bytes_per_s);
    let _ = writeln!(
        w,
        "## Table 3 — conventional vs optimal bound vs data-driven\n"
    );
    let _ = writeln!(w, "Paper:\n\n{PAPER_T3}");
    let _ = writeln!(
        w,
        "Ours: end-to-end seconds from a cold store (open → image in memory), {0}×{0} image; all three modes run in every round. Bound = data's first-brick read + max(memory-resident render, load of the rest) from the same round. **Every other pixel** (stride 2): we render a {1}×{1} image with the same camera — the same pixel footprint as every other pixel of the {0}² image in x and y, i.e. 4× less rendering work with the same I/O. phantom1024 (1.2 GiB) is the generated volume scaled until local I/O and rendering are of the same order here; it is run locally only (at 100 MB/s one render takes ~13 s).\n",
        plan.e2e_size,
        plan.e2e_size / 2
    );
    if let Some(r) = t6.iter().find(|r| r.budget.is_none()) {
        let _ = writeln!(
            w,
            "**Transparent bricks:** the overlapped modes (data, program) never read bricks that are fully transparent under the transfer function (`RenderOptions.skip_empty`, on by default), while the conventional mode — and so the bound's load term — reads the whole store. On {} the data-driven mode read {:.0} of {:.0} MiB (Table 6, unbounded, 0,0,1 or 1,1,1), so where data/bound is well below 1 the gain is from not reading, not from overlap beating the bound.\n",
            r.volume,
            mib(r.bytes_read),
            mib(t6_bytes)
        );
    }
    let _ = writeln!(
        w,
        "| Volume | Pixels | View | Device | Conventional | Bound | Data-driven | data/conv | data/bound | load s | render s |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|---|---|");
    for &(s, r) in &t3 {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.3} | {:.3} |",
            r.volume,
            if s == 1 {
                "all".to_string()
            } else {
                format!("every {s}nd")
            },
            fmt_view(r.view),
            r.device,
            fs(&r.conventional_s),
            fs(&r.bound_s),
            fs(&r.data_s),
            r.data_over_conventional,
            r.data_over_bound,
            r.load_s,
            r.render_s
        );
    }
    let pick = |s: u32, dev: &str| -> Vec<&E2eRow> {
        t3.iter()
            .filter(|(x, r)| *x == s && r.device == dev)
            .map(|&(_, r)| r)
            .collect()
    };
    let _ = writeln!(w, "\nVerdicts:\n");
    for dev in ["local", throttle.as_str()] {
        let a = pick(1, dev);
        let b = pick(2, dev);
        if a.is_empty() {
            continue;
        }
        let dc: Vec<f64> = a.iter().map(|r| r.data_over_conventional).collect();
        let db: Vec<f64> = a.iter().map(|r| r.data_over_bound).collect();
        let dc2: Vec<f64> = b.iter().map(|r| r.data_over_conventional).collect();
        let (dcl, dch) = minmax(&dc);
        let (dbl, dbh) = minmax(&db);
        let _ = writeln!(
            w,
            "- **{dev}:** data/conventional ×{dcl:.2}–×{dch:.2} (median ×{:.2}; paper ×0.83–×0.90 at full resolution); data/bound ×{dbl:.2}–×{dbh:.2} (median ×{:.2}; paper ×1.00–×1.21). Every other pixel: data/conventional median ×{:.2} (paper ×0.66–×1.04). {}",
            median(&dc),
            median(&db),
            median(&dc2),
            if median(&dc) < 0.95 {
                "The data-driven mode beats load-and-render, as claimed."
            } else if median(&dc) <= 1.05 {
                "No clear gain over load-and-render at this speed: with host-cached reads the small volumes load much faster than they render, so there is little I/O to hide (see the largest volume below)."
            } else {
                "The data-driven mode is slower than load-and-render here: its overheads exceed the I/O it hides."
            }
        );
    }
    let big: Vec<&E2eRow> = pick(1, "local")
        .into_iter()
        .filter(|r| r.volume.starts_with("phantom"))
        .collect();
    if !big.is_empty() {
        let _ = writeln!(
            w,
            "- **Largest volume, local** (the paper: the gain widens with size): data/conventional ×{:.2} on {} vs ×{:.2} median over the small volumes.",
            median(&big.iter().map(|r| r.data_over_conventional).collect::<Vec<_>>()),
            big[0].volume,
            median(
                &pick(1, "local")
                    .iter()
                    .filter(|r| !r.volume.starts_with("phantom"))
                    .map(|r| r.data_over_conventional)
                    .collect::<Vec<_>>()
            )
        );
    }
    let _ = writeln!(w);
    embed(w, plots, "table3");
}

pub(super) fn table4(w: &mut String, res: &Results) {
    let t3: Vec<(u32, &E2eRow)> = res
        .table3_4
        .iter()
        .map(|s| (s.pixel_stride, &s.row))
        .collect();
    let _ = writeln!(w, "## Table 4 — data-driven vs program-driven\n");
    let _ = writeln!(w, "Paper:\n\n{PAPER_T4}");
    let _ = writeln!(
        w,
        "Ours: from the same rounds as Table 3 (all pixels), seconds; prog/data is the median of per-round ratios.\n"
    );
    let _ = writeln!(
        w,
        "| Volume | View | Device | Data-driven | Program-driven | prog/data |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|");
    for (_, r) in t3.iter().filter(|(s, _)| *s == 1) {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {:.2} |",
            r.volume,
            fmt_view(r.view),
            r.device,
            fs(&r.data_s),
            fs(&r.program_s),
            r.program_over_data
        );
    }
    let pd = |v: [f64; 3]| -> Vec<f64> {
        t3.iter()
            .filter(|(s, r)| *s == 1 && r.view == v)
            .map(|(_, r)| r.program_over_data)
            .collect()
    };
    let (a, b) = (pd(V001), pd(V111));
    let _ = writeln!(
        w,
        "\nVerdict: program/data median ×{:.2} at 0,0,1 and ×{:.2} at 1,1,1 (paper ×1.00–×1.14 and ×1.27–×1.54). {}\n",
        median(&a),
        median(&b),
        if median(&b) > 1.05 && median(&b) > median(&a) {
            "Reproduced: program-driven is slower, more so off-axis."
        } else if median(&a).max(median(&b)) > 1.05 {
            "Partly reproduced: program-driven is slower, but not more so off-axis."
        } else {
            "Not reproduced: the two control flows are within 5% of each other here."
        }
    );
}
