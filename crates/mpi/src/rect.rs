//! `Rect`: a rectangle of image pixels, and the halving binary swap splits pieces with.

/// Pixels `x0 ≤ x < x1`, `y0 ≤ y < y1` (row 0 at the top); empty when either side is zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Rect {
    /// The whole `w`×`h` image.
    pub fn full(w: u32, h: u32) -> Rect {
        Rect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }

    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// Pixels in the rectangle.
    pub fn area(&self) -> usize {
        self.width() as usize * self.height() as usize
    }

    /// The common part (empty if none).
    pub fn intersect(&self, o: &Rect) -> Rect {
        let r = Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        };
        if r.is_empty() {
            Rect::default()
        } else {
            r
        }
    }

    /// The smallest rectangle holding both (an empty one adds nothing).
    pub fn union(&self, o: &Rect) -> Rect {
        match (self.is_empty(), o.is_empty()) {
            (true, _) => *o,
            (_, true) => *self,
            _ => Rect {
                x0: self.x0.min(o.x0),
                y0: self.y0.min(o.y0),
                x1: self.x1.max(o.x1),
                y1: self.y1.max(o.y1),
            },
        }
    }

    /// The two halves of binary swap: split across the longer side (rows when equal), the
    /// first half rounded down.
    pub fn halves(&self) -> (Rect, Rect) {
        let mut a = *self;
        let mut b = *self;
        if self.width() > self.height() {
            let m = self.x0 + self.width() / 2;
            a.x1 = m;
            b.x0 = m;
        } else {
            let m = self.y0 + self.height() / 2;
            a.y1 = m;
            b.y0 = m;
        }
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_partition_the_rectangle() {
        for r in [
            Rect::full(7, 3),
            Rect::full(3, 7),
            Rect::full(1, 1),
            Rect::full(0, 4),
        ] {
            let (a, b) = r.halves();
            assert_eq!(a.area() + b.area(), r.area(), "{r:?}");
            assert!(a.intersect(&b).is_empty());
            assert_eq!(a.union(&b), if r.is_empty() { b } else { r });
        }
    }

    #[test]
    fn intersection_and_union() {
        let a = Rect {
            x0: 0,
            y0: 0,
            x1: 4,
            y1: 4,
        };
        let b = Rect {
            x0: 2,
            y0: 3,
            x1: 6,
            y1: 5,
        };
        assert_eq!(
            a.intersect(&b),
            Rect {
                x0: 2,
                y0: 3,
                x1: 4,
                y1: 4
            }
        );
        assert_eq!(
            a.union(&b),
            Rect {
                x0: 0,
                y0: 0,
                x1: 6,
                y1: 5
            }
        );
        let far = Rect {
            x0: 10,
            y0: 10,
            x1: 11,
            y1: 11,
        };
        assert!(a.intersect(&far).is_empty());
        assert_eq!(Rect::default().union(&a), a);
    }
}
