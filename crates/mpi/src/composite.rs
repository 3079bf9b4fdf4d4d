//! Partial images and the operators that composite them.
//!
//! A [`Partial`] holds `k` f32 values per pixel of a rectangle; pixels outside it are the
//! operator's identity (all zeros: nothing accumulated), which is what a rank's rays that
//! take no sample finish with. The operators, `front` before `back` along every ray:
//!
//! * [`Op::Over`] (emission–absorption, iso; alpha last): `x = x_f + (1 − A_f)·x_b` for every
//!   value, alpha included — front-to-back compositing of two runs of samples.
//! * [`Op::Max`] (MIP): `max(x_f, x_b)`, exact.
//! * [`Op::Screen`] (additive): `x = x_f + (1 − x_f)·x_b` per value, the sample rule
//!   `1 − (1 − C)(1 − c)` applied to two runs.
//! * [`Op::Sum`] (average: a run's sum and count): `x_f + x_b` per value.
//! * [`Op::Attenuated`] (attenuated MIP: a run's attenuated maximum `M` and its sum
//!   `T = Σ s·h`): `M = max(M_f, M_b·exp(−A·T_f))`, `T = T_f + T_b` — the back run's samples
//!   have `T_f` more in front of them, which multiplies each weight `exp(−A·(T − 1))` by
//!   `exp(−A·T_f)`.
//!
//! Each is associative in exact arithmetic, so any grouping of adjacent partials in
//! visibility order (binary swap's) gives the image of one process up to f32 rounding; an
//! all-zero partial leaves the other unchanged bit for bit.

use crate::rect::Rect;

/// How two partials combine.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Op {
    Over,
    Max,
    Screen,
    Sum,
    /// `neg_attenuation`: `−A`.
    Attenuated {
        neg_attenuation: f32,
    },
}

/// Attenuated MIP's pair: `front` over `back` (`[M, T]` each).
#[inline]
fn attenuated(neg_a: f32, front: &[f32], back: &[f32]) -> [f32; 2] {
    let w = (neg_a * front[1]).exp();
    [front[0].max(back[0] * w), front[1] + back[1]]
}

impl Op {
    /// A row of pixels of `k` values: `front` over `back` into `back`, pixel by pixel as
    /// [`Op::blend`].
    #[inline]
    pub fn blend_row_under(self, front: &[f32], back: &mut [f32], k: usize) {
        match self {
            Op::Over => {
                for (f, b) in front.chunks_exact(k).zip(back.chunks_exact_mut(k)) {
                    let t = 1.0 - f[k - 1];
                    for i in 0..k {
                        b[i] = f[i] + t * b[i];
                    }
                }
            }
            Op::Max => {
                for (f, b) in front.iter().zip(back) {
                    *b = f.max(*b);
                }
            }
            Op::Screen => {
                for (f, b) in front.iter().zip(back) {
                    *b = f + (1.0 - f) * *b;
                }
            }
            Op::Sum => {
                for (f, b) in front.iter().zip(back) {
                    *b += f;
                }
            }
            Op::Attenuated { neg_attenuation } => {
                for (f, b) in front.chunks_exact(2).zip(back.chunks_exact_mut(2)) {
                    let v = attenuated(neg_attenuation, f, b);
                    b.copy_from_slice(&v);
                }
            }
        }
    }

    /// A row of pixels of `k` values: `front` (composited in place) over `back`, pixel by
    /// pixel as [`Op::blend`].
    #[inline]
    pub fn blend_row(self, front: &mut [f32], back: &[f32], k: usize) {
        match self {
            Op::Over => {
                for (f, b) in front.chunks_exact_mut(k).zip(back.chunks_exact(k)) {
                    let t = 1.0 - f[k - 1];
                    for i in 0..k {
                        f[i] += t * b[i];
                    }
                }
            }
            Op::Max => {
                for (f, b) in front.iter_mut().zip(back) {
                    *f = f.max(*b);
                }
            }
            Op::Screen => {
                for (f, b) in front.iter_mut().zip(back) {
                    *f += (1.0 - *f) * b;
                }
            }
            Op::Sum => {
                for (f, b) in front.iter_mut().zip(back) {
                    *f += b;
                }
            }
            Op::Attenuated { neg_attenuation } => {
                for (f, b) in front.chunks_exact_mut(2).zip(back.chunks_exact(2)) {
                    let v = attenuated(neg_attenuation, f, b);
                    f.copy_from_slice(&v);
                }
            }
        }
    }

