//! The kd-tree that splits a level's brick grid into one region per rank, balanced on the
//! frame's work, and the visibility order of its regions for a view.
//!
//! Each node splits its box of bricks at a brick boundary on one axis and its ranks in two
//! halves (`n/2` below, the rest above), choosing the axis and the plane that minimise the
//! larger of the two halves' work per rank (ties: the one closer in bricks per rank). Leaves
//! are the ranks' regions, numbered in tree order. The work of a brick is given by the caller
//! (bytes of the bricks the frame does not skip); a box whose work is zero is split by brick
//! count instead. A box of one brick with several ranks gives the extra ranks empty regions.
//!
//! Visibility: at each split, the half on the camera's side comes first — orthographic, the
//! lower half when the view runs towards +axis; perspective, the half that holds the eye.
//! Sample positions are monotone along a ray (docs/rendering.md § Skipping transparent
//! bricks), so no ray meets the far half's samples before the near half's: the leaves in
//! that order are front to back for every ray.

use crate::region::Region;

/// A node of the tree.
#[derive(Clone, Debug, PartialEq)]
enum Node {
    /// One rank's region.
    Leaf(usize),
    /// Bricks `b < at` on `axis` go to `lower`, the others to `upper`.
    Split {
        axis: usize,
        at: u64,
        lower: Box<Node>,
        upper: Box<Node>,
    },
}

/// The regions of `ranks` ranks over a grid of `counts` bricks.
#[derive(Clone, Debug, PartialEq)]
pub struct KdTree {
    root: Node,
    regions: Vec<Region>,
}

impl KdTree {
    /// Splits a grid of `counts` bricks among `ranks` (≥ 1) ranks; `work[i]` is the cost of
    /// brick `i` (x fastest, as `BrickGrid::index`).
    pub fn build(counts: [u64; 3], work: &[u64], ranks: usize) -> KdTree {
        let ranks = ranks.max(1);
        let mut regions = vec![Region::EMPTY; ranks];
        let whole = Region {
            lo: [0; 3],
            hi: counts,
        };
        let root = split(counts, work, whole, 0, ranks, &mut regions);
        KdTree { root, regions }
    }

    /// The region of each rank.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// The ranks front to back: `lower_first(axis, at)` says whether, at a split of bricks
    /// `b < at` from the others on `axis`, the lower half is nearer the camera.
    pub fn visibility_order(&self, lower_first: impl Fn(usize, u64) -> bool) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.regions.len());
        walk(&self.root, &lower_first, &mut order);
        order
    }
}

fn walk(node: &Node, lower_first: &impl Fn(usize, u64) -> bool, out: &mut Vec<usize>) {
    match node {
        Node::Leaf(r) => out.push(*r),
        Node::Split {
            axis,
            at,
            lower,
            upper,
        } => {
            let (a, b) = if lower_first(*axis, *at) {
                (lower, upper)
            } else {
                (upper, lower)
            };
            walk(a, lower_first, out);
            walk(b, lower_first, out);
        }
    }
}

/// Work and bricks of each slab `lo[axis] + i` of `r`.
fn slabs(counts: [u64; 3], work: &[u64], r: &Region, axis: usize) -> Vec<(u128, u64)> {
    let mut out = vec![(0u128, 0u64); (r.hi[axis] - r.lo[axis]) as usize];
    for z in r.lo[2]..r.hi[2] {
        for y in r.lo[1]..r.hi[1] {
            for x in r.lo[0]..r.hi[0] {
                let c = [x, y, z];
                let i = (z * counts[1] + y) * counts[0] + x;
                let s = &mut out[(c[axis] - r.lo[axis]) as usize];
                s.0 += work.get(i as usize).copied().unwrap_or(0) as u128;
                s.1 += 1;
            }
        }
    }
    out
}

