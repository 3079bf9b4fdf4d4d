//! Each subcommand: turn arguments into library calls and print the result.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use brickcast_bench::{e2e::E2eOptions, kernel::KernelOptions, paper::PaperOptions, BenchError};
use brickcast_exec::{
    open_with, render, render_cancellable, ExecError, IoOptions, Mode, PrefetchOrder,
    RenderOptions, MIN_SHADING_HALO,
};
use brickcast_render::{
    Camera, Compositing, Image, Lighting, Projection, Shading, Simd, TransferFunction, ValueRange,
    NAMED_MAPS,
};
use brickcast_store::input::{self, RawOptions};
use brickcast_store::{
    memory_bound, write_store_file, Phantom, Store, VolumeSource, VoxelType, WriteError,
    WriteOptions, DEFAULT_HALO,
};
use indicatif::{ProgressBar, ProgressStyle};

use crate::args::*;

/// Marker error: the user interrupted the command (exit code 130).
#[derive(Debug)]
pub struct Interrupted;
impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted; nothing was written")
    }
}
impl std::error::Error for Interrupted {}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo(a) => demo(a),
        Command::Convert(a) => convert(a),
        Command::Info(a) => info(a),
        Command::Render(a) => render_cmd(*a),
        Command::Generate(a) => generate(a),
        Command::Bench(BenchCommand::Kernel(a)) => bench_kernel_cmd(a),
        Command::Bench(BenchCommand::E2e(a)) => bench_e2e_cmd(a),
        Command::Bench(BenchCommand::Paper(a)) => bench_paper_cmd(a),
    }
}

fn parse_list<const N: usize>(s: &str, what: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        bail!("{what} `{s}`: expected {N} comma-separated numbers");
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| anyhow!("{what} `{s}`: `{p}` is not a finite number"))?;
    }
    Ok(out)
}

fn parse_dims(s: &str, what: &str) -> Result<[u64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{what} `{s}`: expected X,Y,Z");
    }
    let mut out = [0u64; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<u64>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| anyhow!("{what} `{s}`: `{p}` is not a positive integer"))?;
    }
    Ok(out)
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow!("--size `{s}`: expected WxH, e.g. 512x512"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| anyhow!("--size `{s}`: `{v}` is not a positive integer"))
    };
    Ok((p(w)?, p(h)?))
}

fn raw_options(a: &RawArgs) -> Result<RawOptions> {
    Ok(RawOptions {
        dims: a
            .dims
            .as_deref()
            .map(|d| parse_dims(d, "--dims"))
            .transpose()?,
        voxel_type: a
            .dtype
            .as_deref()
            .map(|t| t.parse::<VoxelType>().map_err(|e| anyhow!("--dtype: {e}")))
            .transpose()?,
        spacing: a
            .spacing
            .as_deref()
            .map(|s| {
                let v = parse_list::<3>(s, "--spacing")?;
                if v.iter().any(|x| *x <= 0.0) {
                    bail!("--spacing `{s}`: every spacing must be positive");
                }
                Ok(v)
            })
            .transpose()?,
        byte_order: a
            .byte_order
            .parse()
            .map_err(|e| anyhow!("--byte-order: {e}"))?,
    })
}

/// Builds the render options a set of view arguments asks for.
/// Parses `64MiB`, `1GiB`, `100MB`, `4096` into bytes.
pub fn parse_bytes(s: &str, what: &str) -> Result<u64> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num
        .parse()
        .map_err(|_| anyhow!("{what} `{s}`: expected a size such as 64MiB, 1GiB or 100MB"))?;
    let mult = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "kib" => 1024.0,
        "m" | "mb" => 1e6,
        "mib" => 1048576.0,
        "g" | "gb" => 1e9,
        "gib" => 1073741824.0,
        "t" | "tb" => 1e12,
        "tib" => 1099511627776.0,
        u => bail!("{what} `{s}`: unknown unit `{u}` (use B, KB, KiB, MB, MiB, GB, GiB)"),
    };
    let b = v * mult;
    if !(b.is_finite() && b >= 1.0) {
        bail!("{what} `{s}`: must be at least one byte");
    }
    Ok(b as u64)
}

