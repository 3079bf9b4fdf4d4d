//! `render`, `orbit` and `serve` started by an MPI launcher (`mpirun -n N brickcast …`,
//! `srun -n N …`; cargo feature `mpi`): rank 0 turns its command line into the job, every
//! rank opens its inputs and renders its region of every frame through
//! [`brickcast_mpi::session`] (the rank protocol is documented there), and rank 0 drives the
//! frames and writes the outputs once each image is whole.

use brickcast_mpi::{Driver, ImageSpec, Job, MpiError};
use brickcast_request::{IoSpec, SessionSpec};

use super::*;

/// `mpirun -n N brickcast render …`.
pub(super) fn render_mpi_cmd(a: RenderArgs) -> Result<()> {
    let root = || render_job(&a).map_err(|e| format!("{e:#}"));
    let done = brickcast_mpi::session(root, mmap_of, |d| -> Result<()> {
        let frame = d.job().frame.clone();
        let finished = distributed_frame(d, 0, &frame, &ctrl_c().1)?;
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
    });
    finish(done)
}

/// The mapping of a job's inputs, as one process chooses it.
pub(super) fn mmap_of(job: &Job) -> MmapChoice {
    let inputs: Vec<PathBuf> = job.inputs().cloned().collect();
    mmap_choice(job.session.io.mmap, job.session.memory, &inputs)
}

/// One frame on every rank; a cancelled frame is [`Interrupted`] (Ctrl-C).
pub(super) fn distributed_frame(
    d: &mut Driver<'_>,
    input: usize,
    frame: &FrameSpec,
    cancel: &CancelToken,
) -> Result<brickcast_mpi::Finished> {
    d.frame(input, frame, cancel).map_err(|e| match e {
        MpiError::Cancelled => Interrupted.into(),
        e => e.into(),
    })
}

/// A session's end on this rank: a failed job exits non-zero (rank 0 has said why).
pub(super) fn finish<T>(done: Result<Option<T>, MpiError>) -> Result<()> {
    match done {
        Ok(_) => Ok(()),
        Err(MpiError::Quiet) => std::process::exit(1),
        Err(e) => Err(e.into()),
    }
}

/// The input options a distributed job carries; those it cannot carry are refused.
pub(super) fn input_of(input: &Path, r: &RawArgs) -> Result<ImageSpec> {
    if r.dims.is_some() || r.dtype.is_some() || r.spacing.is_some() || r.series.is_some() {
        bail!(
            "{}: over MPI, convert a raw volume or a DICOM series to a store first (brickcast \
             convert)",
            input.display()
        );
    }
    Ok(ImageSpec {
        zarr_level: r.zarr_level,
        channel: r.channel,
        time: r.time,
        channels: r.channels.as_ref().map(|c| match c {
            ChannelsArg::All => Vec::new(),
            ChannelsArg::List(l) => l.clone(),
        }),
    })
}

/// The session options of a job from `render`'s or `orbit`'s flags.
pub(super) fn session_of(e: &ExecArgs, io: &IoArgs) -> SessionSpec {
    SessionSpec {
        memory: e.memory.map(|m| m.0),
        threads: e.threads,
        readers: e.readers,
        supersede: false,
        io: IoSpec {
            cold: io.cold,
            direct: io.direct,
            throttle: io.io_throttle.map(|b| b.0),
            latency: io.io_latency.map(|l| l.0),
            mmap: !io.no_mmap,
        },
    }
}

/// Rank 0's job from its command line, with the checks `render` makes before any work.
fn render_job(a: &RenderArgs) -> Result<Job> {
    if a.progressive || a.physical_bound {
        bail!("--progressive and --physical-bound are not supported over MPI");
    }
    let image = input_of(&a.input, &a.raw)?;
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
    Ok(Job {
        input: a.input.clone(),
        frame,
        session: session_of(&a.exec, &a.io),
        brick: a.exec.brick,
        more_inputs: Vec::new(),
        image,
    })
}
