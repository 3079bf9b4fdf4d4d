//! Where a reader's time goes, stage by stage, for `--stats`; a thread's CPU time.

use std::time::Duration;

/// Time spent in each stage of getting bricks from storage, summed over the bricks (and, in
/// the stats, over the reader threads: thread time, not wall-clock time).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReadStages {
    /// `pread` into the reader's buffer (none for a mapped brick: its bytes are read where
    /// they lie, and the page faults that bring them in fall in `verify`).
    pub read: Duration,
    /// The CRC-32 of the stored bytes.
    pub verify: Duration,
    /// Bytes to voxels: a view of the mapping, a copy into a voxel buffer, or decompression
    /// (with the CRC of the decoded voxels); and building the [`crate::Brick`].
    pub decode: Duration,
    /// CPU time of the threads that read ([`thread_cpu_time`]), over the same span: the stages
    /// above are wall-clock time in each stage, which includes time a reader waits for a core.
    pub cpu: Duration,
}

impl ReadStages {
    /// Adds `other`'s times to these.
    pub fn add(&mut self, other: &ReadStages) {
        self.read += other.read;
        self.verify += other.verify;
        self.decode += other.decode;
        self.cpu += other.cpu;
    }
}

/// CPU time the calling thread has used (user + system), or zero where the platform does not
/// tell (non-Unix).
pub fn thread_cpu_time() -> Duration {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if rc == 0 {
            return Duration::new(
                ts.tv_sec.max(0) as u64,
                ts.tv_nsec.clamp(0, 999_999_999) as u32,
            );
        }
    }
    Duration::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_cpu_time_counts_work_and_not_sleep() {
        let t0 = thread_cpu_time();
        std::thread::sleep(Duration::from_millis(50));
        let slept = thread_cpu_time() - t0;
        // Work until the clock has counted 20 ms of it, however small this thread's share of
        // the CPU: only a clock that never advances hangs (10 s, then fails).
        let mut x = 0u64;
        let w = std::time::Instant::now();
        let t1 = thread_cpu_time();
        while thread_cpu_time() - t1 < Duration::from_millis(20) {
            assert!(
                w.elapsed() < Duration::from_secs(10),
                "thread CPU time never advanced"
            );
            for _ in 0..10_000 {
                x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(7));
            }
        }
        assert!(slept < Duration::from_millis(20), "{slept:?}");
    }
}
