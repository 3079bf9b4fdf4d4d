//! Binary swap with folding: the partials of N ranks composited in visibility order, each
//! rank ending with one piece of the image, then the pieces gathered on rank 0.
//!
//! With `P` ranks in visibility order (front to back), `p2` the largest power of two `≤ P` and
//! `e = P − p2`:
//!
//! 1. **Fold.** Positions `2j` and `2j + 1` for `j < e` merge: the second sends its partial to
//!    the first, which composites it behind its own. The `p2` ranks left are *virtual ranks*
//!    `v`, still in visibility order (`v < e`: positions `2v, 2v+1`; else position `v + e`).
//! 2. **Swap.** Every virtual rank starts with the same piece, the union of all footprints.
//!    In round `r` virtual rank `v` pairs with `v ^ 2^r`; both halve their piece
//!    ([`Rect::halves`]), the lower of the two keeps the first half, and each sends the other
//!    the part of its data inside the half it gives up — only its data's rectangle, so empty
//!    pixels are not sent — and composites what it receives (the lower virtual rank's data is
//!    in front: after round `r` a virtual rank holds the composite of an aligned block of
//!    `2^(r+1)` consecutive positions). After `log2 p2` rounds each holds the final image of
//!    `1/p2` of the piece.
//! 3. **Gather.** Every virtual rank but rank 0 sends its piece to rank 0, which receives them
//!    in virtual-rank order and pastes them into the image.
//!
//! The algorithm is written against [`Exchange`], so the test suite runs it over threads and
//! channels; [`crate::protocol`] runs it over MPI.

use crate::composite::{Op, Partial};
use crate::error::MpiError;
use crate::exchange::Exchange;
use crate::rect::Rect;

/// Message tags of the phases (a message is only ever matched within its phase).
pub const TAG_FOLD: i32 = 1;
/// Round `r` of the swap uses `TAG_SWAP + r`.
pub const TAG_SWAP: i32 = 16;
pub const TAG_GATHER: i32 = 64;

/// Composites the partials of every rank; `order` lists the ranks front to back, `mine` is
/// rank `me`'s partial, `footprints[r]` rank r's rectangle. Returns the whole image (a partial
/// over `full`) on rank 0, `None` elsewhere; rank 0 composes it in `buffer` (any vector:
/// its memory is reused).
#[allow(clippy::too_many_arguments)]
pub fn composite<E: Exchange>(
    ex: &mut E,
    me: usize,
    order: &[usize],
    footprints: &[Rect],
    op: Op,
    mine: Partial,
    full: Rect,
    buffer: Vec<f32>,
) -> Result<Option<Partial>, MpiError> {
    let k = mine.k;
    let p = order.len();
    let pos = order
        .iter()
        .position(|&r| r == me)
        .ok_or_else(|| MpiError::Internal(format!("rank {me} is not in the visibility order")))?;
    let p2 = if p == 0 {
        0
    } else {
        1usize << (usize::BITS - 1 - p.leading_zeros())
    };
    let e = p - p2;
    let actual = |v: usize| if v < e { order[2 * v] } else { order[v + e] };
    // 1. Fold.
    let (v, mut held) = if pos < 2 * e {
        if pos % 2 == 1 {
            ex.send(order[pos - 1], TAG_FOLD, &mine)?;
            return gather(ex, me, None, p2, &actual, k, full, buffer);
        }
        let back = ex.recv(order[pos + 1], TAG_FOLD, k)?;
        (pos / 2, Partial::combine_owned(op, mine, back))
    } else {
        (pos - e, mine)
    };
    // 2. Swap.
    let mut piece = footprints.iter().fold(Rect::default(), |u, r| u.union(r));
    held = held.restrict(&piece);
    let mut r: i32 = 0;
    while (1usize << r) < p2 {
        let partner = v ^ (1 << r);
        let (first, second) = piece.halves();
        let (keep, give) = if v < partner {
            (first, second)
        } else {
            (second, first)
        };
        let incoming = ex.exchange(actual(partner), TAG_SWAP + r, &held, &give)?;
        let kept = held.restrict(&keep);
        held = if v < partner {
            Partial::combine_owned(op, kept, incoming)
        } else {
            Partial::combine_owned(op, incoming, kept)
        };
        piece = keep;
        r += 1;
    }
    gather(ex, me, Some(held), p2, &actual, k, full, buffer)
}

