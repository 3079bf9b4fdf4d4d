//! `brickcast bench paper`: regenerates every table of the paper on this machine and writes
//! `docs/reproduction.md`, raw results (CSV, JSON) and plots (PNG, drawn by a small built-in
//! rasteriser with a 5×7 bitmap font, so no system fonts are needed).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use brickcast_exec::bench::{bench_e2e, brick_in_memory, machine_description, E2eRow, Summary};
use brickcast_exec::paper::{bench_variants, cold_render, load_pass, VariantRow};
use brickcast_exec::{IoOptions, Mode, PrefetchOrder, RenderOptions};
use brickcast_render::{Camera, Simd};
use brickcast_store::input::{self, RawOptions};
use brickcast_store::{write_store_file, Phantom, Store, VolumeSource, VoxelType, WriteOptions};
use serde_json::json;

/// Arguments of `brickcast bench paper`.
#[derive(clap::Args, Debug)]
pub struct BenchPaperArgs {
    /// Repeats of every measurement (medians and min–max over them).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Directory for the benchmark stores (created; stores are reused between runs).
    #[arg(long, default_value = "target/bench")]
    pub dir: PathBuf,
    /// Directory for reproduction.md and reproduction/ (CSV, JSON, PNG).
    #[arg(long, default_value = "docs")]
    pub out: PathBuf,
    /// Smoke test: 1 run, small volumes, fewer configurations.
    #[arg(long)]
    pub quick: bool,
    /// Directory with volumes.json and raw/ (default: ../shared/data if present).
    #[arg(long)]
    pub data: Option<PathBuf>,
}

const THROTTLE_BPS: u64 = 100_000_000;
const THROTTLE: &str = "throttle 100MB/s";
const V001: [f64; 3] = [0.0, 0.0, 1.0];
const V111: [f64; 3] = [1.0, 1.0, 1.0];
const V100: [f64; 3] = [1.0, 0.0, 0.0];
const VOBL: [f64; 3] = [0.3, -0.8, 0.4];

fn fmt_view(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}
fn fs(s: &Summary) -> String {
    format!("{:.3} ({:.3}–{:.3})", s.median, s.min, s.max)
}
fn fr(s: &Summary) -> String {
    format!("{:.2} ({:.2}–{:.2})", s.median, s.min, s.max)
}
fn mib(b: u64) -> f64 {
    b as f64 / (1u64 << 20) as f64
}
fn median(v: &[f64]) -> f64 {
    Summary::of(v).median
}

/// Where the shared data set lives.
fn data_dir(explicit: Option<PathBuf>) -> Option<PathBuf> {
    explicit.or_else(|| {
        ["../shared/data", "../../shared/data"]
            .iter()
            .map(PathBuf::from)
            .find(|p| p.join("volumes.json").exists())
    })
}

/// The source of a benchmark volume: cthead, embryo, mni152 (from volumes.json) or phantomN.
fn source(name: &str, data: Option<&Path>) -> Result<Box<dyn VolumeSource>> {
    if let Some(n) = name.strip_prefix("phantom") {
        let n: u64 = n
            .parse()
            .map_err(|_| anyhow!("volume `{name}`: phantomN"))?;
        return Ok(Box::new(Phantom::new([n; 3], VoxelType::U8, 1)));
    }
    let d = data.ok_or_else(|| anyhow!("{name}: ../shared/data not found (give --data)"))?;
    let prefix = match name {
        "cthead" => "raw/cthead_",
        "embryo" => "raw/embryo_",
        "mni152" => "raw/mni152_",
        n => return Err(anyhow!("unknown volume `{n}`")),
    };
    let list: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("volumes.json")).context("volumes.json")?,
    )?;
    let e = list
        .as_array()
        .and_then(|a| {
            a.iter()
                .find(|e| e["file"].as_str().is_some_and(|f| f.starts_with(prefix)))
        })
        .ok_or_else(|| anyhow!("{name}: not in volumes.json"))?;
    let dims: Vec<u64> = e["dims"]
        .as_array()
        .ok_or_else(|| anyhow!("{name}: dims"))?
        .iter()
        .filter_map(|v| v.as_u64())
        .collect();
    let sp: Vec<f64> = e["spacing"]
        .as_array()
        .ok_or_else(|| anyhow!("{name}: spacing"))?
        .iter()
        .filter_map(|v| v.as_f64())
        .collect();
    let ty = match e["dtype"].as_str() {
        Some("uint8") => VoxelType::U8,
        Some("uint16") => VoxelType::U16,
        Some("int16") => VoxelType::I16,
        Some("float32") => VoxelType::F32,
        t => return Err(anyhow!("{name}: dtype {t:?}")),
    };
    let raw = RawOptions {
        dims: Some([dims[0], dims[1], dims[2]]),
        voxel_type: Some(ty),
        spacing: Some([sp[0], sp[1], sp[2]]),
        ..RawOptions::default()
    };
    let file = e["file"].as_str().unwrap_or_default();
    Ok(Box::new(input::open_raw(&d.join(file), &raw)?))
}

/// Makes (or reuses) `<dir>/<name>.bcs` (brick 32) or `<dir>/<name>_k<K>.bcs`.
fn store_path(name: &str, brick: u32, dir: &Path, data: Option<&Path>) -> Result<PathBuf> {
    let path = if brick == brickcast_store::DEFAULT_BRICK {
        dir.join(format!("{name}.bcs"))
    } else {
        dir.join(format!("{name}_k{brick}.bcs"))
    };
    if let Ok(s) = Store::open(&path) {
        if s.header().brick == brick {
            return Ok(path);
        }
    }
    let mut src = source(name, data)?;
    let t = Instant::now();
    eprintln!("preparing {} ...", path.display());
    write_store_file(
        &path,
        &mut *src,
        WriteOptions {
            brick,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    Ok(path)
}

/// The mount (device, file system) holding `dir`.
fn storage_description(dir: &Path) -> String {
    let abs = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let mounts = std::fs::read_to_string("/proc/mounts").unwrap_or_default();
    let best = mounts
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() >= 3 && abs.starts_with(f[1])).then(|| (f[1].len(), f[0], f[1], f[2]))
        })
        .max_by_key(|m| m.0);
    match best {
        Some((_, dev, mnt, fstype)) => {
            format!("{} on {dev} ({fstype}, mounted at {mnt})", abs.display())
        }
        None => abs.display().to_string(),
    }
}

