//! The one seeded generator of the tests: splitmix64 (Steele, Lea and Flood, 2014).
//!
//! Tiny, fast, and good enough for test data; the point is that a case is reproducible from
//! its seed. The stream is part of what the tests record (fixed seeds with expectations), so
//! it must not change: the unit tests below pin it.

/// splitmix64: `Rng::new(seed)` always yields the same stream.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub const fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) (53 random bits).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (modulo bias is irrelevant here); 0 when `n` is 0.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }

    /// Uniform in `lo..=hi` (`lo <= hi`).
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.below(hi - lo + 1)
    }

    /// True with probability `percent`/100.
    pub fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len() as u64) as usize]
    }

    /// `n` random bytes (each draw gives eight, little-endian).
    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        let mut out = vec![0u8; n];
        for chunk in out.chunks_mut(8) {
            let r = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&r[..chunk.len()]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stream is splitmix64's: the reference outputs for seed 0 and the stream the tests'
    /// earlier copies produced (seeds with recorded expectations depend on it).
    #[test]
    fn the_stream_is_splitmix64() {
        let mut r = Rng::new(0);
        assert_eq!(
            [r.next_u64(), r.next_u64(), r.next_u64()],
            [
                0xE220_A839_7B1D_CDAF,
                0x6E78_9E6A_A1B9_65F4,
                0x06C4_5D18_8009_454F
            ]
        );
        let mut r = Rng::new(0x0cc1);
        let u = r.unit();
        let mut again = Rng::new(0x0cc1);
        assert_eq!(u, (again.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
        assert!((0.0..1.0).contains(&u));
    }

    #[test]
    fn helpers_stay_in_range() {
        let mut r = Rng::new(7);
        for _ in 0..1000 {
            assert!(r.below(5) < 5);
            assert_eq!(r.below(0), 0);
            assert!((3..=6).contains(&r.range(3, 6)));
            assert!(!r.chance(0));
            assert!(r.chance(100));
            assert!([1, 2, 3].contains(r.pick(&[1, 2, 3])));
        }
        let b = Rng::new(9).bytes(13);
        assert_eq!(b.len(), 13);
        let mut r = Rng::new(9);
        assert_eq!(b[..8], r.next_u64().to_le_bytes());
        assert_eq!(b[8..], r.next_u64().to_le_bytes()[..5]);
    }
}
