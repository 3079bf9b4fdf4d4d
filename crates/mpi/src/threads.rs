//! A distributed frame in one process: every rank's region rendered in turn, each on a
//! renderer of its own (as each rank has its own cache), and the partials composited by binary swap over threads ([`crate::local::Local`]) — the
//! same split, regions, partials, visibility order and compositing as over MPI, without
//! MPI. The test suite compares it with the one-process image for every rank count.

use brickcast_exec::CancelToken;
use brickcast_render::Image;

use crate::composite::Partial;
use crate::error::MpiError;
use crate::local::Local;
use crate::rank::{render_rank, Opened, RankStats, Split};
use crate::rect::Rect;
use crate::summary::Summary;
use crate::swap::composite;

/// The frame rendered as `ranks` ranks would render it, each rank's renderer opened by
/// `open` (every rank opens the same store and request).
pub fn render_local(
    open: impl Fn() -> Result<Opened, MpiError>,
    ranks: usize,
) -> Result<(Image, Summary), MpiError> {
    let cancel = CancelToken::new();
    let mut partials = Vec::with_capacity(ranks);
    let mut stats: Vec<RankStats> = Vec::with_capacity(ranks);
    let mut split = None;
    for r in 0..ranks {
        let o = open()?;
        let sp = Split::new(&o, ranks)?;
        let (p, s) = render_rank(&o, &sp, r, &cancel)?;
        partials.push(p);
        stats.push(s);
        split = Some(sp);
    }
    let split = split.ok_or_else(|| MpiError::Internal("no ranks".into()))?;
    let order = split.order();
    let footprints: Vec<Rect> = partials.iter().map(|p| p.rect).collect();
    let (w, h) = (split.view.width, split.view.height);
    let full = Rect::full(w, h);
    let op = split.layout.op();
    let results: Vec<Result<(Option<Partial>, f64), MpiError>> = std::thread::scope(|s| {
        let handles: Vec<_> = partials
            .into_iter()
            .zip(Local::ranks(ranks))
            .enumerate()
            .map(|(me, (mine, mut ex))| {
                let (order, footprints) = (&order, &footprints);
                s.spawn(move || {
                    let t = std::time::Instant::now();
                    let out =
                        composite(&mut ex, me, order, footprints, op, mine, full, Vec::new())?;
                    Ok((out, t.elapsed().as_secs_f64()))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(MpiError::Internal("a compositing thread panicked".into()))
                })
            })
            .collect()
    });
    let mut image = None;
    for (r, res) in results.into_iter().enumerate() {
        let (out, secs) = res?;
        stats[r].composite_s = secs;
        if out.is_some() {
            image = out;
        }
    }
    let values = image.ok_or_else(|| MpiError::Internal("rank 0 has no image".into()))?;
    let mut summary = Summary::new(stats);
    summary.width = w;
    summary.height = h;
    summary.level = split.level;
    Ok((split.layout.finish(w, h, &values), summary))
}