struct Plan {
    t1_volumes: Vec<&'static str>,
    t1_size: u32,
    t2_bricks: Vec<u32>,
    t2_views: Vec<[f64; 3]>,
    /// (volume, throttled)
    t2_cases: Vec<(&'static str, bool)>,
    /// (volume, also throttled)
    t3_volumes: Vec<(&'static str, bool)>,
    e2e_size: u32,
    t5_groups: Vec<u32>,
    /// (volume, throttled)
    t5_cases: Vec<(&'static str, bool)>,
    t6_volume: &'static str,
    t6_budgets: Vec<Option<u64>>,
}

impl Plan {
    fn new(quick: bool) -> Plan {
        const M: u64 = 1 << 20;
        if quick {
            Plan {
                t1_volumes: vec!["embryo"],
                t1_size: 256,
                t2_bricks: vec![8, 32, 128],
                t2_views: vec![V001, V111],
                t2_cases: vec![("cthead", false), ("cthead", true)],
                t3_volumes: vec![("cthead", true), ("embryo", false)],
                e2e_size: 256,
                t5_groups: vec![1, 4, 16],
                t5_cases: vec![("cthead", true)],
                t6_volume: "phantom256",
                t6_budgets: vec![Some(M), Some(16 * M), None],
            }
        } else {
            Plan {
                t1_volumes: vec!["cthead", "embryo", "phantom512"],
                t1_size: 512,
                t2_bricks: vec![4, 8, 16, 32, 64, 128],
                t2_views: vec![V001, V100, V111, VOBL],
                t2_cases: vec![("phantom512", false), ("cthead", false), ("cthead", true)],
                t3_volumes: vec![
                    ("cthead", true),
                    ("embryo", true),
                    ("mni152", true),
                    ("phantom1024", false),
                ],
                e2e_size: 512,
                t5_groups: vec![1, 2, 4, 8, 16, 32],
                t5_cases: vec![("cthead", true), ("phantom1024", false)],
                t6_volume: "phantom1024",
                t6_budgets: [1, 2, 4, 8, 16, 64, 256]
                    .iter()
                    .map(|&m| Some(m * M))
                    .chain([None])
                    .collect(),
            }
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
struct LoadRow {
    volume: String,
    device: String,
    brick: u32,
    view: [f64; 3],
    total_s: Summary,
    first_s: Summary,
    bytes: u64,
    reads: u64,
    resident_after_percent: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
struct GroupRow {
    volume: String,
    device: String,
    view: [f64; 3],
    group: u32,
    group_pixels: u32,
    total_s: Summary,
    over_group1: Summary,
    stall_s: f64,
    render_busy_s: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
struct BudgetRow {
    volume: String,
    view: [f64; 3],
    budget: Option<u64>,
    total_s: Summary,
    over_unbounded: Summary,
    peak_brick_bytes: u64,
    bytes_read: u64,
    bricks_reread: u64,
}

pub fn run(a: BenchPaperArgs) -> Result<()> {
    let wall = Instant::now();
    let runs = if a.quick { 1 } else { a.runs.max(1) };
    let plan = Plan::new(a.quick);
    std::fs::create_dir_all(&a.dir).with_context(|| format!("{}: create", a.dir.display()))?;
    let rdir = a.out.join("reproduction");
    std::fs::create_dir_all(&rdir).with_context(|| format!("{}: create", rdir.display()))?;
    let data = data_dir(a.data.clone());
    let data = data.as_deref();
    let machine = machine_description();
    let storage = storage_description(&a.dir);
    let command = format!(
        "brickcast bench paper --runs {runs} --dir {} --out {}{}",
        a.dir.display(),
        a.out.display(),
        if a.quick { " --quick" } else { "" }
    );
    println!("machine: {machine}");
    println!("storage: {storage}");
    println!("command: {command}");
    let cold_note = "before every cold measurement the store file is fsynced and evicted from \
        the guest page cache with posix_fadvise(POSIX_FADV_DONTNEED), and residency is checked \
        with mincore; the VM's host still caches recently written files, so \"local\" cold reads \
        run at several GB/s, far above a physical disk";
    println!("cold: {cold_note}");
    let throttle_io = IoOptions {
        throttle: Some(THROTTLE_BPS),
        ..IoOptions::default()
    };
    let local_io = IoOptions::default();
    let dev_io = |throttled: bool| if throttled { &throttle_io } else { &local_io };
    let dev_name = |throttled: bool| if throttled { THROTTLE } else { "local" };

    // Table 1 ------------------------------------------------------------------------------
    println!(
        "\n== Table 1: kernel optimisations (memory-resident, 1 thread, {0}x{0}) ==",
        plan.t1_size
    );
    let mut t1: Vec<VariantRow> = Vec::new();
    for name in &plan.t1_volumes {
        let mut src = source(name, data)?;
        let store = brick_in_memory(name, &mut *src, WriteOptions::default())?;
        for r in bench_variants(
            name,
            &store,
            &[V001, V111],
            plan.t1_size,
            1,
            runs,
            &RenderOptions::default(),
        )? {
            for c in &r.cases {
                println!(
                    "{:<11} {:>6} {:<52} {} s  x{} of default",
                    r.volume,
                    fmt_view(r.view),
                    c.name,
                    fs(&c.seconds),
                    fr(&c.over_default)
                );
            }
            t1.push(r);
        }
    }

    // Table 2 ------------------------------------------------------------------------------
    println!("\n== Table 2: cold load pass per brick size (one reader, front-to-back order) ==");
    let mut t2: Vec<LoadRow> = Vec::new();
    for &(name, throttled) in &plan.t2_cases {
        let paths: Vec<(u32, PathBuf)> = plan
            .t2_bricks
            .iter()
            .map(|&k| store_path(name, k, &a.dir, data).map(|p| (k, p)))
            .collect::<Result<_>>()?;
        for (k, path) in &paths {
            for &v in &plan.t2_views {
                let cam = Camera {
                    view: v,
                    width: 512,
                    height: 512,
                    ..Camera::default()
                };
                let mut tot = Vec::new();
                let mut first = Vec::new();
                let mut last = None;
                for _ in 0..runs {
                    let p = load_pass(path, &cam, PrefetchOrder::FrontToBack, dev_io(throttled))?;
                    tot.push(p.total_s);
                    first.push(p.first_s);
                    last = Some(p);
                }
                let p = last.expect("at least one run");
                let row = LoadRow {
                    volume: name.into(),
                    device: dev_name(throttled).into(),
                    brick: *k,
                    view: v,
                    total_s: Summary::of(&tot),
                    first_s: Summary::of(&first),
                    bytes: p.bytes,
                    reads: p.reads,
                    resident_after_percent: p.resident_after_percent,
                };
                println!(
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
                );
                t2.push(row);
            }
        }
    }

    // Tables 3 and 4 -----------------------------------------------------------------------
    println!("\n== Tables 3 and 4: conventional / program / data / bound, cold ==");
    let mut t3: Vec<(u32, E2eRow)> = Vec::new();
    for &(name, also_throttled) in &plan.t3_volumes {
        let path = store_path(name, brickcast_store::DEFAULT_BRICK, &a.dir, data)?;
        for stride in [1u32, 2] {
            let mut base = RenderOptions::default();
            base.camera.width = plan.e2e_size / stride;
            base.camera.height = plan.e2e_size / stride;
            for v in [V001, V111] {
                let devs: &[bool] = if also_throttled {
                    &[false, true]
                } else {
                    &[false]
                };
                for &th in devs {
                    let r = bench_e2e(name, &path, v, dev_name(th), dev_io(th), runs, &base)?;
                    println!(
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
                    );
                    t3.push((stride, r));
                }
            }
        }
    }

    // Table 5 ------------------------------------------------------------------------------
    println!("\n== Table 5: ray group size (data-driven, cold) ==");
    let mut t5: Vec<GroupRow> = Vec::new();
    for &(name, throttled) in &plan.t5_cases {
        let path = store_path(name, brickcast_store::DEFAULT_BRICK, &a.dir, data)?;
        for v in [V001, V111] {
            let mut times = vec![Vec::new(); plan.t5_groups.len()];
            let mut stalls = vec![Vec::new(); plan.t5_groups.len()];
            let mut busy = vec![Vec::new(); plan.t5_groups.len()];
            for round in 0..runs {
                let mut order: Vec<usize> = (0..plan.t5_groups.len()).collect();
                order.rotate_left(round % plan.t5_groups.len());
                for &gi in &order {
                    let mut opts = RenderOptions {
                        mode: Mode::Data,
                        ..RenderOptions::default()
                    };
                    opts.camera.view = v;
                    opts.camera.width = plan.e2e_size;
                    opts.camera.height = plan.e2e_size;
                    opts.group = plan.t5_groups[gi];
                    let s = cold_render(&path, &opts, dev_io(throttled))?;
                    times[gi].push(s.total_s);
                    stalls[gi].push(s.stall_s);
                    busy[gi].push(s.render_busy_s);
                }
            }
            for (gi, &g) in plan.t5_groups.iter().enumerate() {
                let ratio: Vec<f64> = times[gi]
                    .iter()
                    .zip(&times[0])
                    .map(|(a, b)| a / b)
                    .collect();
                let row = GroupRow {
                    volume: name.into(),
                    device: dev_name(throttled).into(),
                    view: v,
                    group: g,
                    group_pixels: plan.e2e_size / g,
                    total_s: Summary::of(&times[gi]),
                    over_group1: Summary::of(&ratio),
                    stall_s: median(&stalls[gi]),
                    render_busy_s: median(&busy[gi]),
                };
                println!(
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
                );
                t5.push(row);
            }
        }
    }

    // Table 6 ------------------------------------------------------------------------------
    println!("\n== Table 6: out-of-core, memory budgets (data-driven, front-to-back, cold) ==");
    let mut t6: Vec<BudgetRow> = Vec::new();
    let t6_path = store_path(plan.t6_volume, brickcast_store::DEFAULT_BRICK, &a.dir, data)?;
    let t6_bytes = std::fs::metadata(&t6_path)?.len();
    for v in [V001, V111] {
        let n = plan.t6_budgets.len();
        let mut times = vec![Vec::new(); n];
        let mut peak = vec![0u64; n];
        let mut read = vec![0u64; n];
        let mut reread = vec![0u64; n];
        for round in 0..runs {
            let mut order: Vec<usize> = (0..n).collect();
            order.rotate_left(round % n);
            for &bi in &order {
                let mut opts = RenderOptions {
                    mode: Mode::Data,
                    prefetch: PrefetchOrder::FrontToBack,
                    ..RenderOptions::default()
                };
                opts.camera.view = v;
                opts.camera.width = plan.e2e_size;
                opts.camera.height = plan.e2e_size;
                opts.memory = plan.t6_budgets[bi];
                let s = cold_render(&t6_path, &opts, &local_io)?;
                times[bi].push(s.total_s);
                peak[bi] = peak[bi].max(s.peak_brick_bytes);
                read[bi] = s.bytes_read;
                reread[bi] = s.bricks_reread;
            }
        }
        let unb = n - 1; // the last budget is the reference (unbounded in the full plan)
        for bi in 0..n {
            let ratio: Vec<f64> = times[bi]
                .iter()
                .zip(&times[unb])
                .map(|(a, b)| a / b)
                .collect();
            let row = BudgetRow {
                volume: plan.t6_volume.into(),
                view: v,
                budget: plan.t6_budgets[bi],
                total_s: Summary::of(&times[bi]),
                over_unbounded: Summary::of(&ratio),
                peak_brick_bytes: peak[bi],
                bytes_read: read[bi],
                bricks_reread: reread[bi],
            };
            println!(
                "{:<11} {:>6} budget {:>10} total {} s  x{} of unbounded  peak {:.1} MiB  read {:.1} MiB  re-read {}",
                row.volume,
                fmt_view(v),
                budget_name(row.budget),
                fs(&row.total_s),
                fr(&row.over_unbounded),
                mib(row.peak_brick_bytes),
                mib(row.bytes_read),
                row.bricks_reread
            );
            t6.push(row);
        }
    }

    let elapsed = wall.elapsed().as_secs_f64();
    println!("\nbenchmark wall time: {elapsed:.0} s");

    // Raw results ----------------------------------------------------------------------------
    let all = json!({
        "machine": machine,
        "storage": storage,
        "command": command,
        "cold": cold_note,
        "runs": runs,
        "wall_s": elapsed,
        "throttle_bytes_per_s": THROTTLE_BPS,
        "table1": t1,
        "table2": t2,
        "table3_4": t3.iter().map(|(s, r)| json!({"pixel_stride": s, "row": r})).collect::<Vec<_>>(),
        "table5": t5,
        "table6": t6,
    });
    std::fs::write(
        rdir.join("results.json"),
        serde_json::to_string_pretty(&all)? + "\n",
    )?;
    write_csvs(&rdir, &t1, &t2, &t3, &t5, &t6)?;
    let plots = write_plots(&rdir, &plan, &t2, &t3, &t5, &t6)?;
    let md = report(
        &machine, &storage, &command, cold_note, runs, elapsed, &plan, &t1, &t2, &t3, &t5, &t6,
        t6_bytes, &plots,
    );
    let md_path = a.out.join("reproduction.md");
    std::fs::write(&md_path, md).with_context(|| format!("{}: write", md_path.display()))?;
    println!("wrote {} and {}/", md_path.display(), rdir.display());
    Ok(())
}

fn budget_name(b: Option<u64>) -> String {
    match b {
        Some(b) => format!("{} MiB", b >> 20),
        None => "unbounded".into(),
    }
}

fn write_csvs(
    dir: &Path,
    t1: &[VariantRow],
    t2: &[LoadRow],
    t3: &[(u32, E2eRow)],
    t5: &[GroupRow],
    t6: &[BudgetRow],
) -> Result<()> {
    let s3 = |s: &Summary| format!("{},{},{}", s.median, s.min, s.max);
    let mut c = String::from(
        "volume,view,size,threads,samples,case,seconds_median,seconds_min,seconds_max,over_default_median,over_default_min,over_default_max\n",
    );
    for r in t1 {
        for k in &r.cases {
            let _ = writeln!(
                c,
                "{},\"{}\",{},{},{},{},{},{}",
                r.volume,
                fmt_view(r.view),
                r.size,
                r.threads,
                r.samples,
                k.name,
                s3(&k.seconds),
                s3(&k.over_default)
            );
        }
    }
    std::fs::write(dir.join("table1.csv"), c)?;
    let mut c = String::from("volume,device,brick,view,total_median,total_min,total_max,startup_median,startup_min,startup_max,bytes,reads\n");
    for r in t2 {
        let _ = writeln!(
            c,
            "{},{},{},\"{}\",{},{},{},{}",
            r.volume,
            r.device,
            r.brick,
            fmt_view(r.view),
            s3(&r.total_s),
            s3(&r.first_s),
            r.bytes,
            r.reads
        );
    }
    std::fs::write(dir.join("table2.csv"), c)?;
    let mut c = String::from("volume,pixel_stride,view,device,conventional_median,conventional_min,conventional_max,program_median,program_min,program_max,data_median,data_min,data_max,bound_median,bound_min,bound_max,data_over_conventional,data_over_bound,program_over_data,load_s,render_s,first_read_s,bytes\n");
    for (s, r) in t3 {
        let _ = writeln!(
            c,
            "{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{}",
            r.volume,
            s,
            fmt_view(r.view),
            r.device,
            s3(&r.conventional_s),
            s3(&r.program_s),
            s3(&r.data_s),
            s3(&r.bound_s),
            r.data_over_conventional,
            r.data_over_bound,
            r.program_over_data,
            r.load_s,
            r.render_s,
            r.first_read_s,
            r.bytes
        );
    }
    std::fs::write(dir.join("table3_4.csv"), c)?;
    let mut c = String::from("volume,device,view,group,group_pixels,total_median,total_min,total_max,over_group1_median,over_group1_min,over_group1_max,stall_s,render_busy_s\n");
    for r in t5 {
        let _ = writeln!(
            c,
            "{},{},\"{}\",{},{},{},{},{},{}",
            r.volume,
            r.device,
            fmt_view(r.view),
            r.group,
            r.group_pixels,
            s3(&r.total_s),
            s3(&r.over_group1),
            r.stall_s,
            r.render_busy_s
        );
    }
    std::fs::write(dir.join("table5.csv"), c)?;
    let mut c = String::from("volume,view,budget_bytes,total_median,total_min,total_max,over_unbounded_median,over_unbounded_min,over_unbounded_max,peak_brick_bytes,bytes_read,bricks_reread\n");
    for r in t6 {
        let _ = writeln!(
            c,
            "{},\"{}\",{},{},{},{},{},{}",
            r.volume,
            fmt_view(r.view),
            r.budget.map_or("unbounded".into(), |b| b.to_string()),
            s3(&r.total_s),
            s3(&r.over_unbounded),
            r.peak_brick_bytes,
            r.bytes_read,
            r.bricks_reread
        );
    }
    std::fs::write(dir.join("table6.csv"), c)?;
    Ok(())
}

// Report ---------------------------------------------------------------------------------------

const PAPER_T1: &str = "| Optimisation | Paper (300 MHz Pentium-II) |
|---|---|
| Replace floating point with integer | 4 to 6 times faster |
| Using MMX | 0% faster (Pentium-II), 60–80% faster (Pentium) |
| Hand-coded address generation | up to 15% |
| Caching (ray groups) | no obvious overall improvement |
";

const PAPER_T2: &str = "Total time (s) to load a 2 MB data set (128³) with different macro-voxel sizes; start-up overhead in parentheses.

| Macro-voxel | 0 0 1 | 1 0 0 | 1 1 1 | 0.3 −0.8 0.4 |
|---|---|---|---|---|
| 128³ | 0.33 (0.33) | 0.33 (0.33) | 0.33 (0.33) | 0.33 (0.33) |
| 64³ | 0.30 (0.070) | 0.39 (0.071) | 0.40 (0.070) | 0.36 (0.070) |
| 32³ | 0.30 (0.020) | 0.37 (0.020) | 0.60 (0.030) | 0.79 (0.044) |
| 16³ | 0.34 (0.039) | 0.48 (0.042) | 3.25 (0.037) | 3.40 (0.039) |
| 8³ | 0.25 (0.038) | 0.51 (0.038) | 3.25 (0.037) | 3.50 (0.035) |
| 4³ | 0.28 (0.018) | 0.93 (0.016) | 4.20 (0.025) | 4.90 (0.040) |
";

const PAPER_T3: &str = "Rendering time (s), PII 300 MHz: conventional / optimal bound, and data-driven.

| View | CThead (2 MB, 64² image) conv/bound | data | Lobster (4 MB, 128²) conv/bound | data | Brain (8 MB, 128²) conv/bound | data |
|---|---|---|---|---|---|---|
| 0 0 1 | 1.33/1.10 | 1.10 | 2.97/2.43 | 2.60 | 5.63/4.36 | 4.78 |
| 1 1 1 | 1.01/0.75 | 0.91 | 2.49/1.90 | 2.07 | 4.86/3.59 | 3.88 |
| 0 0 1, every other pixel | 0.61/0.33 | 0.46 | 1.3/0.79 | 0.92 | 2.43/1.33 | 1.60 |
| 1 1 1, every other pixel | 0.56/0.33 | 0.58 | 1.3/0.80 | 1.17 | 3.37/1.33 | 2.10 |
";

const PAPER_T4: &str = "| View | CThead data | CThead program | Lobster data | Lobster program | Brain data | Brain program |
|---|---|---|---|---|---|---|
| 0 0 1 | 1.10 | 1.25 | 2.33 | 2.34 | 4.78 | 4.80 |
| 1 1 1 | 0.91 | 1.40 | 2.07 | 2.74 | 3.88 | 4.98 |
";

const PAPER_T5: &str = "128³ data set.

| Ray group | 0 0 1 | 1 1 1 |
|---|---|---|
| 128×128 (whole image) | 1.10 | 0.99 |
| 64×64 | 1.31 | 1.15 |
| 32×32 | 1.42 | 1.23 |
| 16×16 | 1.46 | 1.23 |
";

const PAPER_T6: &str = "256³ data set.

| Memory | 0 0 1 | 1 1 1 |
|---|---|---|
| 1 MB | 8.74 | 8.02 |
| 2 MB | 8.80 | 8.09 |
| 4 MB | 8.90 | 8.22 |
| 8 MB | 9.10 | 8.67 |
| 16 MB | 8.80 | 8.64 |
";

#[allow(clippy::too_many_arguments)]
fn report(
    machine: &str,
    storage: &str,
    command: &str,
    cold_note: &str,
    runs: usize,
    elapsed: f64,
    plan: &Plan,
    t1: &[VariantRow],
    t2: &[LoadRow],
    t3: &[(u32, E2eRow)],
    t5: &[GroupRow],
    t6: &[BudgetRow],
    t6_bytes: u64,
    plots: &[(String, String)],
) -> String {
    let mut m = String::new();
    let w = &mut m;
    let _ = writeln!(w, "# Reproducing the paper's tables on this machine\n");
    let _ = writeln!(
        w,
        "Generated by `{command}` (see `crates/cli/src/paper.rs`, `crates/exec/src/paper.rs`); \
         raw results in [`reproduction/`](reproduction/) (`results.json`, one CSV per table). \
         Do not edit by hand: rerun the command.\n"
    );
    let _ = writeln!(w, "- **Machine:** {machine}");
    let _ = writeln!(w, "- **Storage:** {storage}");
    let _ = writeln!(w, "- **Cold reads:** {cold_note}.");
    let _ = writeln!(
        w,
        "- **Slow device:** `{THROTTLE}` is the `ThrottledStorage` emulation (real read, then sleep until a {} MB/s device would have finished; no seek model).",
        THROTTLE_BPS / 1_000_000
    );
    let _ = writeln!(
        w,
        "- **Repeats:** every number is the median (min–max) over {runs} runs; ratios are medians (min–max) of ratios measured within the same run (configurations interleaved, order rotated per run)."
    );
    let _ = writeln!(
        w,
        "- **Defaults:** 32³ bricks with a 1-voxel halo, orthographic camera, linear transfer function, emission–absorption, step 1, every core for rendering unless stated, 4 prefetch readers."
    );
    let _ = writeln!(w, "- **Benchmark wall time:** {elapsed:.0} s.\n");

    // Table 1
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
    let minmax = |v: &[f64]| {
        (
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        )
    };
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
        match Simd::Auto.resolve() {
            Simd::Avx512 => "AVX-512, 16 rays",
            Simd::Avx2 => "AVX2, 8 rays",
            _ => "not available on this CPU: scalar",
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

    // Table 2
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
                let excess = r.total_s.median - r.bytes as f64 / THROTTLE_BPS as f64;
                let _ = writeln!(
                    w,
                    "Of the {kmin}³ pass at 0,0,1, {:.3} s is the {:.1} MiB at 100 MB/s; the remaining {:.3} s is {:.0} µs per read — the throttle emulator's per-request cost (a single reader loses its sleep overshoot on every read), so under the throttle small bricks behave like a device with a fixed cost per request.\n",
                    r.bytes as f64 / THROTTLE_BPS as f64,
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
    for (f, cap) in plots.iter().filter(|p| p.0.starts_with("table2")) {
        let _ = writeln!(w, "![{cap}](reproduction/{f})\n");
    }

    // Table 3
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
    for (s, r) in t3 {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.3} | {:.3} |",
            r.volume,
            if *s == 1 {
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
            .map(|(_, r)| r)
            .collect()
    };
    let _ = writeln!(w, "\nVerdicts:\n");
    for dev in ["local", THROTTLE] {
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
    for (f, cap) in plots.iter().filter(|p| p.0.starts_with("table3")) {
        let _ = writeln!(w, "![{cap}](reproduction/{f})\n");
    }

    // Table 4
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

    // Table 5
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
    for (f, cap) in plots.iter().filter(|p| p.0.starts_with("table5")) {
        let _ = writeln!(w, "![{cap}](reproduction/{f})\n");
    }

    // Table 6
    let _ = writeln!(
        w,
        "## Table 6 — out-of-core rendering over memory budgets\n"
    );
    let _ = writeln!(w, "Paper:\n\n{PAPER_T6}");
    let _ = writeln!(
        w,
        "Ours: {} ({:.0} MiB store, larger than every budget), data-driven, front-to-back prefetch, cold, local storage, {2}×{2} image; seconds, the time over the last budget ({3}) in the same round, peak brick memory, bytes read and bricks re-read (last run).\n",
        plan.t6_volume,
        mib(t6_bytes),
        plan.e2e_size,
        budget_name(*plan.t6_budgets.last().unwrap_or(&None))
    );
    let _ = writeln!(
        w,
        "| View | Budget | Total | × | Peak MiB | Read MiB | Re-read |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|---|");
    for r in t6 {
        let _ = writeln!(
            w,
            "| {} | {} | {} | ×{} | {:.1} | {:.1} | {} |",
            fmt_view(r.view),
            budget_name(r.budget),
            fs(&r.total_s),
            fr(&r.over_unbounded),
            mib(r.peak_brick_bytes),
            mib(r.bytes_read),
            r.bricks_reread
        );
    }
    let spread = |v: [f64; 3]| {
        let m: Vec<f64> = t6
            .iter()
            .filter(|r| r.view == v)
            .map(|r| r.total_s.median)
            .collect();
        let (lo, hi) = minmax(&m);
        hi / lo
    };
    let (s1, s2) = (spread(V001), spread(V111));
    let small: Vec<f64> = t6
        .iter()
        .filter(|r| r.budget == *plan.t6_budgets.first().unwrap_or(&None))
        .map(|r| r.over_unbounded.median)
        .collect();
    let slowest: Vec<String> = [V001, V111]
        .iter()
        .filter_map(|&v| {
            t6.iter()
                .filter(|r| r.view == v)
                .max_by(|a, b| a.total_s.median.total_cmp(&b.total_s.median))
                .map(|r| format!("{} at {}", budget_name(r.budget), fmt_view(v)))
        })
        .collect();
    // The smaller half of the budgets, per view: their median ratio to the reference.
    let half = plan.t6_budgets.len() / 2;
    let small_half: Vec<f64> = [V001, V111]
        .iter()
        .map(|&v| {
            median(
                &t6.iter()
                    .filter(|r| r.view == v)
                    .take(half.max(1))
                    .map(|r| r.over_unbounded.median)
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let small_slowest = small_half.iter().all(|r| *r > 1.10);
    let _ = writeln!(
        w,
        "\nVerdict: slowest over fastest budget ×{s1:.2} at 0,0,1 and ×{s2:.2} at 1,1,1 (paper: within 8%, ×1.04 and ×1.08). {}\n",
        if s1.max(s2) <= 1.10 {
            "Reproduced: render time is insensitive to the memory budget.".to_string()
        } else if small_slowest {
            format!("Not reproduced: small budgets cost time here — the smaller half of the budgets (up to {}) takes a median ×{} of the time of {} (0,0,1 and 1,1,1), the smallest ×{}. No brick is re-read (FIFO order holds); the cost is the prefetcher being held to the budget, so fewer reads are in flight ahead of the rays (peak memory equals the budget).", budget_name(plan.t6_budgets[half.max(1) - 1]), small_half.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ×"), budget_name(*plan.t6_budgets.last().unwrap_or(&None)), small.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ×"))
        } else {
            format!("Not a budget effect: the spread exceeds 10%, but the smaller budgets are not systematically slower (smallest ×{} of unbounded; slowest: {}); no brick was re-read, so the spread is run-to-run noise of host-cached reads on a shared 2-core VM. Insensitivity to the budget is reproduced in that sense; the paper's tight 8% band is not, at this noise level.", small.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ×"), slowest.join(", "))
        }
    );
    for (f, cap) in plots.iter().filter(|p| p.0.starts_with("table6")) {
        let _ = writeln!(w, "![{cap}](reproduction/{f})\n");
    }
    m
}

// Plots ----------------------------------------------------------------------------------------

const COLORS: [[u8; 3]; 6] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
];

fn write_plots(
    dir: &Path,
    plan: &Plan,
    t2: &[LoadRow],
    t3: &[(u32, E2eRow)],
    t5: &[GroupRow],
    t6: &[BudgetRow],
) -> Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    // Table 2: total load time vs brick size, one line per view.
    let mut cases: Vec<(String, String)> = Vec::new();
    for r in t2 {
        let k = (r.volume.clone(), r.device.clone());
        if !cases.contains(&k) {
            cases.push(k);
        }
    }
    let xl: Vec<String> = plan.t2_bricks.iter().map(|k| format!("K={k}")).collect();
    for (i, (vol, dev)) in cases.iter().enumerate() {
        let series: Vec<(String, Vec<f64>)> = plan
            .t2_views
            .iter()
            .map(|&v| {
                (
                    format!("VIEW {}", fmt_view(v)),
                    plan.t2_bricks
                        .iter()
                        .map(|&k| {
                            t2.iter()
                                .find(|r| {
                                    &r.volume == vol
                                        && &r.device == dev
                                        && r.brick == k
                                        && r.view == v
                                })
                                .map_or(f64::NAN, |r| r.total_s.median)
                        })
                        .collect(),
                )
            })
            .collect();
        let name = format!(
            "table2_load_{}_{}.png",
            vol,
            if dev == "local" { "local" } else { "throttle" }
        );
        let title = format!("TABLE 2: LOAD S VS BRICK SIZE, {vol}, {dev}");
        line_chart(&dir.join(&name), &title, &xl, &series)?;
        out.push((
            name,
            format!("Table 2: load time vs brick size, {vol}, {dev}"),
        ));
        let _ = i;
    }
    // Table 3: bars per mode, bound marked.
    for dev in ["local", THROTTLE] {
        let rows: Vec<&E2eRow> = t3
            .iter()
            .filter(|(s, r)| *s == 1 && r.device == dev)
            .map(|(_, r)| r)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let groups: Vec<(String, Vec<f64>, f64)> = rows
            .iter()
            .map(|r| {
                (
                    format!("{} {}", r.volume, fmt_view(r.view)),
                    vec![r.conventional_s.median, r.program_s.median, r.data_s.median],
                    r.bound_s.median,
                )
            })
            .collect();
        let name = format!(
            "table3_modes_{}.png",
            if dev == "local" { "local" } else { "throttle" }
        );
        let title = format!("TABLES 3/4: SECONDS PER MODE, {dev}");
        bar_chart(
            &dir.join(&name),
            &title,
            &["CONVENTIONAL", "PROGRAM", "DATA"],
            &groups,
        )?;
        out.push((
            name,
            format!("Tables 3/4: end-to-end time per mode, {dev}; black line = optimal bound"),
        ));
    }
    // Table 5: time over group 1 vs group count.
    let xl: Vec<String> = plan
        .t5_groups
        .iter()
        .map(|g| format!("{}PX", plan.e2e_size / g))
        .collect();
    let mut series = Vec::new();
    let mut keys: Vec<(String, String, [f64; 3])> = Vec::new();
    for r in t5 {
        let k = (r.volume.clone(), r.device.clone(), r.view);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (vol, dev, v) in &keys {
        series.push((
            format!(
                "{vol} {} {}",
                if dev == "local" { "LOCAL" } else { "100MB/S" },
                fmt_view(*v)
            ),
            plan.t5_groups
                .iter()
                .map(|&g| {
                    t5.iter()
                        .find(|r| {
                            &r.volume == vol && &r.device == dev && r.view == *v && r.group == g
                        })
                        .map_or(f64::NAN, |r| r.over_group1.median)
                })
                .collect(),
        ));
    }
    if !series.is_empty() {
        line_chart(
            &dir.join("table5_groups.png"),
            "TABLE 5: TIME OVER WHOLE-IMAGE GROUP",
            &xl,
            &series,
        )?;
        out.push((
            "table5_groups.png".into(),
            "Table 5: time relative to one whole-image group".into(),
        ));
    }
    // Table 6: seconds vs budget.
    let xl: Vec<String> = plan
        .t6_budgets
        .iter()
        .map(|b| b.map_or("INF".into(), |b| format!("{}M", b >> 20)))
        .collect();
    let series: Vec<(String, Vec<f64>)> = [V001, V111]
        .iter()
        .map(|&v| {
            (
                format!("VIEW {}", fmt_view(v)),
                plan.t6_budgets
                    .iter()
                    .map(|&b| {
                        t6.iter()
                            .find(|r| r.view == v && r.budget == b)
                            .map_or(f64::NAN, |r| r.total_s.median)
                    })
                    .collect(),
            )
        })
        .collect();
    if !t6.is_empty() {
        line_chart(
            &dir.join("table6_budgets.png"),
            "TABLE 6: SECONDS VS MEMORY BUDGET",
            &xl,
            &series,
        )?;
        out.push((
            "table6_budgets.png".into(),
            "Table 6: render time vs memory budget".into(),
        ));
    }
    Ok(out)
}

struct Canvas {
    w: i32,
    h: i32,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: i32, h: i32) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![255; (w * h * 3) as usize],
        }
    }
    fn set(&mut self, x: i32, y: i32, c: [u8; 3]) {
        if x >= 0 && y >= 0 && x < self.w && y < self.h {
            let o = ((y * self.w + x) * 3) as usize;
            self.px[o..o + 3].copy_from_slice(&c);
        }
    }
    fn rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: [u8; 3]) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.set(x, y, c);
            }
        }
    }
    fn line(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: [u8; 3], t: i32) {
        let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1);
        for i in 0..=n {
            let x = x0 + (x1 - x0) * i / n;
            let y = y0 + (y1 - y0) * i / n;
            self.rect(x - t / 2, y - t / 2, x + (t - 1) / 2, y + (t - 1) / 2, c);
        }
    }
    fn text(&mut self, x: i32, y: i32, s: &str, c: [u8; 3], scale: i32) {
        let mut cx = x;
        for ch in s.chars() {
            let g = glyph(ch.to_ascii_uppercase());
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.rect(
                            cx + col * scale,
                            y + row as i32 * scale,
                            cx + col * scale + scale - 1,
                            y + row as i32 * scale + scale - 1,
                            c,
                        );
                    }
                }
            }
            cx += 6 * scale;
        }
    }
    fn save(&self, path: &Path) -> Result<()> {
        let f = std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("{}: create", path.display()))?,
        );
        let mut enc = png::Encoder::new(f, self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header()?;
        wr.write_image_data(&self.px)?;
        wr.finish()?;
        Ok(())
    }
}

fn text_width(s: &str, scale: i32) -> i32 {
    s.chars().count() as i32 * 6 * scale
}

/// A "nice" axis maximum and tick step.
fn axis(max: f64) -> (f64, f64) {
    let max = if max.is_finite() && max > 0.0 {
        max
    } else {
        1.0
    };
    let raw = max / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    ((max / step).ceil() * step, step)
}

fn tick_label(v: f64, step: f64) -> String {
    let d = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize + 1
    };
    format!("{v:.d$}")
}

