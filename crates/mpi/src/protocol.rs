//! The rank protocol: one distributed frame over MPI (`mpirun -n N brickcast render …`).
//!
//! # Who sends what
//!
//! 1. **Job.** Rank 0 builds the [`Job`] from its command line (or the reason it refuses
//!    it) and broadcasts it as JSON: its length (`u64`), then its bytes — two
//!    `MPI_Bcast`s every rank enters. Every rank decodes it; a refusal ends the job on every
//!    rank (rank 0 prints the refusal).
//! 2. **Local work, no messages.** Every rank opens the store, builds the frame, computes
//!    the same [`Split`] (kd-tree, visibility order, footprints: deterministic functions of
//!    the store and the request) and renders its region into its partial. Any error is
//!    kept, not returned.
//! 3. **Status.** Two `MPI_Allreduce`s every rank enters: the minimum of (the rank's number
//!    if it failed, else `u64::MAX`; its split's fingerprint) and the maximum of the
//!    fingerprint. If a rank failed, the lowest failed rank sends its one-line error to rank
//!    0 (a point-to-point message rank 0 alone waits for), rank 0 returns
//!    [`MpiError::Rank`] naming it, every other rank returns [`MpiError::Quiet`]; nothing is
//!    composited and no image is written. Fingerprints that differ (ranks that see
//!    different stores) end the job the same way.
//! 4. **Footprints.** One `MPI_Allgather` of each rank's footprint rectangle.
//! 5. **Compositing.** Binary swap with folding ([`crate::swap`]): folding is one blocking
//!    send from the second of a pair to the first, which blocks in the matching receive;
//!    each swap round is a pairwise exchange (non-blocking sends, blocking receives, wait), and
//!    the gather is one blocking send from every virtual rank to rank 0, which receives them
//!    in a fixed order. A partial travels as two messages with one tag, its rectangle then
//!    its values (MPI keeps their order); each tag names the phase and round.
//! 6. **Stats.** Every rank but 0 sends its stats (JSON bytes) to rank 0, which receives
//!    them in rank order and returns the image and the [`Summary`].
//!
//! # Why it cannot deadlock
//!
//! Every rank enters the collectives of steps 1, 3 and 4 in the same order, whatever
//! happened in step 2 (a failure is carried to step 3, never returned early). In step 5 a
//! pair's partners are each other's only peer in a round and both post their receive after
//! a non-blocking send; a folded rank's send is matched by its partner's first receive; the
//! gather and step 6 are many-to-one with rank 0 receiving from each sender exactly once, in
//! an order fixed in advance, while no sender waits for anything else. So every blocking
//! call has a matching call on a rank that reaches it without waiting on the first.
//!
//! # Shutdown and failures
//!
//! [`render`] initialises MPI (funnelled: only the calling thread calls MPI; the renderer's
//! pools do not) and finalises it before it returns, on success and on the failures of
//! steps 1–3, which every rank learns together: rank 0 prints the job's one error line, then
//! every rank meets in a barrier, so the line is out before any rank exits (a launcher
//! reports exits with its own lines). An error in steps 5–6 (a message that cannot
//! be decoded — a bug) cannot be learned by the other ranks, which may be blocked on the
//! failing one: the rank prints its one line and calls `MPI_Abort`, which ends every rank
//! with a non-zero status. A rank that dies (killed, out of memory) is ended by the launcher,
//! which ends the others (`mpirun`, `srun`). Rank 0 writes the outputs only after the image is
//! complete.

use std::time::Instant;

use brickcast_exec::CancelToken;
use brickcast_render::Image;
use brickcast_store::MmapChoice;
use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;

use crate::composite::Partial;
use crate::error::MpiError;
use crate::exchange::Exchange;
use crate::job::{Job, JobMessage};
use crate::rank::{open, render_one, render_rank_keeping, Opened, RankStats, Split};
use crate::rect::Rect;
use crate::summary::Summary;
use crate::swap::composite;

/// Tags outside the compositing phases' ([`crate::swap`]).
const TAG_ERROR: i32 = 100;
const TAG_STATS: i32 = 101;

/// Environment variables by which launchers tell a process it is one rank of a job: Open MPI
/// (`mpirun`), PMIx (`srun --mpi=pmix`, Open MPI 5), PMI-1/2 (MPICH's Hydra, `srun
/// --mpi=pmi2`).
const RANK_VARIABLES: [&str; 3] = ["OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"];

/// Whether this process was started by an MPI launcher (then `render` runs distributed).
pub fn launched() -> bool {
    launched_rank().is_some()
}

/// This process's rank as the launcher's environment gives it, before MPI starts.
pub fn launched_rank() -> Option<usize> {
    RANK_VARIABLES
        .iter()
        .find_map(|v| std::env::var(v).ok().and_then(|s| s.trim().parse().ok()))
}

/// The job's rank count as the launcher's environment gives it (Open MPI, MPICH's Hydra,
/// Slurm), before MPI starts.
pub fn launched_size() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_NTASKS"]
        .iter()
        .find_map(|v| std::env::var(v).ok().and_then(|s| s.trim().parse().ok()))
}

