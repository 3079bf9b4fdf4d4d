//! The rank protocol over MPI: a session of frames rendered by every rank (`mpirun -n N
//! brickcast render|orbit|serve …`). This module and `mpi_exchange.rs` are the only
//! callers of MPI.
//!
//! # Who sends what
//!
//! 1. **Job.** Rank 0 builds the [`Job`] from its command line (or the reason it refuses
//!    it) and broadcasts it as JSON: its length (`u64`), then its bytes — two
//!    `MPI_Bcast`s every rank enters. A refusal ends the session on every rank (rank 0
//!    prints it).
//! 2. **Opening.** Every rank opens the job's inputs (its own renderer per input, kept for
//!    the whole session, so each rank's cache keeps the bricks of its regions); one
//!    `MPI_Allreduce` (the minimum failed rank) tells every rank whether all opened.
//! 3. **Steps.** Rank 0 broadcasts each [`Step`] (length, then JSON) the same way:
//!    `Frame` before every frame, `End` once its driver is done (`render`: one frame;
//!    `orbit`: one per frame; `serve`: one per request of any client, one at a time).
//! 4. **A frame.** Every rank builds the frame from the step (the same
//!    [`brickcast_exec::FrameRequest`] everywhere), computes the same [`Split`] (kd-tree,
//!    visibility order, footprints: deterministic functions of the store and the request) and
//!    renders its region into its partial on a worker thread while the MPI thread watches for
//!    cancellation (below). Any error is kept, not returned.
//! 5. **Status.** Two `MPI_Allreduce`s every rank enters: the minimum of (the rank's number
//!    if it failed, else `u64::MAX`; its split's fingerprint), and the maximum of (the
//!    fingerprint; whether rank 0 cancelled the frame). If a rank failed, the lowest failed
//!    rank sends its one-line error to rank 0 (a message rank 0 alone waits for); rank 0's
//!    frame fails with [`MpiError::Rank`] naming it, and every other rank's frame ends
//!    quietly; nothing is composited. Fingerprints that differ (ranks that see different
//!    stores) end the frame the same way; a cancelled frame ends as [`MpiError::Cancelled`]
//!    on every rank. The session goes on either way: rank 0's driver decides (`render` and
//!    `orbit` end the job, `serve` answers the client and waits for the next request).
//! 6. **Footprints.** One `MPI_Allgather` of each rank's footprint rectangle.
//! 7. **Compositing.** Binary swap with folding ([`crate::swap`]): folding is one blocking
//!    send from the second of a pair to the first, which blocks in the matching receive;
//!    each swap round is a pairwise exchange (non-blocking sends, blocking receives, wait), and
//!    the gather is one blocking send from every virtual rank to rank 0, which receives them
//!    in a fixed order. A partial travels as two messages with one tag, its rectangle then
//!    its values (MPI keeps their order); each tag names the phase and round.
//! 8. **Stats.** Every rank but 0 sends its stats (JSON bytes) to rank 0, which receives
//!    them in rank order and has the image and the [`Summary`].
//!
//! # Cancellation
//!
//! While its region renders (step 4), each rank's MPI thread polls every millisecond: rank 0
//! its frame's [`CancelToken`] (a newer request of the same client, Ctrl-C), every other rank
//! for a cancel message from rank 0 (`MPI_Iprobe`). When rank 0's token is set it posts one
//! non-blocking cancel message to every other rank, once per frame, and stops its own part; a
//! rank that receives it stops its part. Rank 0 says in step 5 whether it sent them; a rank
//! that has not received its message by then receives it there (it was sent), so no cancel
//! message outlives its frame, and rank 0 completes its sends after step 5. A cancellation
//! that comes after rank 0's own part is done does not stop the others' (rank 0 is in step
//! 5's collective by then); that frame ends whole.
//!
//! # Why it cannot deadlock
//!
//! Every rank enters the collectives of steps 1–3, 5 and 6 in the same order, whatever
//! happened in steps 2 and 4 (a failure or a cancellation is carried to the next collective,
//! never returned early). A cancel message is non-blocking to send and received by a probe or
//! after step 5, which its sender enters without waiting for the receipt. In step 7 a pair's
//! partners are each other's only peer in a round and both post their receive after a
//! non-blocking send; a folded rank's send is matched by its partner's first receive; the
//! gather and step 8 are many-to-one with rank 0 receiving from each sender exactly once, in
//! an order fixed in advance, while no sender waits for anything else. So every blocking
//! call has a matching call on a rank that reaches it without waiting on the first.
//!
//! # Shutdown and failures
//!
//! [`session`] initialises MPI (funnelled: only the calling thread calls MPI; the renderer's
//! pools and the region's worker thread do not, nor does `serve`'s server, which hands
//! requests to the MPI thread) and finalises it before it returns. Failures every rank learns
//! together (steps 1, 2, 5) end the session through `End`; rank 0 prints the job's one error
//! line, then every rank meets in a barrier, so the line is out before any rank exits (a
//! launcher reports exits with its own lines). An error in steps 3, 7 or 8 (a message that
//! cannot be decoded — a bug) cannot be learned by the other ranks, which may be blocked on
//! the failing one: the rank prints its one line and calls `MPI_Abort`, which ends every rank
//! with a non-zero status. A rank that dies (killed, out of memory) is ended by the launcher,
//! which ends the others (`mpirun`, `srun`; `crates/cli/tests/mpi.rs` kills a rank of a running
//! orbit: the job ends within about a second, non-zero, with no output). Open MPI 4.1's
//! `mpirun` itself can hang after every rank has ended when a rank dies during `MPI_Init`
//! (a PMIx "UNREACHABLE" error on its side; seen here in 2 of 17 tries of a kill within
//! milliseconds of the start). Rank 0 writes the outputs only after an image
//! is complete.

