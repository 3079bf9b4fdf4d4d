//! `mpirun -n N brickcast serve STORE…`: rank 0 serves the viewer as one process does, but
//! every frame request is rendered by all ranks: the server hands each request to the MPI
//! thread ([`Ranks`], a [`FrameService`]), which broadcasts it, renders rank 0's region,
//! composites and hands the image back; a client's newer request cancels the frame on every
//! rank (docs: `brickcast_mpi::protocol` § Cancellation). Frames of several clients take
//! turns.

use std::sync::mpsc;
use std::sync::Mutex;

use brickcast_exec::RenderStats;
use brickcast_mpi::{Driver, ImageSpec, Job, MpiError, Summary};
use brickcast_request::{IoSpec, SessionSpec};
use brickcast_server::{FrameService, Service, ServiceError};

use super::render_mpi::{finish, mmap_of};
use super::*;

/// One request from a client's session to the MPI thread.
struct Request {
    store: usize,
    spec: FrameSpec,
    cancel: CancelToken,
    reply: mpsc::Sender<Result<(Image, RenderStats), ServiceError>>,
}

/// The server's [`FrameService`] on rank 0: a request queue to the MPI thread.
struct Ranks {
    queue: Mutex<mpsc::Sender<Request>>,
}

impl FrameService for Ranks {
    fn render(
        &self,
        store: usize,
        spec: &FrameSpec,
        cancel: &CancelToken,
    ) -> Result<(Image, RenderStats), ServiceError> {
        let gone = || ServiceError::Failed("the ranks have stopped".into());
        let (reply, answer) = mpsc::channel();
        let request = Request {
            store,
            spec: spec.clone(),
            cancel: cancel.clone(),
            reply,
        };
        self.queue
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(request)
            .map_err(|_| gone())?;
        answer.recv().unwrap_or_else(|_| Err(gone()))
    }
}

pub(super) fn serve_mpi_cmd(a: ServeArgs) -> Result<()> {
    // Every rank takes Ctrl-C (SIGTERM, SIGHUP) as a request to stop, so that the launcher's
    // forwarded signal ends the session through rank 0 instead of killing ranks.
    ctrl_c();
    let job = serve_job(&a);
    let root = || Ok(job.clone());
    let done = brickcast_mpi::session(root, mmap_of, |d| serve_ranks(a, d));
    finish(done)
}

/// The job: every store, with the server's session (no frame of its own).
fn serve_job(a: &ServeArgs) -> Job {
    Job {
        input: a.stores[0].clone(),
        more_inputs: a.stores[1..].to_vec(),
        frame: FrameSpec::default(),
        session: SessionSpec {
            memory: Some(a.memory.0),
            threads: a.threads,
            readers: Some(a.readers),
            supersede: false,
            io: IoSpec {
                mmap: a.mmap,
                ..IoSpec::default()
            },
        },
        brick: brickcast_store::DEFAULT_BRICK,
        image: ImageSpec {
            zarr_level: a.image.zarr_level,
            channel: a.image.channel,
            time: a.image.time,
            channels: None,
        },
    }
}

/// Rank 0: the server on its own thread, frames on this (the MPI) thread, until the server
/// stops (Ctrl-C) and every request it handed over is answered.
fn serve_ranks(a: ServeArgs, d: &mut Driver<'_>) -> Result<()> {
    let (queue, requests) = mpsc::channel::<Request>();
    let mut opts = serve_options(a);
    opts.service = Some(Service(Arc::new(Ranks {
        queue: Mutex::new(queue),
    })));
    let ranks = d.ranks();
    std::thread::scope(|s| {
        let server = s.spawn(move || {
            note!("rendering on {ranks} ranks");
            run_server(opts)
        });
        // Ends once the server and every session holding the queue have gone.
        for r in requests {
            let answer = if r.cancel.is_cancelled() {
                Err(ServiceError::Cancelled)
            } else {
                match d.frame(r.store, &r.spec, &r.cancel) {
                    Ok(f) => Ok((f.image, stats_of(&f.summary))),
                    Err(MpiError::Cancelled) => Err(ServiceError::Cancelled),
                    Err(e) => Err(ServiceError::Failed(e.to_string())),
                }
            };
            let _ = r.reply.send(answer);
        }
        server
            .join()
            .unwrap_or_else(|_| Err(anyhow!("the server thread panicked")))
    })
}

/// A distributed frame's stats in the terms a frame's header reports.
fn stats_of(s: &Summary) -> RenderStats {
    let sum = |f: fn(&brickcast_mpi::RankStats) -> u64| s.per_rank.iter().map(f).sum::<u64>();
    let skipped = sum(|r| r.bricks_skipped);
    RenderStats {
        mode: s.mode.clone(),
        width: s.width,
        height: s.height,
        total_s: s.frame_s,
        samples: s.samples,
        bricks_read: s.bricks_read,
        bricks_skipped: skipped,
        bricks: s.bricks_read + skipped + sum(|r| r.bricks_occluded),
        bytes_read: s.bytes_read,
        bytes_fetched: s.bytes_read,
        level: s.level,
        ..RenderStats::default()
    }
}
