//! The brick cache of a long-lived renderer: decoded bricks of every level kept between frames
//! under the session's memory budget, least recently used out first.

use std::sync::Arc;

use brickcast_store::Brick;

use crate::buffer_pool::BufferPool;

/// Bricks kept between frames. Owned by the renderer behind its frame lock: only the frame
/// being rendered touches it, at its start (taking its level's bricks) and end (giving back
/// what is resident).
#[derive(Debug, Default)]
pub(crate) struct BrickCache {
    levels: Vec<LevelCache>,
    /// Bytes held (stored brick lengths, as the prefetcher counts them).
    bytes: u64,
    /// Frames rendered so far: the clock of least-recently-used eviction.
    clock: u64,
}

#[derive(Debug, Default)]
struct LevelCache {
    bricks: Vec<Option<Arc<Brick>>>,
    /// Frame that last used each brick.
    last_use: Vec<u64>,
    /// Stored length of each brick (what counts against the budget).
    sizes: Vec<u64>,
}

/// What a frame takes from the cache.
pub(crate) struct Taken {
    /// The level's cached bricks by index (`None` where not cached).
    pub bricks: Vec<Option<Arc<Brick>>>,
    /// How many were cached.
    pub hits: u64,
    /// Bytes of the other levels' bricks that stay cached during the frame.
    pub others: u64,
}

impl BrickCache {
    /// Prepares level `level` with `sizes` (its bricks' decoded sizes).
    fn level_mut(&mut self, level: usize, sizes: &[u64]) -> &mut LevelCache {
        if self.levels.len() <= level {
            self.levels.resize_with(level + 1, LevelCache::default);
        }
        let l = &mut self.levels[level];
        if l.bricks.len() != sizes.len() {
            l.bricks = vec![None; sizes.len()];
            l.last_use = vec![0; sizes.len()];
            l.sizes = sizes.to_vec();
        }
        l
    }

    /// Takes level `level`'s bricks out for a frame with brick budget `budget`: first evicts
    /// other levels' bricks (least recently used first) until the frame's level alone could
    /// use at least half the budget, and at least its largest brick (so that the frame can
    /// always progress: `budget − others` is never below the minimum budget of its level),
    /// then moves the level's bricks out.
    pub fn take(&mut self, level: usize, sizes: &[u64], budget: u64) -> Taken {
        self.clock += 1;
        self.level_mut(level, sizes);
        let mine: u64 = self.level_bytes(level);
        let mut others = self.bytes - mine;
        let largest = sizes.iter().copied().max().unwrap_or(0);
        let keep = (budget / 2).min(budget.saturating_sub(largest));
        if others > keep {
            self.evict(others - keep, Some(level), None);
            others = self.bytes - mine;
        }
        let l = &mut self.levels[level];
        let bricks = std::mem::replace(&mut l.bricks, vec![None; sizes.len()]);
        let hits = bricks.iter().flatten().count() as u64;
        self.bytes -= mine;
        Taken {
            bricks,
            hits,
            others,
        }
    }

    /// Gives a frame's resident bricks back (they were used by this frame).
    pub fn give_back(&mut self, level: usize, bricks: Vec<Option<Arc<Brick>>>) {
        let clock = self.clock;
        let l = &mut self.levels[level];
        let mut added = 0;
        for (i, b) in bricks.into_iter().enumerate() {
            if let Some(b) = b {
                if l.bricks[i].is_none() {
                    added += l.sizes[i];
                }
                l.bricks[i] = Some(b);
                l.last_use[i] = clock;
            }
        }
        self.bytes += added;
    }