use std::fmt::Display;
use std::time::{Duration, Instant};

use brickcast_exec::{CancelToken, ExecError, Renderer};
use brickcast_render::Image;
use brickcast_request::FrameSpec;
use brickcast_store::MmapChoice;
use mpi::collective::SystemOperation;
use mpi::request::{Request, StaticScope};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::composite::Partial;
use crate::error::MpiError;
use crate::job::{Job, JobMessage};
use crate::mpi_exchange::MpiExchange;
use crate::rank::{open_input, render_one, render_rank_keeping, Opened, RankStats, Split};
use crate::rect::Rect;
use crate::step::Step;
use crate::summary::Summary;
use crate::swap::composite;

/// Tags outside the compositing phases' ([`crate::swap`]).
const TAG_ERROR: i32 = 100;
const TAG_STATS: i32 = 101;
const TAG_CANCEL: i32 = 102;
/// A cancel message's bytes (static: its non-blocking sends outlive the call that posts them).
static CANCEL: [u8; 1] = [1];
/// How often a rank's MPI thread looks for a cancellation while its region renders.
const POLL: Duration = Duration::from_millis(1);

/// What rank 0 has at the end of a frame.
pub struct Finished {
    pub image: Image,
    pub summary: Summary,
}

/// Runs a session on this rank (see the module documentation). `root` is called on rank 0
/// only: the job, or why there is none. `mmap` gives the mapping of the job's inputs (the
/// caller's promise). `drive` is called on rank 0 only, with the [`Driver`] through which it
/// renders frames on every rank; its error is printed by rank 0 as the job's one line
/// (`brickcast: error: …`, `{:#}`) before any rank exits. Returns `drive`'s value on rank 0,
/// `None` elsewhere; a failed session is [`MpiError::Quiet`] on every rank, rank 0 having
/// printed its line before any rank finalised MPI.
pub fn session<T, E: Display>(
    root: impl FnOnce() -> Result<Job, String>,
    mmap: impl Fn(&Job) -> MmapChoice,
    drive: impl FnOnce(&mut Driver<'_>) -> Result<T, E>,
) -> Result<Option<T>, MpiError> {
    let started = Instant::now();
    let (universe, _) = mpi::initialize_with_threading(Threading::Funneled)
        .ok_or_else(|| MpiError::Internal("MPI was initialised already".into()))?;
    let world = universe.world();
    let result = match run_session(&world, root, mmap, drive, started) {
        // Rank 0 says why the job failed, as one write, before any rank exits (the launcher
        // reports the exits, and its lines would interleave with a later one).
        Err(e) if world.rank() == 0 && !matches!(e, MpiError::Quiet) => {
            say(&e.to_string());
            Err(MpiError::Quiet)
        }
        r => r,
    };
    // Every path that reaches here does so on every rank (§ Shutdown).
    world.barrier();
    drop(universe);
    result
}

/// One distributed frame: [`session`] with a driver that renders the job's frame of its first
/// input. Rank 0 gets the image and stats.
pub fn render(
    root: impl FnOnce() -> Result<Job, String>,
    mmap: impl Fn(&Job) -> MmapChoice,
) -> Result<Option<Finished>, MpiError> {
    session(root, mmap, |d| {
        let frame = d.job().frame.clone();
        d.frame(0, &frame, &CancelToken::new())
    })
}

/// `brickcast: error: LINE` as one write.
fn say(line: &str) {
    let line = format!("brickcast: error: {line}\n");
    let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
}

/// Rank 0's end of a session: each [`Driver::frame`] renders one frame on every rank.
pub struct Driver<'a> {
    world: &'a SimpleCommunicator,
    job: &'a Job,
    opened: &'a mut [Opened],
    /// The session's start, for the first frame's `total_s`.
    started: Option<Instant>,
}

