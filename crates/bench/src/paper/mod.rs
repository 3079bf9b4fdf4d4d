//! `brickcast bench paper`: regenerates every table of the paper on this machine — the
//! measurements ([`run`]), raw results (`results.json` and one CSV per table), plots (SVG) and
//! `reproduction.md` with verdicts. The report and plots derive from the results alone, so
//! [`PaperOptions::from_results`] redraws them from an earlier run without measuring.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use brickcast_store::DEFAULT_BRICK;

mod charts;
mod csv;
pub mod measure;
pub mod plan;
mod plots;
mod report;
pub mod results;
mod run;
pub mod variants;

pub use measure::{cold_render, load_pass, LoadPass};
pub use plan::Plan;
pub use plots::Plot;
pub use results::Results;
pub use variants::{bench_variants, table1_cases, VariantCase, VariantRow, SIMD_CASE};

use crate::datasets::{self, DataDir};
use crate::machine::{machine_description, storage_description};
use crate::{output, BenchError};

/// What `bench paper` does.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperOptions {
    /// Repeats of every measurement (at least 1; `quick` makes it 1).
    pub runs: usize,
    /// Directory for the benchmark stores (created; stores are reused between runs).
    pub dir: PathBuf,
    /// Directory for `reproduction.md` and `reproduction/` (CSV, JSON, SVG).
    pub out: PathBuf,
    /// Smoke test: 1 run, small volumes, fewer configurations.
    pub quick: bool,
    /// The shared data directory (default: located, see [`DataDir::locate`]).
    pub data: Option<PathBuf>,
    /// Measure nothing: redraw the CSVs, plots and report from this `results.json`.
    pub from_results: Option<PathBuf>,
}

impl PaperOptions {
    /// The command line that measures as these options ask.
    pub fn command(&self) -> String {
        format!(
            "brickcast bench paper --runs {} --dir {} --out {}{}",
            self.run_count(),
            self.dir.display(),
            self.out.display(),
            if self.quick { " --quick" } else { "" }
        )
    }

    fn run_count(&self) -> usize {
        if self.quick {
            1
        } else {
            self.runs.max(1)
        }
    }
}

/// Runs `bench paper`: measures (printing each table to `out` as it goes) unless
/// `opts.from_results` is given, then writes `reproduction/` and `reproduction.md` under
/// `opts.out`. Store preparation stops when `cancel` is set.
pub fn run(
    opts: &PaperOptions,
    out: &mut dyn Write,
    cancel: &AtomicBool,
) -> Result<Results, BenchError> {
    let rdir = opts.out.join("reproduction");
    let data = DataDir::locate(opts.data.as_deref())?;
    let results = match &opts.from_results {
        Some(p) => Results::read(p)?,
        None => {
            let plan = Plan::new(opts.quick);
            // Every volume must exist before anything is measured.
            for name in plan.volumes() {
                datasets::source(name, data.as_ref())?;
            }
            std::fs::create_dir_all(&opts.dir).map_err(BenchError::io(&opts.dir))?;
            std::fs::create_dir_all(&rdir).map_err(BenchError::io(&rdir))?;
            let machine = machine_description();
            let storage = storage_description(&opts.dir);
            let command = opts.command();
            let mut say = |l: String| writeln!(out, "{l}").map_err(BenchError::Print);
            say(format!("machine: {machine}"))?;
            say(format!("storage: {storage}"))?;
            say(format!("command: {command}"))?;
            say(format!("cold: {}", run::COLD_NOTE))?;
            let r = run::Run {
                plan,
                runs: opts.run_count(),
                dir: opts.dir.clone(),
                data: data.clone(),
                cancel,
                out: &mut *out,
            };
            let results = r.measure(command, machine, storage)?;
            results.write(&rdir.join("results.json"))?;
            results
        }
    };
    std::fs::create_dir_all(&rdir).map_err(BenchError::io(&rdir))?;
    let md = write_report(&opts.out, &results, data.as_ref())?;
    writeln!(out, "wrote {} and {}/", md.display(), rdir.display()).map_err(BenchError::Print)?;
    Ok(results)
}