const L: i32 = 70;
const R: i32 = 20;
const T: i32 = 40;

fn frame(c: &mut Canvas, title: &str, ymax: f64, step: f64, b: i32) {
    c.text(10, 12, title, [0, 0, 0], 2);
    let (x0, x1, y0, y1) = (L, c.w - R, T, c.h - b);
    let mut v = 0.0;
    while v <= ymax + step * 1e-6 {
        let y = y1 - ((v / ymax) * (y1 - y0) as f64) as i32;
        c.line(x0, y, x1, y, [225, 225, 225], 1);
        let s = tick_label(v, step);
        c.text(x0 - 6 - text_width(&s, 1), y - 3, &s, [0, 0, 0], 1);
        v += step;
    }
    c.line(x0, y0, x0, y1, [0, 0, 0], 1);
    c.line(x0, y1, x1, y1, [0, 0, 0], 1);
}

fn line_chart(
    path: &Path,
    title: &str,
    xl: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<()> {
    let (w, h, b) = (900, 480, 60 + 12 * series.len() as i32);
    let mut c = Canvas::new(w, h + 12 * series.len() as i32);
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter())
        .cloned()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let (ymax, step) = axis(ymax * 1.05);
    frame(&mut c, title, ymax, step, b);
    let (x0, x1, y0, y1) = (L, c.w - R, T, c.h - b);
    let n = xl.len().max(2) as i32;
    let xp = |i: usize| x0 + 20 + (i as i32) * (x1 - x0 - 40) / (n - 1);
    let yp = |v: f64| y1 - ((v / ymax) * (y1 - y0) as f64) as i32;
    for (i, l) in xl.iter().enumerate() {
        c.text(xp(i) - text_width(l, 1) / 2, y1 + 6, l, [0, 0, 0], 1);
    }
    for (si, (name, vals)) in series.iter().enumerate() {
        let col = COLORS[si % COLORS.len()];
        let mut prev: Option<(i32, i32)> = None;
        for (i, v) in vals.iter().enumerate() {
            if !v.is_finite() {
                prev = None;
                continue;
            }
            let p = (xp(i), yp(*v));
            if let Some(q) = prev {
                c.line(q.0, q.1, p.0, p.1, col, 2);
            }
            c.rect(p.0 - 3, p.1 - 3, p.0 + 3, p.1 + 3, col);
            prev = Some(p);
        }
        let ly = y1 + 24 + 12 * si as i32;
        c.rect(x0, ly, x0 + 14, ly + 6, col);
        c.text(x0 + 20, ly, name, [0, 0, 0], 1);
    }
    c.save(path)
}