/// Parses `2ms`, `500us`, `0.01s`, `1.5` (seconds).
pub fn parse_duration(s: &str, what: &str) -> Result<std::time::Duration> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num
        .parse()
        .map_err(|_| anyhow!("{what} `{s}`: expected a duration such as 2ms, 500us or 0.01s"))?;
    let secs = match unit.trim() {
        "" | "s" => v,
        "ms" => v * 1e-3,
        "us" | "µs" => v * 1e-6,
        "ns" => v * 1e-9,
        u => bail!("{what} `{s}`: unknown unit `{u}` (use s, ms, us, ns)"),
    };
    if !secs.is_finite() || secs < 0.0 {
        bail!("{what} `{s}`: must be a non-negative duration");
    }
    Ok(std::time::Duration::from_secs_f64(secs))
}

fn io_options(a: &IoArgs) -> Result<IoOptions> {
    Ok(IoOptions {
        cold: a.cold,
        direct: a.direct,
        throttle: a
            .io_throttle
            .as_deref()
            .map(|t| parse_bytes(t, "--io-throttle"))
            .transpose()?,
        latency: a
            .io_latency
            .as_deref()
            .map(|t| parse_duration(t, "--io-latency"))
            .transpose()?,
    })
}

/// Most threads a command may ask for (render threads, readers).
const MAX_THREADS: usize = 1024;

/// Builds the render options a set of view arguments asks for.
fn render_options(v: &ViewArgs, threads: usize, mode: &str) -> Result<RenderOptions> {
    if threads > MAX_THREADS {
        bail!("--threads {threads}: at most {MAX_THREADS} (0 uses every core)");
    }
    let (width, height) = parse_size(&v.size)?;
    let projection = match v.perspective {
        None => Projection::Orthographic,
        Some(f) => Projection::Perspective { fov_degrees: f },
    };
    let mut range = None;
    let transfer = if let Some(tf) = TransferFunction::named(&v.tf) {
        tf
    } else if Path::new(&v.tf).exists() {
        let (tf, r) = TransferFunction::from_file(Path::new(&v.tf))?;
        range = r.map(|[lo, hi]| ValueRange { lo, hi });
        tf
    } else {
        bail!(
            "--tf `{}`: neither a named map ({}) nor an existing file",
            v.tf,
            NAMED_MAPS.join(", ")
        );
    };
    if let Some(r) = &v.tf_range {
        let [lo, hi] = parse_list::<2>(r, "--tf-range")?;
        if hi <= lo {
            bail!("--tf-range `{r}`: LO must be below HI");
        }
        range = Some(ValueRange { lo, hi });
    }
    Ok(RenderOptions {
        camera: Camera {
            projection,
            view: parse_list::<3>(&v.view, "--view")?,
            up: parse_list::<3>(&v.up, "--up")?,
            width,
            height,
            step: v.step,
        },
        transfer,
        range,
        compositing: match v.compositing {
            CompositingArg::Ea => Compositing::EmissionAbsorption,
            CompositingArg::Mip => Compositing::Mip,
        },
        threads,
        mode: mode.parse::<Mode>().map_err(|e| anyhow!("--mode: {e}"))?,
        simd: parse_kernel(&v.kernel)?,
        shading: shading_options(v)?,
        ..RenderOptions::default()
    })
}

/// A `--kernel` value the CPU can run.
fn parse_kernel(s: &str) -> Result<Simd> {
    let k = s.parse::<Simd>().map_err(|e| anyhow!("--kernel: {e}"))?;
    if !k.available() {
        bail!("--kernel {s}: this CPU does not support it (try auto or scalar)");
    }
    Ok(k)
}