    /// `front` composited with `back` (both `out.len()` values of one pixel) into `out`.
    #[inline]
    pub fn blend(self, front: &[f32], back: &[f32], out: &mut [f32]) {
        match self {
            Op::Over => {
                let t = 1.0 - front[front.len() - 1];
                for i in 0..out.len() {
                    out[i] = front[i] + t * back[i];
                }
            }
            Op::Max => {
                for i in 0..out.len() {
                    out[i] = front[i].max(back[i]);
                }
            }
            Op::Screen => {
                for i in 0..out.len() {
                    out[i] = front[i] + (1.0 - front[i]) * back[i];
                }
            }
            Op::Sum => {
                for i in 0..out.len() {
                    out[i] = front[i] + back[i];
                }
            }
            Op::Attenuated { neg_attenuation } => {
                out.copy_from_slice(&attenuated(neg_attenuation, front, back));
            }
        }
    }
}

/// `k` values per pixel of `rect`, row by row.
#[derive(Clone, Debug, PartialEq)]
pub struct Partial {
    pub rect: Rect,
    pub k: usize,
    pub data: Vec<f32>,
}

impl Partial {
    /// A partial of nothing accumulated over `rect`.
    pub fn zeros(rect: Rect, k: usize) -> Partial {
        Partial {
            rect,
            k,
            data: vec![0.0; rect.area() * k],
        }
    }

    /// No pixels.
    pub fn empty(k: usize) -> Partial {
        Partial::zeros(Rect::default(), k)
    }

    /// The values of pixel `(x, y)` (inside the rectangle).
    fn at(&self, x: u32, y: u32) -> usize {
        ((y - self.rect.y0) as usize * self.rect.width() as usize + (x - self.rect.x0) as usize)
            * self.k
    }

    /// The part of this partial inside `r`.
    pub fn clip(&self, r: &Rect) -> Partial {
        let c = self.rect.intersect(r);
        let mut out = Partial::zeros(c, self.k);
        let row = c.width() as usize * self.k;
        for y in c.y0..c.y1 {
            let s = self.at(c.x0, y);
            let d = out.at(c.x0, y);
            out.data[d..d + row].copy_from_slice(&self.data[s..s + row]);
        }
        out
    }

    /// `front` composited with `back` over the union of their rectangles.
    pub fn combine(op: Op, front: &Partial, back: &Partial) -> Partial {
        debug_assert_eq!(front.k, back.k);
        let k = front.k;
        let rect = front.rect.union(&back.rect);
        let mut out = if rect == front.rect {
            front.clone()
        } else {
            let mut out = Partial::zeros(rect, k);
            let row = front.rect.width() as usize * k;
            for y in front.rect.y0..front.rect.y1 {
                let s = front.at(front.rect.x0, y);
                let d = out.at(front.rect.x0, y);
                out.data[d..d + row].copy_from_slice(&front.data[s..s + row]);
            }
            out
        };
        let row = back.rect.width() as usize * k;
        for y in back.rect.y0..back.rect.y1 {
            let d = out.at(back.rect.x0, y);
            let s = back.at(back.rect.x0, y);
            op.blend_row(&mut out.data[d..d + row], &back.data[s..s + row], k);
        }
        out
    }