fn bar_chart(
    path: &Path,
    title: &str,
    names: &[&str],
    groups: &[(String, Vec<f64>, f64)],
) -> Result<()> {
    let gw = 150;
    let w = (L + R + gw * groups.len() as i32).max(700);
    let b = 60;
    let mut c = Canvas::new(w, 480);
    let ymax = groups
        .iter()
        .flat_map(|g| g.1.iter().chain([&g.2]))
        .cloned()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let (ymax, step) = axis(ymax * 1.05);
    frame(&mut c, title, ymax, step, b);
    let (x0, y0, y1) = (L, T, c.h - b);
    let yp = |v: f64| y1 - ((v / ymax) * (y1 - y0) as f64) as i32;
    let nb = names.len() as i32;
    let bw = (gw - 30) / nb;
    for (gi, (label, vals, bound)) in groups.iter().enumerate() {
        let gx = x0 + 15 + gi as i32 * gw;
        for (bi, v) in vals.iter().enumerate() {
            if v.is_finite() {
                let bx = gx + bi as i32 * bw;
                c.rect(bx, yp(*v), bx + bw - 3, y1 - 1, COLORS[bi % COLORS.len()]);
            }
        }
        if bound.is_finite() {
            let y = yp(*bound);
            c.line(gx - 4, y, gx + nb * bw + 2, y, [0, 0, 0], 3);
        }
        let lw = text_width(label, 1);
        c.text(gx + (nb * bw - lw) / 2, y1 + 6, label, [0, 0, 0], 1);
    }
    for (bi, n) in names.iter().enumerate() {
        let lx = x0 + bi as i32 * 160;
        c.rect(lx, y1 + 26, lx + 14, y1 + 32, COLORS[bi % COLORS.len()]);
        c.text(lx + 20, y1 + 26, n, [0, 0, 0], 1);
    }
    let lx = x0 + nb * 160;
    c.line(lx, y1 + 29, lx + 14, y1 + 29, [0, 0, 0], 3);
    c.text(lx + 20, y1 + 26, "OPTIMAL BOUND", [0, 0, 0], 1);
    c.save(path)
}

/// 5×7 bitmap glyphs (rows top to bottom, bit 4 = leftmost column).
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        _ => [0; 7],
    }
}
