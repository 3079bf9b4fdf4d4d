//! `brickcast bench e2e`: end-to-end time from a cold store — conventional, program- and
//! data-driven modes against the paper's optimal bound.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_exec::{open_store, render, IoOptions, Mode, RenderOptions, RenderStats};
use brickcast_store::DEFAULT_BRICK;

use crate::datasets::{self, DataDir};
use crate::format::{bytes_name, secs, throttle_name, view};
use crate::{output, BenchError, Summary};

/// One measured configuration of the end-to-end benchmark.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct E2eRow {
    pub volume: String,
    pub view: [f64; 3],
    /// `local` or e.g. `throttle 100MB/s`.
    pub device: String,
    pub runs: usize,
    pub conventional_s: Summary,
    pub program_s: Summary,
    pub data_s: Summary,
    /// The paper's optimal bound per run: data's first-brick read time plus the larger of the
    /// memory-resident render time and the time to load the remaining bricks (the conventional
    /// run's render time, and its load time less that first brick, from the same round).
    pub bound_s: Summary,
    /// Medians of per-run ratios.
    pub data_over_bound: f64,
    pub data_over_conventional: f64,
    pub program_over_data: f64,
    /// Medians of the conventional run's parts.
    pub load_s: f64,
    pub render_s: f64,
    pub first_read_s: f64,
    pub bytes: u64,
}

/// What `bench e2e` measures.
#[derive(Clone, Debug, PartialEq)]
pub struct E2eOptions {
    /// Rounds per configuration (each round runs every mode once, cold; at least 1).
    pub runs: usize,
    /// Directory for the benchmark stores (created; stores are reused between runs).
    pub dir: PathBuf,
    /// Benchmark volumes (see [`crate::datasets`]).
    pub volumes: Vec<String>,
    pub views: Vec<[f64; 3]>,
    /// An emulated slow device of this many bytes per second for a second set of runs.
    pub throttle: Option<u64>,
    /// Image size (square).
    pub size: u32,
    /// The shared data directory (default: located, see [`DataDir::locate`]).
    pub data: Option<PathBuf>,
    /// Also write the rows as JSON here.
    pub json: Option<PathBuf>,
}

impl E2eOptions {
    /// The command line that runs this benchmark.
    pub fn command(&self) -> String {
        format!(
            "brickcast bench e2e --runs {} --volumes {} --views '{}' --throttle {} --size {}",
            self.runs,
            self.volumes.join(","),
            self.views
                .iter()
                .map(|v| view(*v))
                .collect::<Vec<_>>()
                .join(";"),
            self.throttle.map_or("none".into(), bytes_name),
            self.size
        )
    }
}

/// Runs `bench e2e`, printing a table to `out` (and the rows as JSON to `opts.json`). Store
/// preparation stops when `cancel` is set.
pub fn run(
    opts: &E2eOptions,
    out: &mut dyn Write,
    cancel: &AtomicBool,
) -> Result<Vec<E2eRow>, BenchError> {
    if let Some(p) = &opts.json {
        output::check_output(p, "rows")?;
    }
    let data = DataDir::locate(opts.data.as_deref())?;
    // Every volume must exist before anything is measured.
    for name in &opts.volumes {
        datasets::source(name, data.as_ref())?;
    }
    std::fs::create_dir_all(&opts.dir).map_err(BenchError::io(&opts.dir))?;
    let mut devices = vec![("local".to_string(), IoOptions::default())];
    if let Some(bps) = opts.throttle {
        devices.push((
            throttle_name(bps),
            IoOptions {
                throttle: Some(bps),
                ..IoOptions::default()
            },
        ));
    }
    let p = |out: &mut dyn Write, line: String| writeln!(out, "{line}").map_err(BenchError::Print);
    p(
        out,
        format!("machine: {}", crate::machine::machine_description()),
    )?;
    p(out, format!("command: {}", opts.command()))?;
    p(
        out,
        format!(
            "cold: before every render the store is fsynced and evicted from the page cache \
             (posix_fadvise DONTNEED, checked with mincore); stores live in {} (the local disk; fresh files are also cached by the host, so local reads run near memory speed)",
            opts.dir.display()
        ),
    )?;
    p(
        out,
        format!(
            "times: median (min–max) seconds over {} rounds; ratios are medians of per-round ratios",
            opts.runs
        ),
    )?;
    let mut base = RenderOptions::default();
    base.frame.camera.width = opts.size;
    base.frame.camera.height = opts.size;
    p(
        out,
        format!(
            "{:<12} {:>9} {:>20} {:>22} {:>22} {:>22} {:>22} {:>8} {:>8} {:>8}",
            "volume",
            "view",
            "device",
            "conventional",
            "program",
            "data",
            "bound",
            "data/bnd",
            "data/cnv",
            "prog/dat"
        ),
    )?;
    let mut rows = Vec::new();
    for name in &opts.volumes {
        let path = datasets::prepare_store(name, DEFAULT_BRICK, &opts.dir, data.as_ref(), cancel)?;
        for &v in &opts.views {
            for (dev, io) in &devices {
                let r = bench_e2e(name, &path, v, dev, io, opts.runs, &base)?;
                p(
                    out,
                    format!(
                        "{:<12} {:>9} {:>20} {:>22} {:>22} {:>22} {:>22} {:>8.3} {:>8.3} {:>8.3}",
                        name,
                        view(v),
                        dev,
                        secs(&r.conventional_s),
                        secs(&r.program_s),
                        secs(&r.data_s),
                        secs(&r.bound_s),
                        r.data_over_bound,
                        r.data_over_conventional,
                        r.program_over_data
                    ),
                )?;
                rows.push(r);
            }
        }
    }
    if let Some(p) = &opts.json {
        output::write_json(p, &rows)?;
    }
    Ok(rows)
}

