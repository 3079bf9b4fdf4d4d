//! The raw results of `bench paper`: one row type per table and `results.json`, from which the
//! CSVs, the plots and the report are all derived.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::plan::Plan;
use super::variants::VariantRow;
use crate::e2e::E2eRow;
use crate::{output, BenchError, Summary};

/// One volume, device, brick size and view of Table 2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoadRow {
    pub volume: String,
    pub device: String,
    pub brick: u32,
    pub view: [f64; 3],
    pub total_s: Summary,
    pub first_s: Summary,
    pub bytes: u64,
    pub reads: u64,
    pub resident_after_percent: f64,
}

/// One row of Tables 3 and 4: an end-to-end measurement at a pixel stride (2: every other
/// pixel, rendered as an image of half the size).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StrideRow {
    pub pixel_stride: u32,
    pub row: E2eRow,
}

/// One volume, device, view and ray-group count of Table 5.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupRow {
    pub volume: String,
    pub device: String,
    pub view: [f64; 3],
    pub group: u32,
    pub group_pixels: u32,
    pub total_s: Summary,
    pub over_group1: Summary,
    pub stall_s: f64,
    pub render_busy_s: f64,
}

/// One view and memory budget of Table 6.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetRow {
    pub volume: String,
    pub view: [f64; 3],
    pub budget: Option<u64>,
    pub total_s: Summary,
    pub over_unbounded: Summary,
    pub peak_brick_bytes: u64,
    pub bytes_read: u64,
    pub bricks_reread: u64,
}

/// Everything one `bench paper` run measured (`results.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Results {
    /// How cold reads were made cold.
    pub cold: String,
    /// The command that measured these results.
    pub command: String,
    pub machine: String,
    /// The SIMD kernel of Table 1's packet case (`avx512`, `avx2`, `scalar`); absent from
    /// results written before it was recorded (then [`Results::packet_kernel`] says it was
    /// not recorded: the report never guesses it from the CPU that redraws it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packet_kernel: Option<String>,
    /// The configurations measured; absent from results written before it was recorded (then
    /// [`Results::read`] fills in the plan the command names).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<Plan>,
    pub runs: usize,
    pub storage: String,
    pub table1: Vec<VariantRow>,
    pub table2: Vec<LoadRow>,
    pub table3_4: Vec<StrideRow>,
    pub table5: Vec<GroupRow>,
    pub table6: Vec<BudgetRow>,
    pub throttle_bytes_per_s: u64,
    pub wall_s: f64,
}

impl Results {
    /// The measured plan.
    pub fn plan(&self) -> Plan {
        self.plan
            .clone()
            .unwrap_or_else(|| Plan::new(self.command.split_whitespace().any(|w| w == "--quick")))
    }

    /// The SIMD kernel of Table 1's packet case, or `unrecorded` for results that predate the
    /// field. A report is a function of its results alone, on every CPU.
    pub fn packet_kernel(&self) -> String {
        self.packet_kernel
            .clone()
            .unwrap_or_else(|| "unrecorded".into())
    }

    /// Reads `results.json` back.
    pub fn read(path: &Path) -> Result<Results, BenchError> {
        let text = std::fs::read_to_string(path).map_err(BenchError::io(path))?;
        let mut r: Results = serde_json::from_str(&text).map_err(|e| BenchError::Results {
            path: path.to_path_buf(),
            what: format!("not the results of `brickcast bench paper`: {e}"),
        })?;
        r.plan = Some(r.plan());
        Ok(r)
    }

    /// Writes `results.json` (keys sorted, as the report's readers have always seen them).
    pub fn write(&self, path: &Path) -> Result<(), BenchError> {
        let value = serde_json::to_value(self).map_err(|e| BenchError::Io {
            path: path.to_path_buf(),
            source: e.into(),
        })?;
        output::write_json(path, &value)
    }
}
