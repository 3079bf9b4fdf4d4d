//! Table 2 — load time and start-up overhead vs brick size.

use std::fmt::Write as _;

use super::paper::PAPER_T2;
use super::{embed, minmax, Plot};
use crate::format::{mib, view as fmt_view};
use crate::paper::plan::*;
use crate::paper::results::*;
use crate::summary::median;

pub(super) fn table2(w: &mut String, res: &Results, plots: &[Plot]) {
    let plan = res.plan();
    let t2 = &res.table2;
    let _ = writeln!(
        w,
        "## Table 2 — load time and start-up overhead vs brick size\n"
    );
    let _ = writeln!(w, "Paper:\n\n{PAPER_T2}");
    let _ = writeln!(
        w,
        "Ours: one cold pass that opens the store and reads, checks (CRC) and decodes every brick, one read at a time on one thread, in the data-driven prefetcher's front-to-back order for the view (no rendering): total time, and in parentheses the time to the first brick (open + first read = start-up overhead). Seconds, median (min–max). Each brick is stored with its 1-voxel halo, so a K³ brick holds (K+2)³ voxels (3.4× the bytes at K = 4, 1.2× at 32).\n"
    );
    let mut cases: Vec<(String, String)> = Vec::new();
    for r in t2 {
        let k = (r.volume.clone(), r.device.clone());
        if !cases.contains(&k) {
            cases.push(k);
        }
    }
    let (mut t2_small, mut t2_offaxis, mut t2_startup) = (Vec::new(), Vec::new(), Vec::new());
    for (vol, dev) in &cases {
        let rows: Vec<&LoadRow> = t2
            .iter()
            .filter(|r| &r.volume == vol && &r.device == dev)
            .collect();
        let _ = writeln!(w, "**{vol}, {dev}**\n");
        let _ = write!(w, "| Brick | Reads | MiB |");
        for v in &plan.t2_views {
            let _ = write!(w, " {} |", fmt_view(*v));
        }
        let _ = writeln!(w);
        let _ = writeln!(w, "|---|---|---|{}", "---|".repeat(plan.t2_views.len()));
        for k in plan.t2_bricks.iter().rev() {
            let rk: Vec<&&LoadRow> = rows.iter().filter(|r| r.brick == *k).collect();
            if rk.is_empty() {
                continue;
            }
            let _ = write!(w, "| {k}³ | {} | {:.1} |", rk[0].reads, mib(rk[0].bytes));
            for r in &rk {
                let _ = write!(
                    w,
                    " {:.3} ({:.3}–{:.3}) ({:.4}) |",
                    r.total_s.median, r.total_s.min, r.total_s.max, r.first_s.median
                );
            }
            let _ = writeln!(w);
        }
        // Verdict numbers for this case.
        let tot = |k: u32, v: [f64; 3]| {
            rows.iter()
                .find(|r| r.brick == k && r.view == v)
                .map(|r| r.total_s.median)
                .unwrap_or(f64::NAN)
        };
        let first = |k: u32| {
            median(
                &rows
                    .iter()
                    .filter(|r| r.brick == k)
                    .map(|r| r.first_s.median)
                    .collect::<Vec<_>>(),
            )
        };
        let kmin = *plan.t2_bricks.first().unwrap_or(&4);
        let kmax = *plan.t2_bricks.last().unwrap_or(&128);
        let best = plan
            .t2_bricks
            .iter()
            .map(|&k| {
                let s: f64 = plan.t2_views.iter().map(|&v| tot(k, v)).sum::<f64>()
                    / plan.t2_views.len() as f64;
                (k, s + first(k))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let obl = *plan.t2_views.last().unwrap_or(&V111);
        let _ = writeln!(
            w,
            "\n{vol}, {dev}: the smallest brick ({kmin}³) takes ×{:.2} the time of 32³ at 0,0,1 and ×{:.2} at {} (paper, 4³ vs 32³: ×0.93 and ×6.2); at {kmin}³ the view {} takes ×{:.2} the time of 0,0,1 (paper at 4³: ×17.5); start-up {:.4} s at {kmin}³ and {:.4} s at {kmax}³ (paper: 0.016–0.040 s at 4³, 0.33 s at 128³); best mean total + start-up: {}³.\n",
            tot(kmin, V001) / tot(32, V001),
            tot(kmin, obl) / tot(32, obl),
            fmt_view(obl),
            fmt_view(obl),
            tot(kmin, obl) / tot(kmin, V001),
            first(kmin),
            first(kmax),
            best.map_or("-".into(), |b| b.0.to_string())
        );
        t2_small.push(tot(kmin, V001) / tot(32, V001));
        t2_offaxis.push(tot(kmin, obl) / tot(kmin, V001));
        t2_startup.push((first(kmin), first(kmax)));
        if dev != "local" {
            if let Some(r) = rows.iter().find(|r| r.brick == kmin && r.view == V001) {
                let excess = r.total_s.median - r.bytes as f64 / res.throttle_bytes_per_s as f64;
                let _ = writeln!(
                    w,
                    "Of the {kmin}³ pass at 0,0,1, {:.3} s is the {:.1} MiB at 100 MB/s; the remaining {:.3} s is {:.0} µs per read — the throttle emulator's per-request cost (a single reader loses its sleep overshoot on every read), so under the throttle small bricks behave like a device with a fixed cost per request.\n",
                    r.bytes as f64 / res.throttle_bytes_per_s as f64,
                    mib(r.bytes),
                    excess,
                    excess / r.reads.max(1) as f64 * 1e6
                );
            }
        }
    }
    let (sl, sh) = minmax(&t2_small);
    let (ol, oh) = minmax(&t2_offaxis);
    let grows = t2_startup.iter().all(|(a, b)| b > a);
    let _ = writeln!(
        w,
        "Verdicts: **small bricks cost total load time** — the smallest brick takes ×{sl:.1}–×{sh:.1} the time of 32³ even at 0,0,1 (paper ×0.93 there: its 4³ penalty appeared only off-axis); {} **Off-axis penalty of small bricks:** ×{ol:.2}–×{oh:.2} (paper ×17.5) — {} **Start-up grows with brick size:** {} There is no seek model here (host-cached local reads; bandwidth-only throttle), so off-axis costs come from the scattered order of many small reads, not from head movement.\n",
        if sl > 1.5 { "reproduced, and stronger than in the paper (per-read overhead: syscall, CRC, decode; under the throttle also the emulator's per-read cost)." } else { "not reproduced." },
        if oh > 1.5 { "reproduced in direction (the scattered order costs even from the host cache), smaller in size." } else { "not reproduced: without seeks the read order hardly matters." },
        if grows { "reproduced." } else { "not reproduced — opening the store (reading the brick index, which has one entry per brick) dominates start-up for small bricks, and even a 128³ brick reads in milliseconds here." }
    );
    embed(w, plots, "table2");
}