/// Renders `path` cold with each mode, `runs` rounds (modes interleaved within a round, their
/// order rotated per round), and summarises. `io` gives the device emulation (its `cold` is
/// forced on).
pub fn bench_e2e(
    name: &str,
    path: &Path,
    view: [f64; 3],
    device: &str,
    io: &IoOptions,
    runs: usize,
    base: &RenderOptions,
) -> Result<E2eRow, BenchError> {
    let io = IoOptions {
        cold: true,
        ..io.clone()
    };
    let mut conv = Vec::new();
    let mut prog = Vec::new();
    let mut data = Vec::new();
    let mut bound = Vec::new();
    let (mut r_do_b, mut r_do_c, mut r_po_d) = (Vec::new(), Vec::new(), Vec::new());
    let (mut loads, mut renders, mut firsts) = (Vec::new(), Vec::new(), Vec::new());
    let mut bytes = 0;
    for round in 0..runs {
        // Rotate the mode order per round so drift does not favour one mode.
        const MODES: [Mode; 3] = [Mode::Conventional, Mode::Program, Mode::Data];
        let mut stats: [RenderStats; 3] = Default::default();
        for i in (0..3).map(|i| (i + round) % 3) {
            let mut opts = base.clone();
            opts.frame.mode = MODES[i];
            opts.frame.camera.view = view;
            let started = Instant::now();
            let (store, _) = open_store(path, &io)?;
            let (_, s) = render(&store, &opts, started)?;
            bytes = s.bytes_read;
            stats[i] = s;
        }
        let [c, p, d] = &stats;
        // Remaining load: the conventional (large sequential reads) load time less one brick.
        let b = d.first_read_s + c.render_s.max(c.load_s - d.first_read_s);
        conv.push(c.total_s);
        prog.push(p.total_s);
        data.push(d.total_s);
        bound.push(b);
        r_do_b.push(d.total_s / b);
        r_do_c.push(d.total_s / c.total_s);
        r_po_d.push(p.total_s / d.total_s);
        loads.push(c.load_s);
        renders.push(c.render_s);
        firsts.push(d.first_read_s);
    }
    let median = crate::summary::median;
    Ok(E2eRow {
        volume: name.into(),
        view,
        device: device.into(),
        runs,
        conventional_s: Summary::of(&conv),
        program_s: Summary::of(&prog),
        data_s: Summary::of(&data),
        bound_s: Summary::of(&bound),
        data_over_bound: median(&r_do_b),
        data_over_conventional: median(&r_do_c),
        program_over_data: median(&r_po_d),
        load_s: median(&loads),
        render_s: median(&renders),
        first_read_s: median(&firsts),
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_every_view_and_device() {
        let d = tempfile::tempdir().unwrap();
        let json = d.path().join("rows.json");
        let opts = E2eOptions {
            runs: 2,
            dir: d.path().join("stores"),
            volumes: vec!["phantom24".into()],
            views: vec![[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]],
            throttle: Some(1 << 30),
            size: 16,
            data: None,
            json: Some(json.clone()),
        };
        assert_eq!(
            opts.command(),
            "brickcast bench e2e --runs 2 --volumes phantom24 --views '0,0,1;1,1,1' --throttle 1GiB --size 16"
        );
        let mut out = Vec::new();
        let rows = run(&opts, &mut out, &AtomicBool::new(false)).unwrap();
        let devices: Vec<&str> = rows.iter().map(|r| r.device.as_str()).collect();
        assert_eq!(
            devices,
            ["local", "throttle 1GiB/s", "local", "throttle 1GiB/s"]
        );
        for r in &rows {
            assert_eq!(r.conventional_s.runs, 2);
            assert!(r.bytes > 0 && r.data_s.median > 0.0 && r.bound_s.median > 0.0);
        }
        assert!(d.path().join("stores/phantom24.bcs").is_file());
        let back: Vec<E2eRow> =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(back.len(), 4);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(
            text.lines().filter(|l| l.starts_with("phantom24")).count(),
            4
        );
    }

    #[test]
    fn an_unknown_volume_fails_before_anything_is_written() {
        let d = tempfile::tempdir().unwrap();
        let opts = E2eOptions {
            runs: 1,
            dir: d.path().join("stores"),
            volumes: vec!["phantom8".into(), "nosuch".into()],
            views: vec![[0.0, 0.0, 1.0]],
            throttle: None,
            size: 8,
            data: None,
            json: None,
        };
        let e = run(&opts, &mut Vec::new(), &AtomicBool::new(false))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nosuch"), "{e}");
        assert!(!d.path().join("stores").exists());
    }
}