    /// [`Partial::combine`] of partials it may reuse: composited in place in the buffer of
    /// whichever rectangle holds the other (the common case in binary swap), else over the
    /// union.
    pub fn combine_owned(op: Op, front: Partial, back: Partial) -> Partial {
        let k = front.k;
        if back.rect.is_empty() {
            return front;
        }
        if front.rect.union(&back.rect) == front.rect {
            let mut out = front;
            let row = back.rect.width() as usize * k;
            for y in back.rect.y0..back.rect.y1 {
                let d = out.at(back.rect.x0, y);
                let s = back.at(back.rect.x0, y);
                op.blend_row(&mut out.data[d..d + row], &back.data[s..s + row], k);
            }
            return out;
        }
        if front.rect.union(&back.rect) == back.rect {
            let mut out = back;
            let row = front.rect.width() as usize * k;
            for y in front.rect.y0..front.rect.y1 {
                let d = out.at(front.rect.x0, y);
                let s = front.at(front.rect.x0, y);
                op.blend_row_under(&front.data[s..s + row], &mut out.data[d..d + row], k);
            }
            return out;
        }
        Partial::combine(op, &front, &back)
    }

    /// This partial restricted to `r`: in place (no new buffer) when `r` cuts whole rows off
    /// it, else [`Partial::clip`].
    pub fn restrict(mut self, r: &Rect) -> Partial {
        let c = self.rect.intersect(r);
        if c == self.rect {
            return self;
        }
        if c.is_empty() || c.x0 != self.rect.x0 || c.x1 != self.rect.x1 {
            return self.clip(r);
        }
        let row = self.rect.width() as usize * self.k;
        let skip = (c.y0 - self.rect.y0) as usize * row;
        self.data.truncate(skip + c.height() as usize * row);
        self.data.drain(..skip);
        self.rect = c;
        self
    }

    /// The values of the rows of `r` when `r` spans this partial's columns exactly: one
    /// contiguous slice, sent without a copy.
    pub fn rows(&self, r: &Rect) -> Option<&[f32]> {
        if r.x0 != self.rect.x0
            || r.x1 != self.rect.x1
            || r.y0 < self.rect.y0
            || r.y1 > self.rect.y1
        {
            return None;
        }
        if r.is_empty() {
            return Some(&[]);
        }
        let (a, b) = (
            self.at(r.x0, r.y0),
            self.at(r.x0, r.y1 - 1) + r.width() as usize * self.k,
        );
        Some(&self.data[a..b])
    }

    /// Writes this partial into a full-image buffer of `width` pixels per row.
    pub fn paste(&self, width: u32, image: &mut [f32]) {
        let row = self.rect.width() as usize * self.k;
        for y in self.rect.y0..self.rect.y1 {
            let s = self.at(self.rect.x0, y);
            let d = (y as usize * width as usize + self.rect.x0 as usize) * self.k;
            image[d..d + row].copy_from_slice(&self.data[s..s + row]);
        }
    }