/// What rank 0 has at the end of a frame.
pub struct Finished {
    pub image: Image,
    pub summary: Summary,
}

/// Runs one distributed frame on this rank (see the module documentation). `root` is called
/// on rank 0 only: the job, or why there is none. `mmap` gives the mapping of the job's
/// store (the caller's promise). Returns the image and stats on rank 0, `None` elsewhere; a
/// failed job is [`MpiError::Quiet`] on every rank, rank 0 having printed its one line
/// (`brickcast: error: rank R of N: …`) before any rank finalised MPI.
pub fn render(
    root: impl FnOnce() -> Result<Job, String>,
    mmap: impl Fn(&Job) -> MmapChoice,
) -> Result<Option<Finished>, MpiError> {
    let started = Instant::now();
    let (universe, _) = mpi::initialize_with_threading(Threading::Funneled)
        .ok_or_else(|| MpiError::Internal("MPI was initialised already".into()))?;
    let world = universe.world();
    let result = match run(&world, root, mmap, started) {
        // Rank 0 says why the job failed, as one write, before any rank exits (the launcher
        // reports the exits, and its lines would interleave with a later one).
        Err(e) if world.rank() == 0 && !matches!(e, MpiError::Quiet) => {
            let line = format!("brickcast: error: {e}\n");
            let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
            Err(MpiError::Quiet)
        }
        r => r,
    };
    // Every path that reaches here does so on every rank (§ Shutdown).
    world.barrier();
    drop(universe);
    result
}

/// A rank's state after step 2.
struct Local {
    opened: Opened,
    split: Option<Split>,
    partial: Partial,
    /// The region image's memory, reused for the composited image on rank 0.
    buffer: Vec<f32>,
    stats: RankStats,
    /// One rank: the frame's own image.
    whole: Option<Image>,
}