fn split(
    counts: [u64; 3],
    work: &[u64],
    r: Region,
    first: usize,
    n: usize,
    regions: &mut [Region],
) -> Node {
    if n == 1 {
        regions[first] = r;
        return Node::Leaf(first);
    }
    let (nl, nu) = (n / 2, n - n / 2);
    // (larger work per rank, larger bricks per rank, axis, plane): smallest wins.
    let mut best: Option<(f64, f64, usize, u64)> = None;
    let total_work: u128 = if r.is_empty() {
        0
    } else {
        slabs(counts, work, &r, 0).iter().map(|s| s.0).sum()
    };
    for axis in 0..3 {
        if r.is_empty() || r.hi[axis] - r.lo[axis] < 2 {
            continue;
        }
        let s = slabs(counts, work, &r, axis);
        let (tw, tb): (u128, u64) = s.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let (mut lw, mut lb) = (0u128, 0u64);
        for (i, slab) in s.iter().enumerate().take(s.len() - 1) {
            lw += slab.0;
            lb += slab.1;
            let bricks = (lb as f64 / nl as f64).max((tb - lb) as f64 / nu as f64);
            let cost = if total_work == 0 {
                bricks
            } else {
                (lw as f64 / nl as f64).max((tw - lw) as f64 / nu as f64)
            };
            let cand = (cost, bricks, axis, r.lo[axis] + i as u64 + 1);
            if best.is_none_or(|b| (cand.0, cand.1) < (b.0, b.1)) {
                best = Some(cand);
            }
        }
    }
    let (lower_r, upper_r, axis, at) = match best {
        Some((_, _, axis, at)) => {
            let mut lo = r;
            let mut up = r;
            lo.hi[axis] = at;
            up.lo[axis] = at;
            (lo, up, axis, at)
        }
        // One brick (or none) for several ranks: the lower ranks share it, the others are empty.
        None => (r, Region::EMPTY, 0, r.hi[0]),
    };
    Node::Split {
        axis,
        at,
        lower: Box::new(split(counts, work, lower_r, first, nl, regions)),
        upper: Box::new(split(counts, work, upper_r, first + nl, nu, regions)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn covers_exactly(counts: [u64; 3], regions: &[Region]) {
        for z in 0..counts[2] {
            for y in 0..counts[1] {
                for x in 0..counts[0] {
                    let n = regions.iter().filter(|r| r.contains([x, y, z])).count();
                    assert_eq!(n, 1, "brick {x},{y},{z} in {n} regions");
                }
            }
        }
    }

    #[test]
    fn every_brick_in_exactly_one_region_for_every_rank_count() {
        let counts = [5, 3, 4];
        let work: Vec<u64> = (0..60).map(|i| (i * 37 % 11) as u64).collect();
        for n in 1..=9 {
            let t = KdTree::build(counts, &work, n);
            assert_eq!(t.regions().len(), n);
            covers_exactly(counts, t.regions());
            let mut order = t.visibility_order(|_, _| true);
            order.sort();
            assert_eq!(order, (0..n).collect::<Vec<_>>());
        }
    }

    #[test]
    fn balanced_on_work_not_on_bricks() {
        // All the work in the first two slabs along x: two ranks split there, not in the middle.
        let counts = [8, 1, 1];
        let work = [10, 10, 0, 0, 0, 0, 0, 0];
        let t = KdTree::build(counts, &work, 2);
        assert_eq!(t.regions()[0].hi[0], 1);
        assert_eq!(t.regions()[1].lo[0], 1);
    }

    #[test]
    fn transparent_grid_splits_by_bricks() {
        let t = KdTree::build([8, 2, 2], &[0; 32], 4);
        for r in t.regions() {
            assert_eq!(r.brick_count(), 8);
        }
    }

    #[test]
    fn more_ranks_than_bricks_leaves_some_empty() {
        let t = KdTree::build([1, 1, 2], &[1, 1], 3);
        covers_exactly([1, 1, 2], t.regions());
        assert_eq!(t.regions().iter().filter(|r| r.is_empty()).count(), 1);
    }

    #[test]
    fn visibility_follows_the_side_of_each_split() {
        let t = KdTree::build([4, 1, 1], &[1; 4], 4);
        let fwd = t.visibility_order(|_, _| true);
        let back = t.visibility_order(|_, _| false);
        let xs = |o: &[usize]| o.iter().map(|&r| t.regions()[r].lo[0]).collect::<Vec<_>>();
        assert_eq!(xs(&fwd), vec![0, 1, 2, 3]);
        assert_eq!(xs(&back), vec![3, 2, 1, 0]);
        // An eye between bricks 1 and 2: the halves holding it first at every split.
        let eye = 2.5;
        let o = t.visibility_order(|_, at| eye < at as f64);
        assert_eq!(xs(&o), vec![2, 3, 1, 0]);
    }
}