/// Step 3: the pieces of the virtual ranks to rank 0, pasted into `buffer` (reused memory:
/// a fresh image's first touch costs more than the compositing).
#[allow(clippy::too_many_arguments)]
fn gather<E: Exchange>(
    ex: &mut E,
    me: usize,
    held: Option<Partial>,
    p2: usize,
    actual: &impl Fn(usize) -> usize,
    k: usize,
    full: Rect,
    mut buffer: Vec<f32>,
) -> Result<Option<Partial>, MpiError> {
    if me != 0 {
        if let Some(h) = held {
            ex.send(0, TAG_GATHER, &h)?;
        }
        return Ok(None);
    }
    buffer.clear();
    buffer.resize(full.area() * k, 0.0);
    let mut image = Partial {
        rect: full,
        k,
        data: buffer,
    };
    for v in 0..p2 {
        let r = actual(v);
        let piece = match (&held, r) {
            (Some(h), 0) => h.clone(),
            (None, 0) => return Err(MpiError::Internal("rank 0 holds no piece".into())),
            _ => ex.recv(r, TAG_GATHER, k)?,
        };
        if piece.rect.intersect(&full) == piece.rect {
            piece.paste(full.width(), &mut image.data);
        } else {
            piece.clip(&full).paste(full.width(), &mut image.data);
        }
    }
    Ok(Some(image))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::local::Local;

    /// Composites `partials` (index = rank) in `order` on threads; returns rank 0's image and
    /// the values sent.
    fn run(partials: Vec<Partial>, order: Vec<usize>, op: Op, full: Rect) -> (Partial, usize) {
        let n = partials.len();
        let fps: Vec<Rect> = partials.iter().map(|p| p.rect).collect();
        let handles: Vec<_> = partials
            .into_iter()
            .zip(Local::ranks(n))
            .enumerate()
            .map(|(me, (mine, mut ex))| {
                let order = order.clone();
                let fps = fps.clone();
                std::thread::spawn(move || {
                    let out =
                        composite(&mut ex, me, &order, &fps, op, mine, full, Vec::new()).unwrap();
                    (out, ex.sent)
                })
            })
            .collect();
        let mut image = None;
        let mut sent = 0;
        for h in handles {
            let (o, s) = h.join().unwrap();
            sent += s;
            if o.is_some() {
                image = o;
            }
        }
        (image.expect("rank 0 has the image"), sent)
    }

    /// A random partial over a random rectangle of a `w`×`h` image (alpha ≥ colour).
    fn partial(seed: u64, w: u32, h: u32, k: usize) -> Partial {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let x0 = (next() % w as u64) as u32;
        let y0 = (next() % h as u64) as u32;
        let x1 = x0 + 1 + (next() % (w - x0) as u64) as u32;
        let y1 = y0 + 1 + (next() % (h - y0) as u64) as u32;
        let rect = Rect {
            x0,
            y0,
            x1: x1.min(w),
            y1: y1.min(h),
        };
        let mut p = Partial::zeros(rect, k);
        for px in p.data.chunks_mut(k) {
            let a = (next() % 1000) as f32 / 1000.0;
            for (i, v) in px.iter_mut().enumerate() {
                *v = if i + 1 == k {
                    a
                } else {
                    a * (next() % 1000) as f32 / 1000.0
                };
            }
        }
        p
    }

    /// The serial composite in visibility order, pixel by pixel.
    fn serial(partials: &[Partial], order: &[usize], op: Op, full: Rect) -> Partial {
        let k = partials[0].k;
        let mut acc = Partial::zeros(full, k);
        for &r in order {
            let mut whole = Partial::zeros(full, k);
            partials[r].paste(full.width(), &mut whole.data);
            acc = Partial::combine(op, &acc, &whole);
        }
        acc
    }

    #[test]
    fn every_rank_count_gives_the_serial_composite() {
        let full = Rect::full(37, 23);
        for n in 1..=9usize {
            for (op, k) in [(Op::Over, 2), (Op::Over, 4), (Op::Max, 1), (Op::Screen, 4)] {
                let partials: Vec<Partial> = (0..n)
                    .map(|r| partial((n * 131 + r) as u64, 37, 23, k))
                    .collect();
                // A visibility order that is not the rank order.
                let mut order: Vec<usize> = (0..n).rev().collect();
                order.rotate_left(n / 3);
                let (got, _) = run(partials.clone(), order.clone(), op, full);
                let want = serial(&partials, &order, op, full);
                for (i, (g, w)) in got.data.iter().zip(&want.data).enumerate() {
                    assert!((g - w).abs() <= 1e-6, "n {n} {op:?} value {i}: {g} vs {w}");
                }
            }
        }
    }

    #[test]
    fn empty_pixels_are_not_sent() {
        // Two ranks with small footprints in opposite corners of a large image: far fewer
        // values travel than two whole images.
        let full = Rect::full(256, 256);
        let mut a = Partial::zeros(
            Rect {
                x0: 0,
                y0: 0,
                x1: 8,
                y1: 8,
            },
            2,
        );
        a.data.iter_mut().for_each(|v| *v = 0.5);
        let mut b = Partial::zeros(
            Rect {
                x0: 200,
                y0: 200,
                x1: 210,
                y1: 210,
            },
            2,
        );
        b.data.iter_mut().for_each(|v| *v = 0.25);
        let (img, sent) = run(vec![a.clone(), b.clone()], vec![0, 1], Op::Over, full);
        assert!(sent <= (64 + 100) * 2, "sent {sent} values");
        assert_eq!(img, serial(&[a, b], &[0, 1], Op::Over, full));
    }
}
