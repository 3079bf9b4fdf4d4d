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
//!
//! Each is associative in exact arithmetic, so any grouping of adjacent partials in
//! visibility order (binary swap's) gives the image of one process up to f32 rounding; an
//! all-zero partial leaves the other unchanged bit for bit.

use crate::rect::Rect;

/// How two partials combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Op {
    Over,
    Max,
    Screen,
}

impl Op {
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
        let mut out = Partial::zeros(rect, k);
        let row = front.rect.width() as usize * k;
        for y in front.rect.y0..front.rect.y1 {
            let s = front.at(front.rect.x0, y);
            let d = out.at(front.rect.x0, y);
            out.data[d..d + row].copy_from_slice(&front.data[s..s + row]);
        }
        let mut px = vec![0.0f32; k];
        for y in back.rect.y0..back.rect.y1 {
            for x in back.rect.x0..back.rect.x1 {
                let d = out.at(x, y);
                let s = back.at(x, y);
                px.copy_from_slice(&out.data[d..d + k]);
                op.blend(&px, &back.data[s..s + k], &mut out.data[d..d + k]);
            }
        }
        out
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
