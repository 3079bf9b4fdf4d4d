//! [`Summary`]: a distributed frame's stats on rank 0 — per rank and totals — for
//! `--stats` and `--stats-json`.

use std::fmt::Write;

use serde::Serialize;

use crate::rank::RankStats;

/// Totals and per-rank figures of one distributed frame.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Summary {
    pub ranks: usize,
    pub width: u32,
    pub height: u32,
    pub level: u32,
    pub mode: String,
    /// Rank 0's wall clock from the start of the job (MPI's start-up included) to the
    /// composited image in memory.
    pub total_s: f64,
    /// Rank 0's wall clock from the job's broadcast (every rank starts the frame from there)
    /// to the composited image: opening, rendering, compositing, waits for slower ranks.
    pub frame_s: f64,
    /// The slowest rank's region frame, and the mean over the ranks.
    pub render_s_max: f64,
    pub render_s_mean: f64,
    /// `render_s_max / render_s_mean` (1 when nothing rendered).
    pub imbalance: f64,
    /// The slowest rank's compositing (binary swap and gather).
    pub composite_s: f64,
    /// Summed over the ranks.
    pub bytes_read: u64,
    pub bricks_read: u64,
    pub samples: u64,
    /// The transfer function's value range the frame used.
    pub tf_range: [f64; 2],
    pub per_rank: Vec<RankStats>,
}

impl Summary {
    /// The summary of `per_rank` (index = rank).
    pub fn new(per_rank: Vec<RankStats>) -> Summary {
        let n = per_rank.len().max(1) as f64;
        let max = per_rank.iter().map(|r| r.render_s).fold(0.0, f64::max);
        let mean = per_rank.iter().map(|r| r.render_s).sum::<f64>() / n;
        Summary {
            ranks: per_rank.len(),
            render_s_max: max,
            render_s_mean: mean,
            imbalance: if mean > 0.0 { max / mean } else { 1.0 },
            composite_s: per_rank.iter().map(|r| r.composite_s).fold(0.0, f64::max),
            bytes_read: per_rank.iter().map(|r| r.bytes_read).sum(),
            bricks_read: per_rank.iter().map(|r| r.bricks_read).sum(),
            samples: per_rank.iter().map(|r| r.samples).sum(),
            per_rank,
            ..Summary::default()
        }
    }

    /// `--stats-json`'s object.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// `--stats`' table: one row per rank, then the totals.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>5} {:>24} {:>12} {:>12} {:>9} {:>10} {:>11}",
            "rank", "bricks lo..hi", "work", "bytes read", "render s", "composite s", "footprint"
        );
        for r in &self.per_rank {
            let region = r.region.map_or_else(
                || "-".to_string(),
                |g| format!("{:?}..{:?}", g.lo, g.hi).replace(' ', ""),
            );
            let fp = r.footprint;
            let _ = writeln!(
                s,
                "{:>5} {:>24} {:>12} {:>12} {:>9.4} {:>10.4} {:>11}",
                r.rank,
                region,
                r.work_bytes,
                r.bytes_read,
                r.render_s,
                r.composite_s,
                format!("{}x{}", fp[2] - fp[0], fp[3] - fp[1]),
            );
        }
        let _ = writeln!(
            s,
            "ranks {}  image {}x{}  level {}  total {:.4} s  frame {:.4} s  render max {:.4} s (mean {:.4}, imbalance {:.2})  composite {:.4} s  bytes read {}  bricks read {}",
            self.ranks,
            self.width,
            self.height,
            self.level,
            self.total_s,
            self.frame_s,
            self.render_s_max,
            self.render_s_mean,
            self.imbalance,
            self.composite_s,
            self.bytes_read,
            self.bricks_read
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn totals_and_imbalance() {
        let r = |rank, s, b| RankStats {
            rank,
            render_s: s,
            bytes_read: b,
            composite_s: s / 10.0,
            ..RankStats::default()
        };
        let sum = Summary::new(vec![r(0, 1.0, 10), r(1, 3.0, 30)]);
        assert_eq!(sum.bytes_read, 40);
        assert_eq!(sum.render_s_max, 3.0);
        assert_eq!(sum.imbalance, 1.5);
        assert_eq!(sum.composite_s, 0.3);
        assert!(sum.table().lines().count() == 4);
        assert_eq!(Summary::new(vec![r(0, 0.0, 0)]).imbalance, 1.0);
    }
}
