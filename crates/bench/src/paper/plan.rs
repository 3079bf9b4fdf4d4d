//! What `bench paper` measures: volumes, views, brick sizes, groups and budgets per table.

use serde::{Deserialize, Serialize};

/// The emulated slow device of Tables 2–5: 100 MB/s.
pub const THROTTLE_BPS: u64 = 100_000_000;
pub const V001: [f64; 3] = [0.0, 0.0, 1.0];
pub const V111: [f64; 3] = [1.0, 1.0, 1.0];
pub const V100: [f64; 3] = [1.0, 0.0, 0.0];
/// The paper's oblique view of Table 2.
pub const VOBL: [f64; 3] = [0.3, -0.8, 0.4];

/// The configurations of every table; `(volume, throttled)` pairs say whether a case runs on
/// the emulated slow device.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub t1_volumes: Vec<String>,
    /// Image size of Table 1.
    pub t1_size: u32,
    pub t2_bricks: Vec<u32>,
    pub t2_views: Vec<[f64; 3]>,
    pub t2_cases: Vec<(String, bool)>,
    /// `(volume, also throttled)`.
    pub t3_volumes: Vec<(String, bool)>,
    /// Image size of Tables 3–6.
    pub e2e_size: u32,
    pub t5_groups: Vec<u32>,
    pub t5_cases: Vec<(String, bool)>,
    pub t6_volume: String,
    /// Memory budgets in bytes; `None` is unbounded. The last is the reference.
    pub t6_budgets: Vec<Option<u64>>,
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn cases(v: &[(&str, bool)]) -> Vec<(String, bool)> {
    v.iter().map(|&(s, b)| (s.to_string(), b)).collect()
}

impl Plan {
    /// The full plan, or with `quick` a smoke test of small volumes and fewer configurations.
    pub fn new(quick: bool) -> Plan {
        const M: u64 = 1 << 20;
        if quick {
            Plan {
                t1_volumes: names(&["embryo"]),
                t1_size: 256,
                t2_bricks: vec![8, 32, 128],
                t2_views: vec![V001, V111],
                t2_cases: cases(&[("cthead", false), ("cthead", true)]),
                t3_volumes: cases(&[("cthead", true), ("embryo", false)]),
                e2e_size: 256,
                t5_groups: vec![1, 4, 16],
                t5_cases: cases(&[("cthead", true)]),
                t6_volume: "phantom256".into(),
                t6_budgets: vec![Some(M), Some(16 * M), None],
            }
        } else {
            Plan {
                t1_volumes: names(&["cthead", "embryo", "phantom512"]),
                t1_size: 512,
                t2_bricks: vec![4, 8, 16, 32, 64, 128],
                t2_views: vec![V001, V100, V111, VOBL],
                t2_cases: cases(&[("phantom512", false), ("cthead", false), ("cthead", true)]),
                t3_volumes: cases(&[
                    ("cthead", true),
                    ("embryo", true),
                    ("mni152", true),
                    ("phantom1024", false),
                ]),
                e2e_size: 512,
                t5_groups: vec![1, 2, 4, 8, 16, 32],
                t5_cases: cases(&[("cthead", true), ("phantom1024", false)]),
                t6_volume: "phantom1024".into(),
                t6_budgets: [1, 2, 4, 8, 16, 64, 256]
                    .iter()
                    .map(|&m| Some(m * M))
                    .chain([None])
                    .collect(),
            }
        }
    }

    /// Every volume the plan renders, each once, in order of first use.
    pub fn volumes(&self) -> Vec<&str> {
        let mut v: Vec<&str> = Vec::new();
        let all = self
            .t1_volumes
            .iter()
            .chain(self.t2_cases.iter().map(|c| &c.0))
            .chain(self.t3_volumes.iter().map(|c| &c.0))
            .chain(self.t5_cases.iter().map(|c| &c.0))
            .chain([&self.t6_volume]);
        for n in all {
            if !v.contains(&n.as_str()) {
                v.push(n);
            }
        }
        v
    }
}

/// A memory budget as the report names it.
pub(crate) fn budget_name(b: Option<u64>) -> String {
    match b {
        Some(b) => format!("{} MiB", b >> 20),
        None => "unbounded".into(),
    }
}