/// `--shading` and `--shading-params`.
fn shading_options(v: &ViewArgs) -> Result<Option<Shading>> {
    if !v.shading {
        if v.shading_params.is_some() {
            bail!("--shading-params applies only with --shading");
        }
        return Ok(None);
    }
    let Some(p) = &v.shading_params else {
        return Ok(Some(Shading::default()));
    };
    let [ka, kd, ks, shininess] = parse_list::<4>(p, "--shading-params")?;
    let s = Shading {
        ka,
        kd,
        ks,
        shininess,
    };
    // The coefficients' own checks, with the option's name.
    Lighting::new(&s, [1.0; 3]).map_err(|e| anyhow!("--shading-params `{p}`: {e}"))?;
    Ok(Some(s))
}

/// A progress bar on a terminal, nothing when stderr is piped.
fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} slices ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Sets the returned flag on Ctrl-C (once per process; later calls share the flag).
fn cancel_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        let _ = ctrlc::set_handler(move || g.store(true, Ordering::SeqCst));
        f
    })
    .clone()
}

fn write_with_progress(
    output: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
    what: &str,
) -> Result<brickcast_store::WriteSummary> {
    let nz = source.meta().dims[2];
    let pb = progress_bar(nz, what);
    let cancel = cancel_flag();
    let r = write_store_file(
        output,
        source,
        opts,
        &mut |done, _| pb.set_position(done),
        &cancel,
    );
    pb.finish_and_clear();
    match r {
        Err(WriteError::Interrupted) => Err(Interrupted.into()),
        Err(e) => Err(e.into()),
        Ok(s) => Ok(s),
    }
}

fn convert(a: ConvertArgs) -> Result<()> {
    let raw = raw_options(&a.raw)?;
    let mut src = input::open(&a.input, &raw)?;
    let opts = WriteOptions {
        brick: a.brick,
        halo: a.halo,
    };
    let m = src.meta().clone();
    let bound = memory_bound(m.dims, m.voxel_type.size(), opts);
    eprintln!(
        "converting {} ({}x{}x{} {}, spacing {},{},{}) with {}³ bricks; memory bound {:.1} MiB",
        a.input.display(),
        m.dims[0],
        m.dims[1],
        m.dims[2],
        m.voxel_type,
        m.spacing[0],
        m.spacing[1],
        m.spacing[2],
        a.brick,
        bound as f64 / (1u64 << 20) as f64
    );
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "converting")?;
    println!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn info(a: InfoArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    let h = store.header();
    let g = store.grid();
    let constant = store.constant_bricks();
    let frac = constant as f64 / g.brick_count() as f64;
    if a.json {
        let v = serde_json::json!({
            "path": a.store,
            "format_version": h.version,
            "dims": h.dims,
            "voxel_type": h.voxel_type.name(),
            "spacing": h.spacing,
            "origin": h.origin,
            "brick_size": h.brick,
            "halo": h.halo,
            "value_min": h.value_min,
            "value_max": h.value_max,
            "brick_grid": g.counts,
            "brick_count": g.brick_count(),
            "data_offset": h.data_offset,
            "data_bytes": h.data_bytes,
            "file_size": store.file_size(),
            "constant_bricks": constant,
            "constant_fraction": frac,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let voxel_bytes = g.voxel_count() * h.voxel_type.size() as u64;
    println!("store          {}", a.store.display());
    println!("format         brickcast v{}", h.version);
    println!(
        "dims           {} x {} x {}",
        h.dims[0], h.dims[1], h.dims[2]
    );
    println!("voxel type     {}", h.voxel_type);
    println!(
        "spacing        {}, {}, {}",
        h.spacing[0], h.spacing[1], h.spacing[2]
    );
    println!(
        "origin         {}, {}, {}",
        h.origin[0], h.origin[1], h.origin[2]
    );
    println!("value range    [{}, {}]", h.value_min, h.value_max);
    println!(
        "brick size     {}³ core + halo {} ({}³ stored)",
        h.brick,
        h.halo,
        h.brick + 2 * h.halo
    );
    println!(
        "brick grid     {} x {} x {}",
        g.counts[0], g.counts[1], g.counts[2]
    );
    println!("bricks         {}", g.brick_count());
    println!("constant       {} ({:.1} %)", constant, 100.0 * frac);
    println!(
        "file size      {} bytes ({:.2}x the {} voxel bytes)",
        store.file_size(),
        store.file_size() as f64 / voxel_bytes as f64,
        voxel_bytes
    );
    Ok(())
}

/// Checks, before any work, that an output's directory exists.
fn check_output_dir(path: &Path, what: &str) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: cannot write the {what}: directory {} does not exist (os error 2)",
            path.display(),
            dir.display()
        );
    }
    if path.is_dir() {
        bail!(
            "{}: cannot write the {what}: it is a directory",
            path.display()
        );
    }
    Ok(())
}