    /// The pixels of `rect` from a full image of `width` pixels per row and `k` values each.
    pub fn from_image(rect: Rect, width: u32, k: usize, image: &[f32]) -> Partial {
        let mut out = Partial::zeros(rect, k);
        let row = rect.width() as usize * k;
        for y in rect.y0..rect.y1 {
            let s = (y as usize * width as usize + rect.x0 as usize) * k;
            let d = out.at(rect.x0, y);
            out.data[d..d + row].copy_from_slice(&image[s..s + row]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(p: &Partial, x: u32, y: u32) -> Vec<f32> {
        let i = p.at(x, y);
        p.data[i..i + p.k].to_vec()
    }

    #[test]
    fn over_is_front_to_back() {
        let r = Rect::full(1, 1);
        let front = Partial {
            rect: r,
            k: 2,
            data: vec![0.25, 0.5],
        };
        let back = Partial {
            rect: r,
            k: 2,
            data: vec![0.5, 1.0],
        };
        let c = Partial::combine(Op::Over, &front, &back);
        assert_eq!(c.data, vec![0.5, 1.0]);
        let c = Partial::combine(Op::Over, &back, &front);
        assert_eq!(c.data, vec![0.5, 1.0 + 0.0 * 0.5]);
        assert_eq!(
            px(&Partial::combine(Op::Max, &front, &back), 0, 0),
            vec![0.5, 1.0]
        );
        let s = Partial::combine(Op::Screen, &front, &back);
        assert_eq!(s.data, vec![0.25 + 0.75 * 0.5, 1.0]);
    }

    #[test]
    fn zeros_leave_the_other_partial_unchanged() {
        let a = Partial {
            rect: Rect {
                x0: 1,
                y0: 1,
                x1: 3,
                y1: 2,
            },
            k: 2,
            data: vec![0.1, 0.3, 0.7, 0.9],
        };
        let far = Partial {
            rect: Rect {
                x0: 5,
                y0: 0,
                x1: 6,
                y1: 1,
            },
            k: 2,
            data: vec![0.2, 0.4],
        };
        for op in [Op::Over, Op::Max, Op::Screen] {
            let c = Partial::combine(op, &a, &far);
            assert_eq!(
                c.rect,
                Rect {
                    x0: 1,
                    y0: 0,
                    x1: 6,
                    y1: 2
                }
            );
            assert_eq!(px(&c, 1, 1), vec![0.1, 0.3]);
            assert_eq!(px(&c, 2, 1), vec![0.7, 0.9]);
            assert_eq!(px(&c, 5, 0), vec![0.2, 0.4]);
            assert_eq!(px(&c, 3, 1), vec![0.0, 0.0]);
            let d = Partial::combine(op, &far, &a);
            assert_eq!(d, c);
            assert_eq!(Partial::combine(op, &a, &Partial::empty(2)), a);
        }
    }

    #[test]
    fn owned_combine_equals_combine() {
        let big = Partial {
            rect: Rect {
                x0: 0,
                y0: 0,
                x1: 3,
                y1: 2,
            },
            k: 2,
            data: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.05, 0.9, 0.2, 0.3, 0.0, 0.7],
        };
        let small = Partial {
            rect: Rect {
                x0: 1,
                y0: 1,
                x1: 3,
                y1: 2,
            },
            k: 2,
            data: vec![0.4, 0.8, 0.25, 0.5],
        };
        let apart = Partial {
            rect: Rect {
                x0: 4,
                y0: 0,
                x1: 5,
                y1: 1,
            },
            k: 2,
            data: vec![0.3, 0.3],
        };
        for op in [Op::Over, Op::Max, Op::Screen] {
            for (f, b) in [
                (&big, &small),
                (&small, &big),
                (&big, &apart),
                (&apart, &small),
            ] {
                let want = Partial::combine(op, f, b);
                assert_eq!(
                    Partial::combine_owned(op, f.clone(), b.clone()),
                    want,
                    "{op:?}"
                );
            }
        }
        let rows = big
            .rows(&Rect {
                x0: 0,
                y0: 1,
                x1: 3,
                y1: 2,
            })
            .unwrap();
        assert_eq!(rows, &big.data[6..]);
        assert!(big
            .rows(&Rect {
                x0: 1,
                y0: 1,
                x1: 3,
                y1: 2
            })
            .is_none());
    }

    #[test]
    fn clip_paste_and_from_image_round_trip() {
        let image: Vec<f32> = (0..4 * 3).map(|i| i as f32).collect();
        let r = Rect {
            x0: 1,
            y0: 1,
            x1: 4,
            y1: 3,
        };
        let p = Partial::from_image(r, 4, 1, &image);
        assert_eq!(p.data, vec![5.0, 6.0, 7.0, 9.0, 10.0, 11.0]);
        let c = p.clip(&Rect {
            x0: 2,
            y0: 0,
            x1: 3,
            y1: 9,
        });
        assert_eq!(c.data, vec![6.0, 10.0]);
        let mut back = vec![0.0; 12];
        p.paste(4, &mut back);
        for (i, v) in back.iter().enumerate() {
            let (x, y) = (i as u32 % 4, i as u32 / 4);
            let inside = x >= 1 && (1..3).contains(&y);
            assert_eq!(*v, if inside { i as f32 } else { 0.0 });
        }
    }
}