fn run(
    world: &SimpleCommunicator,
    root: impl FnOnce() -> Result<Job, String>,
    mmap: impl Fn(&Job) -> MmapChoice,
    started: Instant,
) -> Result<Option<Finished>, MpiError> {
    let rank = world.rank() as usize;
    let size = world.size() as usize;
    let root_process = world.process_at_rank(0);
    // 1. Job.
    let mut bytes = if rank == 0 {
        let message = match root() {
            Ok(job) => JobMessage::Job(Box::new(job)),
            Err(e) => JobMessage::Refused(e),
        };
        serde_json::to_vec(&message).map_err(|e| MpiError::Job(e.to_string()))?
    } else {
        Vec::new()
    };
    let mut len = bytes.len() as u64;
    root_process.broadcast_into(&mut len);
    bytes.resize(len as usize, 0);
    root_process.broadcast_into(&mut bytes[..]);
    let frame_started = Instant::now();
    let job = match serde_json::from_slice::<JobMessage>(&bytes) {
        Ok(JobMessage::Refused(e)) if rank == 0 => return Err(MpiError::Refused(e)),
        Ok(JobMessage::Refused(_)) => return Err(MpiError::Quiet),
        Ok(JobMessage::Job(job)) => Ok(*job),
        Err(e) => Err(MpiError::Job(e.to_string())),
    };
    // 2. Local work.
    let cancel = CancelToken::new();
    let local = job.and_then(|job| {
        let t = Instant::now();
        let opened = open(&job, mmap(&job))?;
        let open_s = t.elapsed().as_secs_f64();
        if size == 1 {
            let (image, mut stats) = render_one(&opened, &cancel)?;
            stats.open_s = open_s;
            return Ok(Local {
                opened,
                split: None,
                partial: Partial::empty(1),
                buffer: Vec::new(),
                stats,
                whole: Some(image),
            });
        }
        let split = Split::new(&opened, size)?;
        let (partial, mut stats, buffer) = render_rank_keeping(&opened, &split, rank, &cancel)?;
        stats.open_s = open_s;
        Ok(Local {
            opened,
            split: Some(split),
            partial,
            buffer,
            stats,
            whole: None,
        })
    });
    // 3. Status.
    let fingerprint = local
        .as_ref()
        .ok()
        .and_then(|l| l.split.as_ref())
        .map(Split::fingerprint);
    let mine = [
        if local.is_err() {
            rank as u64
        } else {
            u64::MAX
        },
        fingerprint.unwrap_or(u64::MAX),
    ];
    let mut mins = [0u64; 2];
    world.all_reduce_into(&mine[..], &mut mins[..], SystemOperation::min());
    let mut max = 0u64;
    world.all_reduce_into(&fingerprint.unwrap_or(0), &mut max, SystemOperation::max());
    if mins[0] != u64::MAX {
        let failed = mins[0] as usize;
        let message = local.as_ref().err().map(|e| e.to_string());
        if rank == failed && rank != 0 {
            let text = message.clone().unwrap_or_default().into_bytes();
            root_process.send_with_tag(&text[..], TAG_ERROR);
        }
        if rank != 0 {
            return Err(MpiError::Quiet);
        }
        let message = match message {
            Some(m) if failed == 0 => m,
            _ => {
                let (text, _) = world
                    .process_at_rank(failed as i32)
                    .receive_vec_with_tag::<u8>(TAG_ERROR);
                String::from_utf8_lossy(&text).into_owned()
            }
        };
        return Err(MpiError::Rank {
            rank: failed,
            size,
            message,
        });
    }
    let mut local = local?;
    if size > 1 && mins[1] != max {
        return if rank == 0 {
            Err(MpiError::Internal(
                "the ranks split the frame differently: do they all open the same store?".into(),
            ))
        } else {
            Err(MpiError::Quiet)
        };
    }
    if let Some(image) = local.whole.take() {
        let mut summary = Summary::new(vec![local.stats]);
        summary.width = image.width;
        summary.height = image.height;
        summary.level = summary.per_rank[0]
            .region
            .map_or(0, |_| level_of(&local.opened));
        finish_summary(&mut summary, &local.opened, started, frame_started);
        return Ok(Some(Finished { image, summary }));
    }
    let split = local
        .split
        .as_ref()
        .ok_or_else(|| MpiError::Internal("no split on a rank of several".into()))?;
    // 4. Footprints.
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
    // 5. Compositing.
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
    // 6. Stats.
    if rank != 0 {
        let text = serde_json::to_vec(&local.stats).unwrap_or_default();
        root_process.send_with_tag(&text[..], TAG_STATS);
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
    finish_summary(&mut summary, &local.opened, started, frame_started);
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

/// Partials as MPI messages: two messages with the same tag (MPI keeps their order between
/// one sender and one receiver), the rectangle (`[x0, y0, x1, y1]`, `u32`) and the values,
/// sent from the partial's own buffer where the part is whole rows of it.
struct MpiExchange<'a> {
    world: &'a SimpleCommunicator,
}

fn rect_message(r: &Rect) -> [u32; 4] {
    [r.x0, r.y0, r.x1, r.y1]
}

/// The partial of a received rectangle and values, checked against each other.
fn received(r: &[u32], data: Vec<f32>, k: usize, from: usize) -> Result<Partial, MpiError> {
    let bad = || MpiError::Internal(format!("a partial from rank {from} is malformed"));
    let [x0, y0, x1, y1] = <[u32; 4]>::try_from(r).map_err(|_| bad())?;
    let rect = Rect { x0, y0, x1, y1 };
    let rect = if rect.is_empty() {
        Rect::default()
    } else {
        rect
    };
    if data.len() != rect.area() * k {
        return Err(bad());
    }
    Ok(Partial { rect, k, data })
}

impl Exchange for MpiExchange<'_> {
    fn send(&mut self, to: usize, tag: i32, p: &Partial) -> Result<(), MpiError> {
        let peer = self.world.process_at_rank(to as i32);
        peer.send_with_tag(&rect_message(&p.rect)[..], tag);
        peer.send_with_tag(&p.data[..], tag);
        Ok(())
    }

    fn recv(&mut self, from: usize, tag: i32, k: usize) -> Result<Partial, MpiError> {
        let peer = self.world.process_at_rank(from as i32);
        let (r, _) = peer.receive_vec_with_tag::<u32>(tag);
        let (data, _) = peer.receive_vec_with_tag::<f32>(tag);
        received(&r, data, k, from)
    }

    fn exchange(
        &mut self,
        with: usize,
        tag: i32,
        p: &Partial,
        part: &Rect,
    ) -> Result<Partial, MpiError> {
        let part = p.rect.intersect(part);
        let copy;
        let values: &[f32] = match p.rows(&part) {
            Some(rows) => rows,
            None => {
                copy = p.clip(&part);
                &copy.data
            }
        };
        let head = rect_message(&part);
        let peer = self.world.process_at_rank(with as i32);
        let (r, data) = mpi::request::scope(|scope| {
            let a = peer.immediate_send_with_tag(scope, &head[..], tag);
            let b = peer.immediate_send_with_tag(scope, values, tag);
            let (r, _) = peer.receive_vec_with_tag::<u32>(tag);
            let (data, _) = peer.receive_vec_with_tag::<f32>(tag);
            a.wait();
            b.wait();
            (r, data)
        });
        received(&r, data, p.k, with)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn received_partials_are_checked() {
        let r = Rect {
            x0: 3,
            y0: 1,
            x1: 5,
            y1: 2,
        };
        let p = received(&rect_message(&r), vec![0.1, 0.2, 0.3, 0.4], 2, 1).unwrap();
        assert_eq!((p.rect, p.data.len()), (r, 4));
        assert_eq!(
            received(&[0, 0, 0, 0], vec![], 4, 1).unwrap(),
            Partial::empty(4)
        );
        assert!(received(&rect_message(&r), vec![0.0; 3], 2, 1).is_err());
        assert!(received(&[0], vec![], 1, 1).is_err());
    }
}