    /// Evicts least recently used bricks until at most `budget` bytes are held (their voxel
    /// buffers go to `pool`).
    pub fn trim(&mut self, budget: u64, pool: &BufferPool) {
        if self.bytes > budget {
            self.evict(self.bytes - budget, None, Some(pool));
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    fn level_bytes(&self, level: usize) -> u64 {
        let l = &self.levels[level];
        l.bricks
            .iter()
            .zip(&l.sizes)
            .filter(|(b, _)| b.is_some())
            .map(|(_, s)| s)
            .sum()
    }

    /// Evicts at least `need` bytes, least recently used first, sparing level `spare`.
    fn evict(&mut self, need: u64, spare: Option<usize>, pool: Option<&BufferPool>) {
        let mut victims: Vec<(u64, usize, usize)> = Vec::new();
        for (li, l) in self.levels.iter().enumerate() {
            if Some(li) == spare {
                continue;
            }
            for (i, b) in l.bricks.iter().enumerate() {
                if b.is_some() {
                    victims.push((l.last_use[i], li, i));
                }
            }
        }
        victims.sort_unstable();
        let mut freed = 0;
        for (_, li, i) in victims {
            if freed >= need {
                break;
            }
            let l = &mut self.levels[li];
            if let Some(b) = l.bricks[i].take() {
                freed += l.sizes[i];
                if let Some(p) = pool {
                    p.recycle(b);
                }
            }
        }
        self.bytes -= freed;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::{BrickData, BrickGrid};

    fn brick(grid: &BrickGrid, i: u64) -> Arc<Brick> {
        let bb = grid.brick_box(i);
        let n = bb.voxel_count() as usize;
        Arc::new(Brick::new(i, bb, grid.halo, BrickData::U8(vec![0; n].into())).unwrap())
    }

    #[test]
    fn bricks_stay_under_the_budget_least_recently_used_out_first() {
        let grid = BrickGrid::new([16, 16, 16], 8, 1).unwrap();
        let sizes = vec![1000u64; 8];
        let mut c = BrickCache::default();
        // Frame 1 uses bricks 0..4, frame 2 bricks 4..8.
        for frame in 0..2u64 {
            let t = c.take(0, &sizes, u64::MAX);
            // The second frame finds the first frame's four bricks.
            assert_eq!(t.hits, frame * 4);
            let mut b = t.bricks;
            for i in frame * 4..frame * 4 + 4 {
                b[i as usize] = Some(brick(&grid, i));
            }
            c.give_back(0, b);
        }
        assert_eq!(c.bytes(), 8000);
        // Trimming to 5 bricks drops frame 1's first: 0, 1, 2.
        c.trim(5000, &BufferPool::new(4));
        assert_eq!(c.bytes(), 5000);
        let t = c.take(0, &sizes, u64::MAX);
        let kept: Vec<usize> = (0..8).filter(|&i| t.bricks[i].is_some()).collect();
        assert_eq!(kept.len(), 5);
        assert!(kept.iter().all(|&i| i >= 3), "{kept:?}");
        assert_eq!(t.hits, 5);
        // Taken bricks are out of the cache until given back.
        assert_eq!(c.bytes(), 0);
        c.give_back(0, t.bricks);
        assert_eq!(c.bytes(), 5000);
    }

    #[test]
    fn other_levels_give_way_to_the_frame_level() {
        let g0 = BrickGrid::new([16, 16, 16], 8, 1).unwrap();
        let g1 = BrickGrid::new([8, 8, 8], 8, 1).unwrap();
        let mut c = BrickCache::default();
        let t = c.take(1, &[4000], 10_000);
        let mut b = t.bricks;
        b[0] = Some(brick(&g1, 0));
        c.give_back(1, b);
        // Level 0 with a budget of 6000: level 1's 4000 bytes exceed half of it and go.
        let t = c.take(0, &[1000; 8], 6000);
        assert_eq!(t.others, 0);
        let mut b = t.bricks;
        b[0] = Some(brick(&g0, 0));
        c.give_back(0, b);
        assert_eq!(c.bytes(), 1000);
    }

    #[test]
    fn other_levels_leave_room_for_the_largest_brick() {
        // A budget of exactly the largest level-0 brick (4000) with a small level-1 brick
        // (1500, under half the budget) cached: it must go, or the level-0 frame could not
        // hold its largest brick.
        let g1 = BrickGrid::new([8, 8, 8], 8, 1).unwrap();
        let mut c = BrickCache::default();
        let t = c.take(1, &[1500], 4000);
        let mut b = t.bricks;
        b[0] = Some(brick(&g1, 0));
        c.give_back(1, b);
        assert_eq!(c.bytes(), 1500);
        let t = c.take(0, &[4000, 2000], 4000);
        assert_eq!(t.others, 0);
        assert_eq!(c.bytes(), 0);
        // With room for both, the other level's brick stays.
        let mut c = BrickCache::default();
        let t = c.take(1, &[1500], 10_000);
        let mut b = t.bricks;
        b[0] = Some(brick(&g1, 0));
        c.give_back(1, b);
        let t = c.take(0, &[4000, 2000], 10_000);
        assert_eq!(t.others, 1500);
    }
}