impl Driver<'_> {
    /// The session's job.
    pub fn job(&self) -> &Job {
        self.job
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.world.size() as usize
    }

    /// Rank 0's renderer of input `input` (its store's header, levels and channels).
    pub fn renderer(&self, input: usize) -> Option<&Renderer> {
        self.opened.get(input).map(|o| &o.renderer)
    }

    /// Renders `frame` of input `input` on every rank; setting `cancel` stops it on every
    /// rank ([`MpiError::Cancelled`]). A rank's failure is [`MpiError::Rank`] naming the
    /// lowest failed rank; the session goes on after either.
    pub fn frame(
        &mut self,
        input: usize,
        frame: &FrameSpec,
        cancel: &CancelToken,
    ) -> Result<Finished, MpiError> {
        let step = Step::Frame {
            input,
            frame: Box::new(frame.clone()),
        };
        broadcast(self.world, Some(&step))?;
        let started = self.started.take().unwrap_or_else(Instant::now);
        run_frame(self.world, self.opened, input, frame, cancel, started)?
            .ok_or_else(|| MpiError::Internal("rank 0 has no image".into()))
    }
}

/// Broadcasts `value` (given on rank 0) from rank 0 as its JSON's length then bytes; every
/// rank gets it decoded.
fn broadcast<T: Serialize + DeserializeOwned>(
    world: &SimpleCommunicator,
    value: Option<&T>,
) -> Result<T, MpiError> {
    let root = world.process_at_rank(0);
    let mut bytes = match value {
        Some(v) if world.rank() == 0 => {
            serde_json::to_vec(v).map_err(|e| MpiError::Job(e.to_string()))?
        }
        _ => Vec::new(),
    };
    let mut len = bytes.len() as u64;
    root.broadcast_into(&mut len);
    bytes.resize(len as usize, 0);
    root.broadcast_into(&mut bytes[..]);
    serde_json::from_slice(&bytes).map_err(|e| MpiError::Job(e.to_string()))
}