/// Writes the CSVs, plots and `reproduction.md` of `results` under `out`; returns the
/// report's path.
pub fn write_report(
    out: &Path,
    results: &Results,
    data: Option<&DataDir>,
) -> Result<PathBuf, BenchError> {
    let rdir = out.join("reproduction");
    let plan = results.plan();
    let t6_store = datasets::store_path(&plan.t6_volume, DEFAULT_BRICK, Path::new(""));
    let t6_bytes = match datasets::default_store_bytes(&plan.t6_volume, data) {
        Ok(b) => b,
        Err(e) => {
            return Err(BenchError::Results {
                path: t6_store,
                what: format!("the size of Table 6's store is needed for the report: {e}"),
            })
        }
    };
    csv::write(&rdir, results)?;
    let plots = plots::write(&rdir, results)?;
    let md = out.join("reproduction.md");
    output::write_file(&md, report::report(results, t6_bytes, &plots).as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOCS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs");

    fn read(p: &Path) -> String {
        std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    /// The committed report is what the report code makes of the committed results: the
    /// report, CSVs and plots can be redrawn without measuring, and nothing in them is
    /// hand-edited.
    #[test]
    fn the_committed_report_is_redrawn_from_its_results() {
        let docs = Path::new(DOCS);
        let out = tempfile::tempdir().unwrap();
        let opts = PaperOptions {
            runs: 3,
            dir: PathBuf::from("unused"),
            out: out.path().to_path_buf(),
            quick: false,
            data: None,
            from_results: Some(docs.join("reproduction/results.json")),
        };
        let mut printed = Vec::new();
        run(&opts, &mut printed, &AtomicBool::new(false)).unwrap();
        let md = read(&out.path().join("reproduction.md"));
        assert_eq!(md, read(&docs.join("reproduction.md")));
        for csv in ["table1", "table2", "table3_4", "table5", "table6"] {
            let name = format!("reproduction/{csv}.csv");
            assert_eq!(
                read(&out.path().join(&name)),
                read(&docs.join(&name)),
                "{name}"
            );
        }
        // Every embedded plot was drawn, and is the committed one.
        let plots: Vec<&str> = md
            .lines()
            .filter_map(|l| l.strip_prefix("![")?.split_once("](")?.1.strip_suffix(')'))
            .collect();
        assert!(plots.len() >= 5, "{plots:?}");
        for p in plots {
            assert!(p.ends_with(".svg"), "{p}");
            assert_eq!(read(&out.path().join(p)), read(&docs.join(p)), "{p}");
        }
        // Nothing was measured: no results.json was written.
        assert!(!out.path().join("reproduction/results.json").exists());
    }

    #[test]
    fn results_survive_a_round_trip() {
        let path = Path::new(DOCS).join("reproduction/results.json");
        let r = Results::read(&path).unwrap();
        assert_eq!(r.plan(), Plan::new(false));
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("results.json");
        r.write(&p).unwrap();
        let mut written: serde_json::Value = serde_json::from_str(&read(&p)).unwrap();
        let original: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
        // The plan is recorded now; everything else is as it was, number for number.
        written.as_object_mut().unwrap().remove("plan");
        assert!(written == original, "the results changed in a round trip");
    }

    #[test]
    fn unreadable_results_are_an_error_naming_the_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("results.json");
        std::fs::write(&p, r#"{"command": "x"}"#).unwrap();
        let e = Results::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("results.json") && e.contains("not the results"),
            "{e}"
        );
        let e = Results::read(&d.path().join("none.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.json"), "{e}");
    }

    /// `--quick` on tiny volumes: every table is measured, written and redrawn identically
    /// from its own results.
    #[test]
    fn a_quick_run_writes_every_table_and_redraws_from_its_results() {
        let data = crate::test_data::tiny_data();
        let work = tempfile::tempdir().unwrap();
        let opts = PaperOptions {
            runs: 3,
            dir: work.path().join("stores"),
            out: work.path().join("docs"),
            quick: true,
            data: Some(data.path().to_path_buf()),
            from_results: None,
        };
        assert_eq!(
            opts.command(),
            format!(
                "brickcast bench paper --runs 1 --dir {} --out {} --quick",
                opts.dir.display(),
                opts.out.display()
            )
        );
        let mut printed = Vec::new();
        let r = run(&opts, &mut printed, &AtomicBool::new(false)).unwrap();
        let text = String::from_utf8(printed).unwrap();
        for t in [
            "Table 1",
            "Table 2",
            "Tables 3 and 4",
            "Table 5",
            "Table 6",
            "wrote ",
        ] {
            assert!(text.contains(t), "{t}: {text}");
        }
        let plan = Plan::new(true);
        assert_eq!(r.table1.len(), 2 * plan.t1_volumes.len());
        assert_eq!(r.table1[0].cases.len(), table1_cases().len());
        assert_eq!(
            r.table2.len(),
            plan.t2_cases.len() * plan.t2_bricks.len() * plan.t2_views.len()
        );
        assert_eq!(
            r.table5.len(),
            2 * plan.t5_groups.len() * plan.t5_cases.len()
        );
        assert_eq!(r.table6.len(), 2 * plan.t6_budgets.len());
        let rdir = opts.out.join("reproduction");
        let md = read(&opts.out.join("reproduction.md"));
        assert!(md.contains(&opts.command()), "{md}");
        // Redrawn from its results.json, the report is the same.
        let again = work.path().join("again");
        let redraw = PaperOptions {
            out: again.clone(),
            from_results: Some(rdir.join("results.json")),
            ..opts.clone()
        };
        run(&redraw, &mut Vec::new(), &AtomicBool::new(false)).unwrap();
        assert_eq!(read(&again.join("reproduction.md")), md);
        for f in std::fs::read_dir(&rdir).unwrap() {
            let name = f.unwrap().file_name();
            if name != "results.json" {
                let a = again.join("reproduction").join(&name);
                assert_eq!(read(&a), read(&rdir.join(&name)), "{name:?}");
            }
        }
    }

    #[test]
    fn a_missing_volume_fails_before_anything_is_written() {
        let data = tempfile::tempdir().unwrap();
        std::fs::write(data.path().join("volumes.json"), "[]").unwrap();
        let work = tempfile::tempdir().unwrap();
        let opts = PaperOptions {
            runs: 1,
            dir: work.path().join("stores"),
            out: work.path().join("docs"),
            quick: true,
            data: Some(data.path().to_path_buf()),
            from_results: None,
        };
        let e = run(&opts, &mut Vec::new(), &AtomicBool::new(false))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown benchmark volume `embryo`"), "{e}");
        assert_eq!(std::fs::read_dir(work.path()).unwrap().count(), 0);
    }
}
