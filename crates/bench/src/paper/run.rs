//! Measuring every table of `bench paper` (each printed as it runs).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_exec::{IoOptions, Mode, PrefetchOrder, RenderOptions};
use brickcast_render::{Camera, Simd};
use brickcast_store::{WriteOptions, DEFAULT_BRICK};

use super::measure::{cold_render, load_pass};
use super::plan::{budget_name, Plan, THROTTLE_BPS, V001, V111};
use super::results::{BudgetRow, GroupRow, LoadRow, Results, StrideRow};
use super::variants::{bench_variants, VariantRow};
use crate::datasets::{self, DataDir};
use crate::e2e::bench_e2e;
use crate::format::{mib, ratio as fr, secs as fs, throttle_name, view as fmt_view};
use crate::kernel::brick_in_memory;
use crate::summary::median;
use crate::{BenchError, Summary};

/// How cold reads are made cold, for the report.
pub(crate) const COLD_NOTE: &str =
    "before every cold measurement the store file is fsynced and evicted from \
    the guest page cache with posix_fadvise(POSIX_FADV_DONTNEED), and residency is checked \
    with mincore; the VM's host still caches recently written files, so \"local\" cold reads \
    run at several GB/s, far above a physical disk";

/// One measuring run: its plan, its stores and where it prints.
pub(crate) struct Run<'a> {
    pub plan: Plan,
    pub runs: usize,
    pub dir: PathBuf,
    pub data: Option<DataDir>,
    pub cancel: &'a AtomicBool,
    pub out: &'a mut dyn Write,
}

/// The I/O of the local device, or of the emulated slow one.
fn device(throttled: bool) -> (String, IoOptions) {
    if throttled {
        (
            throttle_name(THROTTLE_BPS),
            IoOptions {
                throttle: Some(THROTTLE_BPS),
                ..IoOptions::default()
            },
        )
    } else {
        ("local".into(), IoOptions::default())
    }
}

