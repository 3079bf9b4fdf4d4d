//! `bench`: the benchmark subcommands.

use super::*;

/// A benchmark's result, with Ctrl-C as [`Interrupted`].
pub(super) fn bench_result<T>(r: Result<T, BenchError>) -> Result<T> {
    match r {
        Err(BenchError::Interrupted) => Err(Interrupted.into()),
        r => Ok(r?),
    }
}

pub(super) fn bench_kernel_cmd(a: BenchKernelArgs) -> Result<()> {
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

pub(super) fn bench_e2e_cmd(a: BenchE2eArgs) -> Result<()> {
    let opts = E2eOptions {
        runs: a.runs,
        dir: a.dir,
        volumes: a.volumes,
        views: a.views.iter().map(|v| v.0).collect(),
        throttle: a.throttle.0,
        size: a.size,
        data: a.data,
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::e2e::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

pub(super) fn bench_paper_cmd(a: BenchPaperArgs) -> Result<()> {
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

pub(super) fn bench_io_cmd(a: BenchIoArgs) -> Result<()> {
    let opts = brickcast_bench::io_cost::IoCostOptions {
        store: a.store,
        runs: a.runs,
        json: a.json,
        mmap: mmap_auto(),
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::io_cost::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

pub(super) fn bench_session_cmd(a: BenchSessionArgs) -> Result<()> {
    let opts = brickcast_bench::session::SessionBenchOptions {
        store: a.store,
        dims: a.dims.0,
        dir: a.dir,
        size: a.size,
        frames: a.frames,
        memory: a.memory.iter().map(|m| m.0).collect(),
        view: a.view.0,
        tf: a.tf,
        tf_range: a.tf_range.map(|r| [r.0.lo, r.0.hi]),
        runs: a.runs,
        cancels: a.cancels,
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::session::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

pub(super) fn bench_in_place_cmd(a: BenchInPlaceArgs) -> Result<()> {
    let opts = brickcast_bench::in_place::InPlaceBenchOptions {
        image: a.image,
        store: a.store,
        planes: a.planes,
        url: a.url,
        size: a.size,
        frames: a.frames,
        runs: a.runs,
        index_runs: a.index_runs,
        memory: a.memory.0,
        view: a.view.0,
        tf: a.tf,
        tf_range: a.tf_range.map(|r| [r.0.lo, r.0.hi]),
        mmap: if a.no_mmap {
            MmapChoice::never()
        } else {
            mmap_auto()
        },
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::in_place::run(&opts, out, &cancel_flag()))?;
    Ok(())
}
