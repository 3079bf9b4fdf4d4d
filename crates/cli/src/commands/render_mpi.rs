//! `render` started by an MPI launcher (`mpirun -n N brickcast render …`, `srun -n N …`;
//! cargo feature `mpi`): rank 0 turns its command line into the job, every rank renders its
//! region through [`brickcast_mpi::render`] (the rank protocol is documented there), and rank
//! 0 writes the outputs once the image is whole.

use brickcast_mpi::{Job, MpiError};
use brickcast_request::{IoSpec, SessionSpec};

use super::*;

pub(super) fn render_mpi_cmd(a: RenderArgs) -> Result<()> {
    let root = || job(&a).map_err(|e| format!("{e:#}"));
    let mmap = |job: &Job| {
        mmap_choice(
            job.session.io.mmap,
            job.session.memory,
            std::slice::from_ref(&job.input),
        )
    };
    let finished = match brickcast_mpi::render(root, mmap) {
        Ok(None) => return Ok(()),
        Ok(Some(f)) => f,
        // The job failed and rank 0 has printed its one line.
        Err(MpiError::Quiet) => std::process::exit(1),
        Err(e) => return Err(e.into()),
    };
    let output = a.output.as_ref().context("-o/--output is required")?;
    let json = a
        .stats_json
        .as_ref()
        .map(|p| (p, finished.summary.to_json() + "\n"));
    write_outputs(&finished.image, output, a.out_npy.as_ref(), json)?;
    if a.stats {
        out!("{}", finished.summary.table());
    }
    Ok(())
}

/// Rank 0's job from its command line, with the checks `render` makes before any work.
fn job(a: &RenderArgs) -> Result<Job> {
    if a.progressive || a.physical_bound {
        bail!("--progressive and --physical-bound are not supported over MPI");
    }
    let r = &a.raw;
    if r.dims.is_some() || r.dtype.is_some() || r.spacing.is_some() || r.series.is_some() {
        bail!(
            "{}: over MPI, convert a raw volume to a store first (brickcast convert)",
            a.input.display()
        );
    }
    let output = a.output.clone().context("-o/--output is required")?;
    check_output(&output, "image")?;
    if let Some(p) = &a.out_npy {
        check_output(p, ".npy image")?;
    }
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let frame = frame_spec(&a.view, Some(&a.exec));
    frame
        .build()
        .map_err(|err| anyhow!(err.spelled(Param::flag)))?;
    let session = SessionSpec {
        memory: a.exec.memory.map(|m| m.0),
        threads: a.exec.threads,
        readers: a.exec.readers,
        supersede: false,
        io: IoSpec {
            cold: a.io.cold,
            direct: a.io.direct,
            throttle: a.io.io_throttle.map(|b| b.0),
            latency: a.io.io_latency.map(|l| l.0),
            mmap: !a.io.no_mmap,
        },
    };
    Ok(Job {
        input: a.input.clone(),
        frame,
        session,
        brick: a.exec.brick,
    })
}

/// `orbit` and `serve` under a launcher of several ranks: not distributed yet, and every rank
/// running them alone would write the same outputs; rank 0 says so, the others exit.
pub(super) fn refuse_over_mpi() -> Result<()> {
    if brickcast_mpi::launched_rank().is_some_and(|r| r != 0) {
        std::process::exit(1);
    }
    bail!(
        "orbit and serve over MPI are not supported yet: run them as one process (without mpirun)"
    )
}