impl Run<'_> {
    fn say(&mut self, line: String) -> Result<(), BenchError> {
        writeln!(self.out, "{line}").map_err(BenchError::Print)
    }

    fn store(&self, name: &str, brick: u32) -> Result<PathBuf, BenchError> {
        datasets::prepare_store(name, brick, &self.dir, self.data.as_ref(), self.cancel)
    }

    /// Measures every table; `command`, `machine` and `storage` describe the run.
    pub fn measure(
        mut self,
        command: String,
        machine: String,
        storage: String,
    ) -> Result<Results, BenchError> {
        let wall = Instant::now();
        let table1 = self.table1()?;
        let table2 = self.table2()?;
        let table3_4 = self.table3_4()?;
        let table5 = self.table5()?;
        let table6 = self.table6()?;
        let wall_s = wall.elapsed().as_secs_f64();
        self.say(format!("\nbenchmark wall time: {wall_s:.0} s"))?;
        Ok(Results {
            cold: COLD_NOTE.into(),
            command,
            machine,
            packet_kernel: Some(Simd::Auto.resolve().name().into()),
            plan: Some(self.plan),
            runs: self.runs,
            storage,
            table1,
            table2,
            table3_4,
            table5,
            table6,
            throttle_bytes_per_s: THROTTLE_BPS,
            wall_s,
        })
    }

    fn table1(&mut self) -> Result<Vec<VariantRow>, BenchError> {
        self.say(format!(
            "\n== Table 1: kernel optimisations (memory-resident, 1 thread, {0}x{0}) ==",
            self.plan.t1_size
        ))?;
        let mut rows = Vec::new();
        for name in self.plan.t1_volumes.clone() {
            let mut src = datasets::source(&name, self.data.as_ref())?;
            let store = brick_in_memory(&name, &mut *src, WriteOptions::default())?;
            let base = RenderOptions::default();
            let size = self.plan.t1_size;
            for r in bench_variants(&name, &store, &[V001, V111], size, 1, self.runs, &base)? {
                for c in &r.cases {
                    self.say(format!(
                        "{:<11} {:>6} {:<52} {} s  x{} of default",
                        r.volume,
                        fmt_view(r.view),
                        c.name,
                        fs(&c.seconds),
                        fr(&c.over_default)
                    ))?;
                }
                rows.push(r);
            }
        }
        Ok(rows)
    }

    fn table2(&mut self) -> Result<Vec<LoadRow>, BenchError> {
        self.say(
            "\n== Table 2: cold load pass per brick size (one reader, front-to-back order) =="
                .into(),
        )?;
        let mut rows = Vec::new();
        for (name, throttled) in self.plan.t2_cases.clone() {
            let (dev, io) = device(throttled);
            let paths = self
                .plan
                .t2_bricks
                .iter()
                .map(|&k| self.store(&name, k).map(|p| (k, p)))
                .collect::<Result<Vec<_>, _>>()?;
            for (k, path) in &paths {
                for v in self.plan.t2_views.clone() {
                    let row = self.load_row(&name, &dev, &io, *k, path, v)?;
                    self.say(format!(
                        "{:<11} {:<17} K={:<4} {:>12} total {} s  start-up {} s  ({} reads, {:.1} MiB, {:.1}% resident after evict)",
                        row.volume,
                        row.device,
                        k,
                        fmt_view(v),
                        fs(&row.total_s),
                        fs(&row.first_s),
                        row.reads,
                        mib(row.bytes),
                        row.resident_after_percent
                    ))?;
                    rows.push(row);
                }
            }
        }
        Ok(rows)
    }

    fn load_row(
        &self,
        name: &str,
        dev: &str,
        io: &IoOptions,
        brick: u32,
        path: &Path,
        v: [f64; 3],
    ) -> Result<LoadRow, BenchError> {
        let cam = Camera {
            view: v,
            width: 512,
            height: 512,
            ..Camera::default()
        };
        let (mut tot, mut first) = (Vec::new(), Vec::new());
        let mut last = None;
        for _ in 0..self.runs.max(1) {
            let p = load_pass(path, &cam, PrefetchOrder::FrontToBack, io)?;
            tot.push(p.total_s);
            first.push(p.first_s);
            last = Some(p);
        }
        let (bytes, reads, resident) = last.map_or((0, 0, 0.0), |p| {
            (p.bytes, p.reads, p.resident_after_percent)
        });
        Ok(LoadRow {
            volume: name.into(),
            device: dev.into(),
            brick,
            view: v,
            total_s: Summary::of(&tot),
            first_s: Summary::of(&first),
            bytes,
            reads,
            resident_after_percent: resident,
        })
    }

    fn table3_4(&mut self) -> Result<Vec<StrideRow>, BenchError> {
        self.say("\n== Tables 3 and 4: conventional / program / data / bound, cold ==".into())?;
        let mut rows = Vec::new();
        for (name, also_throttled) in self.plan.t3_volumes.clone() {
            let path = self.store(&name, DEFAULT_BRICK)?;
            for stride in [1u32, 2] {
                let mut base = RenderOptions::default();
                base.frame.camera.width = self.plan.e2e_size / stride;
                base.frame.camera.height = self.plan.e2e_size / stride;
                for v in [V001, V111] {
                    let devs: &[bool] = if also_throttled {
                        &[false, true]
                    } else {
                        &[false]
                    };
                    for &th in devs {
                        let (dev, io) = device(th);
                        let r = bench_e2e(&name, &path, v, &dev, &io, self.runs, &base)?;
                        self.say(format!(
                            "{:<11} stride {} {:>6} {:<17} conv {}  prog {}  data {}  bound {}  data/conv {:.2} data/bound {:.2} prog/data {:.2}",
                            name,
                            stride,
                            fmt_view(v),
                            r.device,
                            fs(&r.conventional_s),
                            fs(&r.program_s),
                            fs(&r.data_s),
                            fs(&r.bound_s),
                            r.data_over_conventional,
                            r.data_over_bound,
                            r.program_over_data
                        ))?;
                        rows.push(StrideRow {
                            pixel_stride: stride,
                            row: r,
                        });
                    }
                }
            }
        }
        Ok(rows)
    }

    fn table5(&mut self) -> Result<Vec<GroupRow>, BenchError> {
        self.say("\n== Table 5: ray group size (data-driven, cold) ==".into())?;
        let groups = self.plan.t5_groups.clone();
        let size = self.plan.e2e_size;
        let mut rows = Vec::new();
        for (name, throttled) in self.plan.t5_cases.clone() {
            let (dev, io) = device(throttled);
            let path = self.store(&name, DEFAULT_BRICK)?;
            for v in [V001, V111] {
                let n = groups.len();
                let (mut times, mut stalls, mut busy) = (
                    vec![Vec::new(); n],
                    vec![Vec::new(); n],
                    vec![Vec::new(); n],
                );
                for round in 0..self.runs {
                    for gi in (0..n).map(|i| (i + round) % n) {
                        let mut opts = RenderOptions::default();
                        opts.frame.mode = Mode::Data;
                        opts.frame.camera.view = v;
                        opts.frame.camera.width = size;
                        opts.frame.camera.height = size;
                        opts.frame.group = groups[gi];
                        let s = cold_render(&path, &opts, &io)?;
                        times[gi].push(s.total_s);
                        stalls[gi].push(s.stall_s);
                        busy[gi].push(s.render_busy_s);
                    }
                }
                for (gi, &g) in groups.iter().enumerate() {
                    let ratio: Vec<f64> = times[gi]
                        .iter()
                        .zip(&times[0])
                        .map(|(a, b)| a / b)
                        .collect();
                    let row = GroupRow {
                        volume: name.clone(),
                        device: dev.clone(),
                        view: v,
                        group: g,
                        group_pixels: size / g,
                        total_s: Summary::of(&times[gi]),
                        over_group1: Summary::of(&ratio),
                        stall_s: median(&stalls[gi]),
                        render_busy_s: median(&busy[gi]),
                    };
                    self.say(format!(
                        "{:<11} {:<17} {:>6} group {:>2} ({:>3}x{:<3} px) total {} s  x{} of group 1  stall {:.3} s",
                        row.volume,
                        row.device,
                        fmt_view(v),
                        g,
                        row.group_pixels,
                        row.group_pixels,
                        fs(&row.total_s),
                        fr(&row.over_group1),
                        row.stall_s
                    ))?;
                    rows.push(row);
                }
            }
        }
        Ok(rows)
    }

    fn table6(&mut self) -> Result<Vec<BudgetRow>, BenchError> {
        self.say(
            "\n== Table 6: out-of-core, memory budgets (data-driven, front-to-back, cold) =="
                .into(),
        )?;
        let volume = self.plan.t6_volume.clone();
        let budgets = self.plan.t6_budgets.clone();
        let size = self.plan.e2e_size;
        let path = self.store(&volume, DEFAULT_BRICK)?;
        let local = IoOptions::default();
        let mut rows = Vec::new();
        for v in [V001, V111] {
            let n = budgets.len();
            let mut times = vec![Vec::new(); n];
            let (mut peak, mut read, mut reread) = (vec![0u64; n], vec![0u64; n], vec![0u64; n]);
            for round in 0..self.runs {
                for bi in (0..n).map(|i| (i + round) % n) {
                    let mut opts = RenderOptions::default();
                    opts.frame.mode = Mode::Data;
                    opts.frame.prefetch = PrefetchOrder::FrontToBack;
                    opts.frame.camera.view = v;
                    opts.frame.camera.width = size;
                    opts.frame.camera.height = size;
                    opts.session.memory = budgets[bi];
                    let s = cold_render(&path, &opts, &local)?;
                    times[bi].push(s.total_s);
                    peak[bi] = peak[bi].max(s.peak_brick_bytes);
                    read[bi] = s.bytes_read;
                    reread[bi] = s.bricks_reread;
                }
            }
            // The last budget is the reference (unbounded in the full plan).
            let reference = n.saturating_sub(1);
            for bi in 0..n {
                let ratio: Vec<f64> = times[bi]
                    .iter()
                    .zip(&times[reference])
                    .map(|(a, b)| a / b)
                    .collect();
                let row = BudgetRow {
                    volume: volume.clone(),
                    view: v,
                    budget: budgets[bi],
                    total_s: Summary::of(&times[bi]),
                    over_unbounded: Summary::of(&ratio),
                    peak_brick_bytes: peak[bi],
                    bytes_read: read[bi],
                    bricks_reread: reread[bi],
                };
                self.say(format!(
                    "{:<11} {:>6} budget {:>10} total {} s  x{} of unbounded  peak {:.1} MiB  read {:.1} MiB  re-read {}",
                    row.volume,
                    fmt_view(v),
                    budget_name(row.budget),
                    fs(&row.total_s),
                    fr(&row.over_unbounded),
                    mib(row.peak_brick_bytes),
                    mib(row.bytes_read),
                    row.bricks_reread
                ))?;
                rows.push(row);
            }
        }
        Ok(rows)
    }
}