/// Writes the optional outputs, then the image; if any fails, removes those already written,
/// so a failed render leaves nothing behind.
fn write_outputs(
    image: &Image,
    png: &Path,
    npy: Option<&PathBuf>,
    stats_json: Option<(&PathBuf, String)>,
) -> Result<()> {
    let mut written: Vec<PathBuf> = Vec::new();
    let result = (|| -> Result<()> {
        if let Some(p) = npy {
            image.write_npy(p)?;
            written.push(p.clone());
        }
        if let Some((p, json)) = &stats_json {
            std::fs::write(p, json.as_bytes())
                .map_err(|e| anyhow!("{}: cannot write stats: {e}", p.display()))?;
            written.push(p.to_path_buf());
        }
        image.write_png(png)?;
        Ok(())
    })();
    if result.is_err() {
        for p in written {
            let _ = std::fs::remove_file(p);
        }
    }
    result
}

fn render_cmd(a: RenderArgs) -> Result<()> {
    check_output_dir(&a.output, "image")?;
    if let Some(p) = &a.out_npy {
        check_output_dir(p, ".npy image")?;
    }
    if let Some(p) = &a.stats_json {
        check_output_dir(p, "stats")?;
    }
    let mut opts = render_options(&a.view, a.threads, &a.mode)?;
    opts.prefetch = a
        .prefetch
        .parse::<PrefetchOrder>()
        .map_err(|e| anyhow!("--prefetch: {e}"))?;
    opts.group = a.group;
    opts.memory = a
        .memory
        .as_deref()
        .map(|m| parse_bytes(m, "--memory"))
        .transpose()?;
    if !(1..=MAX_THREADS).contains(&a.readers) {
        bail!(
            "--readers {}: must be between 1 and {MAX_THREADS}",
            a.readers
        );
    }
    opts.readers = a.readers;
    opts.skip_empty = !a.no_skip;
    opts.skip_occluded = !a.no_skip && !a.no_occlusion;
    let io = io_options(&a.io)?;
    let raw = raw_options(&a.raw)?;
    let cancel = cancel_flag();
    let started = Instant::now();
    let (store, residency) = open_with(
        &a.input,
        &raw,
        WriteOptions {
            brick: a.brick,
            // Shading needs a wider halo; a volume bricked here gets it.
            halo: if opts.shading.is_some() {
                MIN_SHADING_HALO
            } else {
                DEFAULT_HALO
            },
        },
        &io,
    )?;
    if let Some(r) = residency {
        eprintln!("cold: page cache for {}: {r}", a.input.display());
    }
    let (image, stats) = match render_cancellable(&store, &opts, started, &cancel) {
        Err(ExecError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    if cancel.load(Ordering::SeqCst) {
        return Err(Interrupted.into());
    }
    let json = a.stats_json.as_ref().map(|p| (p, stats.to_json() + "\n"));
    write_outputs(&image, &a.output, a.out_npy.as_ref(), json)?;
    if a.stats {
        print!("{}", stats.table());
    }
    Ok(())
}

/// The demo's transfer function (the file format of `--tf FILE`).
const DEMO_TF: &str = "range 0 255
0.00 0.00  0
0.12 0.00  0.2
0.20 0.012 0.45
0.26 0.015 0.5
0.30 0.35  1.0
0.36 0.35  1.0
0.45 0.00  0.8
0.85 0.00  0.8
1.00 0.05  0.9
";

fn demo(a: DemoArgs) -> Result<()> {
    if !(8..=1024).contains(&a.size) {
        bail!(
            "--size {}: the demo phantom must be 8..=1024 voxels per axis",
            a.size
        );
    }
    let dir = a
        .dir
        .unwrap_or_else(|| std::env::temp_dir().join("brickcast-demo"));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let store_path = dir.join("phantom.bcs");
    let png = dir.join("phantom.png");
    let n = a.size;
    println!("generating a {n}³ u8 Shepp–Logan head phantom with noise ...");
    let t = Instant::now();
    let mut src = Phantom::new([n; 3], VoxelType::U8, 1);
    let s = write_with_progress(&store_path, &mut src, WriteOptions::default(), "generating")?;
    println!(
        "wrote store {} ({} bricks, {:.1} MiB) in {:.2} s",
        store_path.display(),
        s.header.brick_count,
        s.file_bytes as f64 / (1u64 << 20) as f64,
        t.elapsed().as_secs_f64()
    );
    let mut opts = RenderOptions {
        threads: a.threads,
        ..RenderOptions::default()
    };
    opts.camera.view = [1.0, 0.6, 0.8];
    // A faint skull and brain, with the denser internal features opaque.
    let (tf, range) = TransferFunction::parse(DEMO_TF).expect("the demo transfer function parses");
    opts.transfer = tf;
    opts.range = range.map(|[lo, hi]| ValueRange { lo, hi });
    let started = Instant::now();
    let store = Store::open(&store_path)?;
    let (image, stats) = render(&store, &opts, started)?;
    image.write_png(&png)?;
    println!("rendered from disk (view 1,0.6,0.8, data-driven, grey transfer function):");
    print!("{}", stats.table());
    println!("image: {}", png.display());
    Ok(())
}

fn generate(a: GenerateArgs) -> Result<()> {
    let dims = parse_dims(&a.dims, "--dims")?;
    let ty: VoxelType = a.dtype.parse().map_err(|e| anyhow!("--dtype: {e}"))?;
    let mut src = Phantom::new(dims, ty, a.seed);
    let opts = WriteOptions {
        brick: a.brick,
        ..WriteOptions::default()
    };
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "generating")?;
    println!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A benchmark's result, with Ctrl-C as [`Interrupted`].
fn bench_result<T>(r: Result<T, BenchError>) -> Result<T> {
    match r {
        Err(BenchError::Interrupted) => Err(Interrupted.into()),
        r => Ok(r?),
    }
}

fn bench_kernel_cmd(a: BenchKernelArgs) -> Result<()> {
    let opts = KernelOptions {
        runs: a.runs,
        threads: a.threads,
        size: a.size,
        brick: a.brick,
        phantoms: a.phantoms,
        types: a.types,
        kernels: a.kernels,
        data: a.data,
        shading: a.shading,
        json: a.json,
    };
    bench_result(brickcast_bench::kernel::run(&opts, &mut std::io::stdout()))?;
    Ok(())
}

fn bench_e2e_cmd(a: BenchE2eArgs) -> Result<()> {
    let opts = E2eOptions {
        runs: a.runs,
        dir: a.dir,
        volumes: a.volumes,
        views: a
            .views
            .split(';')
            .map(|v| parse_list::<3>(v, "--views"))
            .collect::<Result<_>>()?,
        throttle: match a.throttle.as_str() {
            "none" => None,
            t => Some(parse_bytes(t, "--throttle")?),
        },
        size: a.size,
        data: a.data,
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::e2e::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

fn bench_paper_cmd(a: BenchPaperArgs) -> Result<()> {
    let opts = PaperOptions {
        runs: a.runs,
        dir: a.dir,
        out: a.out,
        quick: a.quick,
        data: a.data,
        from_results: a.from_results,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::paper::run(&opts, out, &cancel_flag()))?;
    Ok(())
}
