//! How `bench in-place` prints its rows and the targets.

use std::io::Write;

use super::*;

pub(super) fn s3(s: &Summary) -> String {
    format!("{:.4} s ({:.4}–{:.4})", s.median, s.min, s.max)
}

pub(super) fn r2(s: &Summary) -> String {
    format!("{:.2} ({:.2}–{:.2})", s.median, s.min, s.max)
}

pub(super) fn print_first(out: &mut dyn Write, r: &FirstFrameRow) -> Result<(), BenchError> {
    let (a, b) = (&r.stages, &r.store_stages);
    writeln!(
        out,
        "first frame, {} ({}{}): in place {} (open {}), store {} (open {}); in place / store {}, with open {}; {} fetched, {} chunks decoded; in place: read {:.3} s, decode {:.3} s, readers' CPU {:.3} s, render busy {:.3} s, stall {:.3} s, {} bricks read, {} skipped; store: read {:.3} s, decode {:.3} s, readers' CPU {:.3} s, render busy {:.3} s, {} bricks; images identical: {}",
        r.image,
        human_bytes(r.image_bytes),
        if r.indexed { ", indexed" } else { ", NO INDEX" },
        s3(&r.frame_s),
        s3(&r.open_s),
        s3(&r.store_frame_s),
        s3(&r.store_open_s),
        r2(&r.ratio),
        r2(&r.ratio_with_open),
        human_bytes(a.bytes_fetched),
        r.chunks_decoded,
        a.io_read_s,
        a.io_decode_s,
        a.io_cpu_s,
        a.render_busy_s,
        a.stall_s,
        a.bricks_read,
        a.bricks_skipped,
        b.io_read_s,
        b.io_decode_s,
        b.io_cpu_s,
        b.render_busy_s,
        b.bricks_read,
        r.identical
    )
    .map_err(BenchError::Print)
}

pub(super) fn print_turntable(out: &mut dyn Write, r: &TurntableRow) -> Result<(), BenchError> {
    let (a, b) = (&r.stages, &r.store_stages);
    writeln!(
        out,
        "turntable of {} frames: frames 2–{} in place {}, store {}; in place / store {}; first frame {:.3} s vs {:.3} s; frames 2–{}: {} fetched, {} chunks decoded, {} of bricks read in place, {} from the store; per frame in place: read {:.4} s, decode {:.4} s, render busy {:.4} s, stall {:.4} s; store: render busy {:.4} s; chunk cache {}; images identical: {}",
        r.frames,
        r.frames,
        s3(&r.frame_s),
        s3(&r.store_frame_s),
        r2(&r.ratio),
        r.first_frame_s,
        r.store_first_frame_s,
        r.frames,
        human_bytes(r.bytes_fetched),
        r.chunks_decoded,
        human_bytes(r.bytes_read),
        human_bytes(r.store_bytes_read),
        a.io_read_s,
        a.io_decode_s,
        a.render_busy_s,
        a.stall_s,
        b.render_busy_s,
        human_bytes(r.chunk_cache_bytes),
        r.identical
    )
    .map_err(BenchError::Print)
}

pub(super) fn print_http(out: &mut dyn Write, r: &HttpRow) -> Result<(), BenchError> {
    writeln!(
        out,
        "over HTTP ({}, {} readers{}): first progressive image (open included) {}, level {}, {} fetched by then; open {}; whole progressive render {}, {} fetched; last pass identical to the store's frame: {}",
        r.url,
        r.readers,
        if r.indexed { ", indexed" } else { ", no index" },
        s3(&r.first_image_s),
        r.first_level,
        human_bytes(r.first_bytes_fetched),
        s3(&r.open_s),
        s3(&r.total_s),
        human_bytes(r.total_bytes_fetched),
        r.identical
    )
    .map_err(BenchError::Print)
}

pub(super) fn print_targets(
    out: &mut dyn Write,
    first: &[FirstFrameRow],
    turntable: Option<&TurntableRow>,
    http: Option<&HttpRow>,
    index: Option<&IndexRow>,
) -> Result<(), BenchError> {
    let mark = |ok: bool| if ok { "met" } else { "NOT met" };
    let mut lines = Vec::new();
    if let Some(r) = first.first() {
        lines.push(format!(
            "T1 first frame in place ≤ {TARGET_FIRST_FRAME}× the store's: {:.2}: {}",
            r.ratio.median,
            mark(r.ratio.median <= TARGET_FIRST_FRAME)
        ));
    }
    if let Some(t) = turntable {
        lines.push(format!(
            "T2 turntable frames 2–{} ≤ {TARGET_TURNTABLE}× the store's: {:.2}: {}",
            t.frames,
            t.ratio.median,
            mark(t.ratio.median <= TARGET_TURNTABLE)
        ));
    }
    if let Some(r) = first.get(1) {
        lines.push(format!(
            "T3 first frame of the second image ≤ {TARGET_PLANES}× the store's: {:.2}: {}",
            r.ratio.median,
            mark(r.ratio.median <= TARGET_PLANES)
        ));
    }
    if let Some(h) = http {
        lines.push(format!(
            "T4 first progressive image over HTTP ≤ {TARGET_HTTP_FIRST_S} s: {:.3} s, {} fetched: {}",
            h.first_image_s.median,
            human_bytes(h.first_bytes_fetched),
            mark(h.first_image_s.median <= TARGET_HTTP_FIRST_S)
        ));
    }
    if let Some(i) = index {
        lines.push(format!(
            "T5 index at least as fast as convert, file < 1 % of the image: convert/index {:.2}, {:.4} %: {}",
            i.speedup.median,
            100.0 * i.share,
            mark(i.speedup.median >= 1.0 && i.share < TARGET_INDEX_SHARE)
        ));
    }
    for l in lines {
        writeln!(out, "{l}").map_err(BenchError::Print)?;
    }
    Ok(())
}