fn run_session<T, E: Display>(
    world: &SimpleCommunicator,
    root: impl FnOnce() -> Result<Job, String>,
    mmap: impl Fn(&Job) -> MmapChoice,
    drive: impl FnOnce(&mut Driver<'_>) -> Result<T, E>,
    started: Instant,
) -> Result<Option<T>, MpiError> {
    let rank = world.rank() as usize;
    let size = world.size() as usize;
    // 1. Job.
    let message = (rank == 0).then(|| match root() {
        Ok(job) => JobMessage::Job(Box::new(job)),
        Err(e) => JobMessage::Refused(e),
    });
    let job = match broadcast::<JobMessage>(world, message.as_ref()) {
        Ok(JobMessage::Refused(e)) if rank == 0 => return Err(MpiError::Refused(e)),
        Ok(JobMessage::Refused(_)) => return Err(MpiError::Quiet),
        Ok(JobMessage::Job(job)) => Ok(*job),
        Err(e) => Err(e),
    };
    // 2. Opening.
    let opened: Result<Vec<Opened>, MpiError> = job
        .as_ref()
        .map_err(|e| MpiError::Job(e.to_string()))
        .and_then(|job| {
            let m = mmap(job);
            job.inputs().map(|i| open_input(job, i, m)).collect()
        });
    let failed = status(
        world,
        opened.as_ref().err().map(|e| e.to_string()),
        None,
        false,
    );
    if let Some(e) = failed.error(rank, size) {
        return Err(e);
    }
    let (Ok(job), Ok(mut opened)) = (job, opened) else {
        return Err(MpiError::Internal(
            "a failure the ranks did not agree on".into(),
        ));
    };
    // 3. Steps.
    if rank == 0 {
        let mut driver = Driver {
            world,
            job: &job,
            opened: &mut opened,
            started: Some(started),
        };
        let out = drive(&mut driver);
        if let Err(e) = &out {
            say(&format!("{e:#}"));
        }
        broadcast(
            world,
            Some(&Step::End {
                failed: out.is_err(),
            }),
        )?;
        return out.map(Some).map_err(|_| MpiError::Quiet);
    }
    loop {
        match broadcast::<Step>(world, None) {
            Ok(Step::Frame { input, frame }) => {
                // Rank 0 learns of every failure (step 5); this rank's part is done.
                let _ = run_frame(
                    world,
                    &mut opened,
                    input,
                    &frame,
                    &CancelToken::new(),
                    Instant::now(),
                );
            }
            Ok(Step::End { failed }) => {
                return if failed {
                    Err(MpiError::Quiet)
                } else {
                    Ok(None)
                }
            }
            Err(e) => abort(world, rank, size, &e),
        }
    }
}

/// What step 5 found.
struct Status {
    /// The lowest failed rank, and (on rank 0) its message.
    failed: Option<(usize, String)>,
    /// Whether every rank's split has the same fingerprint.
    agree: bool,
    /// Whether rank 0 cancelled the frame (sent its cancel messages).
    cancelled: bool,
}

impl Status {
    /// The frame's (or opening's) error on this rank: [`MpiError::Rank`] on rank 0 and
    /// [`MpiError::Quiet`] elsewhere when a rank failed.
    fn error(&self, rank: usize, size: usize) -> Option<MpiError> {
        let (failed, message) = self.failed.clone()?;
        Some(if rank == 0 {
            MpiError::Rank {
                rank: failed,
                size,
                message,
            }
        } else {
            MpiError::Quiet
        })
    }
}

/// Step 5 (and the opening's check): every rank enters it with its own error (if any), its
/// split's fingerprint and (rank 0) whether it cancelled the frame.
fn status(
    world: &SimpleCommunicator,
    error: Option<String>,
    fingerprint: Option<u64>,
    cancelled: bool,
) -> Status {
    let rank = world.rank() as usize;
    let root = world.process_at_rank(0);
    let mine = [
        if error.is_some() {
            rank as u64
        } else {
            u64::MAX
        },
        fingerprint.unwrap_or(u64::MAX),
    ];
    let mut mins = [0u64; 2];
    world.all_reduce_into(&mine[..], &mut mins[..], SystemOperation::min());
    let mine = [fingerprint.unwrap_or(0), cancelled as u64];
    let mut maxs = [0u64; 2];
    world.all_reduce_into(&mine[..], &mut maxs[..], SystemOperation::max());
    let agree = fingerprint.is_none() || mins[1] == maxs[0];
    let mut failed = None;
    if mins[0] != u64::MAX {
        let lowest = mins[0] as usize;
        if rank == lowest && rank != 0 {
            let text = error.clone().unwrap_or_default().into_bytes();
            root.send_with_tag(&text[..], TAG_ERROR);
        }
        let message = match (rank, lowest) {
            (0, 0) => error.unwrap_or_default(),
            (0, _) => {
                let (text, _) = world
                    .process_at_rank(lowest as i32)
                    .receive_vec_with_tag::<u8>(TAG_ERROR);
                String::from_utf8_lossy(&text).into_owned()
            }
            _ => String::new(),
        };
        failed = Some((lowest, message));
    }
    Status {
        failed,
        agree,
        cancelled: maxs[1] != 0,
    }
}

/// A rank's state after step 4.
struct Work {
    split: Option<Split>,
    partial: Partial,
    /// The region image's memory, reused for the composited image on rank 0.
    buffer: Vec<f32>,
    stats: RankStats,
    /// One rank: the frame's own image.
    whole: Option<Image>,
}

/// Step 4 on this rank: the frame built from `spec`, split and rendered (its region's part).
fn work(
    o: &mut Opened,
    spec: &FrameSpec,
    size: usize,
    rank: usize,
    cancel: &CancelToken,
    poll: impl FnMut(),
) -> Result<Work, MpiError> {
    o.frame = o.frame_for(spec)?;
    let o = &*o;
    watch(
        || {
            if size == 1 {
                let (image, stats) = render_one(o, cancel)?;
                return Ok(Work {
                    split: None,
                    partial: Partial::empty(1),
                    buffer: Vec::new(),
                    stats,
                    whole: Some(image),
                });
            }
            let split = Split::new(o, size)?;
            let (partial, stats, buffer) = render_rank_keeping(o, &split, rank, cancel)?;
            Ok(Work {
                split: Some(split),
                partial,
                buffer,
                stats,
                whole: None,
            })
        },
        poll,
    )
}

/// Runs `work` on a worker thread while this (the MPI) thread calls `poll` every
/// [`POLL`], and once more when it is done.
fn watch<R: Send>(work: impl FnOnce() -> R + Send, mut poll: impl FnMut()) -> R {
    std::thread::scope(|s| {
        let worker = s.spawn(work);
        while !worker.is_finished() {
            poll();
            std::thread::sleep(POLL);
        }
        poll();
        worker
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

/// Steps 4–8 of one frame on this rank. Rank 0 gets the image and stats.
fn run_frame(
    world: &SimpleCommunicator,
    opened: &mut [Opened],
    input: usize,
    spec: &FrameSpec,
    cancel: &CancelToken,
    started: Instant,
) -> Result<Option<Finished>, MpiError> {
    let rank = world.rank() as usize;
    let size = world.size() as usize;
    let root = world.process_at_rank(0);
    let frame_started = Instant::now();
    // 4. The frame, watched for cancellation.
    let mine = if rank == 0 {
        cancel.clone()
    } else {
        CancelToken::new()
    };
    let mut sends: Vec<Request<'static, [u8], StaticScope>> = Vec::new();
    let mut received = false;
    let poll = || {
        if rank == 0 {
            if cancel.is_cancelled() && sends.is_empty() {
                for r in 1..size {
                    sends.push(world.process_at_rank(r as i32).immediate_send_with_tag(
                        StaticScope,
                        &CANCEL[..],
                        TAG_CANCEL,
                    ));
                }
            }
        } else if !received && root.immediate_probe_with_tag(TAG_CANCEL).is_some() {
            let _ = root.receive_vec_with_tag::<u8>(TAG_CANCEL);
            received = true;
            mine.cancel();
        }
    };
    let local = match opened.get_mut(input) {
        Some(o) => work(o, spec, size, rank, &mine, poll),
        None => Err(MpiError::Internal(format!("no input {input}"))),
    };
    let sent = rank == 0 && cancel.is_cancelled();
    // 5. Status.
    let interrupted = matches!(local, Err(MpiError::Exec(ExecError::Interrupted)));
    let error = match &local {
        Err(e) if !interrupted => Some(e.to_string()),
        _ => None,
    };
    let fingerprint = local
        .as_ref()
        .ok()
        .and_then(|l| l.split.as_ref())
        .map(Split::fingerprint);
    let st = status(world, error, fingerprint, sent);
    for s in sends {
        s.wait();
    }
    if st.cancelled && rank != 0 && !received {
        let _ = root.receive_vec_with_tag::<u8>(TAG_CANCEL);
    }
    if let Some(e) = st.error(rank, size) {
        return Err(e);
    }
    if st.cancelled || interrupted {
        return Err(MpiError::Cancelled);
    }
    let mut local = local?;
    if !st.agree {
        return Err(if rank == 0 {
            MpiError::Internal(
                "the ranks split the frame differently: do they all open the same store?".into(),
            )
        } else {
            MpiError::Quiet
        });
    }
    let o = &opened[input];
    if let Some(image) = local.whole.take() {
        let mut summary = Summary::new(vec![local.stats]);
        summary.width = image.width;
        summary.height = image.height;
        summary.level = summary.per_rank[0].region.map_or(0, |_| level_of(o));
        finish_summary(&mut summary, o, started, frame_started);
        return Ok(Some(Finished { image, summary }));
    }
    let split = local
        .split
        .as_ref()
        .ok_or_else(|| MpiError::Internal("no split on a rank of several".into()))?;
    // 6. Footprints.
    let r = local.partial.rect;
    let fp = [r.x0, r.y0, r.x1, r.y1];
    let mut all = vec![0u32; 4 * size];
    world.all_gather_into(&fp[..], &mut all[..]);
    let footprints: Vec<Rect> = all
        .chunks(4)
        .map(|c| Rect {
            x0: c[0],
            y0: c[1],
            x1: c[2],
            y1: c[3],
        })
        .collect();
    // 7. Compositing.
    let t = Instant::now();
    let (w, h) = (split.view.width, split.view.height);
    let order = split.order();
    let partial = std::mem::replace(&mut local.partial, Partial::empty(1));
    let mut ex = MpiExchange { world };
    let values = composite(
        &mut ex,
        rank,
        &order,
        &footprints,
        split.layout.op(),
        partial,
        Rect::full(w, h),
        std::mem::take(&mut local.buffer),
    )
    .unwrap_or_else(|e| abort(world, rank, size, &e));
    local.stats.composite_s = t.elapsed().as_secs_f64();
    // 8. Stats.
    if rank != 0 {
        let text = serde_json::to_vec(&local.stats).unwrap_or_default();
        root.send_with_tag(&text[..], TAG_STATS);
        return Ok(None);
    }
    let mut per_rank = vec![local.stats.clone()];
    for r in 1..size {
        let (text, _) = world
            .process_at_rank(r as i32)
            .receive_vec_with_tag::<u8>(TAG_STATS);
        let s: RankStats = serde_json::from_slice(&text).unwrap_or_else(|e| {
            abort(
                world,
                rank,
                size,
                &MpiError::Job(format!("rank {r}'s stats: {e}")),
            )
        });
        per_rank.push(s);
    }
    let values =
        values.unwrap_or_else(|| abort(world, rank, size, &MpiError::Internal("no image".into())));
    let image = split.layout.finish(w, h, &values);
    let mut summary = Summary::new(per_rank);
    summary.width = w;
    summary.height = h;
    summary.level = split.level;
    finish_summary(&mut summary, o, started, frame_started);
    Ok(Some(Finished { image, summary }))
}

fn level_of(o: &Opened) -> u32 {
    o.renderer.resolve_level(&o.frame).unwrap_or(0)
}

/// The fields rank 0 adds: mode, range, times.
fn finish_summary(s: &mut Summary, o: &Opened, started: Instant, frame_started: Instant) {
    s.frame_s = frame_started.elapsed().as_secs_f64();
    s.mode = format!("{:?}", o.frame.mode).to_lowercase();
    s.tf_range = brickcast_request::range_used(&o.frame, o.renderer.store().header());
    s.total_s = started.elapsed().as_secs_f64();
}

/// Prints this rank's error as one line and ends the whole job (see § Shutdown).
fn abort(world: &SimpleCommunicator, rank: usize, size: usize, e: &MpiError) -> ! {
    eprintln!("brickcast: error: rank {rank} of {size}: {e}");
    world.abort(1)
}
