//! What a render measured, for people (`--stats`) and scripts (`--stats-json`).

use serde::Serialize;

/// Measurements of one render. Times are wall-clock seconds.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct RenderStats {
    pub mode: String,
    /// The kernel that marched the rays: `scalar`, `avx2` or `avx512` (`KernelOptions::kernel`).
    pub kernel: String,
    pub threads: usize,
    pub width: u32,
    pub height: u32,
    /// Open to image in memory (excludes writing the image file).
    pub total_s: f64,
    /// Opening the store and reading bricks (conventional); the I/O busy time in the
    /// overlapped modes, where loading and rendering overlap.
    pub load_s: f64,
    /// Ray casting.
    pub render_s: f64,
    pub rays: u64,
    pub samples: u64,
    pub samples_per_s: f64,
    pub bricks: u64,
    pub bricks_read: u64,
    /// Bytes of the bricks read: as stored for a store file; as decoded for an image read in
    /// place (its bricks are assembled, not stored).
    pub bytes_read: u64,
    /// Bytes an image read in place fetched from its storage for this frame (chunk files,
    /// shard ranges, HTTP bodies; 0 when its chunk cache held everything); for a store file
    /// the same as `bytes_read`.
    pub bytes_fetched: u64,
    /// Bytes held by bricks (resident or being read) at the peak.
    pub peak_brick_bytes: u64,
    /// Start of the job to the arrival of the first brick.
    pub first_brick_s: f64,
    /// How long the first brick's read took (the start-up overhead of the paper's bound).
    pub first_read_s: f64,
    /// Time during which at least one read was in flight.
    pub io_busy_s: f64,
    /// Time the renderer spent advancing rays.
    pub render_busy_s: f64,
    /// Time the renderer waited for bricks with rays unfinished.
    pub stall_s: f64,
    /// The paper's optimal bound from the measured parts:
    /// `first_read_s + max(render_busy_s, io_busy_s − first_read_s)`.
    pub bound_s: f64,
    /// Bricks read more than once (released, then needed again).
    pub bricks_reread: u64,
    /// Bricks skipped as fully transparent (never read by the overlapped modes).
    pub bricks_skipped: u64,
    /// Bricks never read by the overlapped modes because no live ray could reach them any more
    /// (every ray whose path enters them had terminated: occlusion).
    pub bricks_occluded: u64,
    /// Bricks skipped as unreachable that a ray then asked for (read on demand): 0 unless the
    /// reach computation is wrong.
    pub occlusion_misses: u64,
    /// Time spent computing and updating per-brick reach counts (occlusion).
    pub reach_s: f64,
    /// Getting bricks from storage, stage by stage, in thread time summed over the threads
    /// that read ([`brickcast_store::ReadStages`]): `pread` into a buffer (0 for mapped
    /// bricks, whose page faults fall in the CRC)…
    pub io_read_s: f64,
    /// … the CRC of the stored bytes …
    pub io_verify_s: f64,
    /// … bytes to voxels (a view of the mapping, a copy, or decompression) …
    pub io_decode_s: f64,
    /// … and putting the bricks into the frame's resident set (the overlapped modes'
    /// scheduler; 0 for conventional, which keeps them where they were decoded). These are
    /// wall-clock times in each stage (a reader waiting for a core counts).
    pub io_insert_s: f64,
    /// CPU time of the threads that read (the readers; the loading thread in conventional
    /// mode), user + system: what the I/O cost in cores.
    pub io_cpu_s: f64,
    /// Scheduling steps: batches of arrivals (data), sweeps over the rays (program), 0 for
    /// conventional.
    pub batches: u64,
    /// Prefetch order (overlapped modes).
    pub prefetch: String,
    /// Ray groups per image side.
    pub group: u32,
    /// Memory budget in bytes (0: unbounded).
    pub memory_budget: u64,
    /// The level rendered (0: full resolution).
    pub level: u32,
    /// Bricks this frame found resident from earlier frames (the renderer's cache).
    pub cache_hits: u64,
    /// Bytes of bricks the renderer keeps after this frame (its cache).
    pub cache_bytes: u64,
    /// Progressive rendering: seconds from the start to the first image.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_image_s: Option<f64>,
    /// The physical bound of the frame, when measured ([`Renderer::physical_bound`]:
    /// `render --physical-bound`).
    ///
    /// [`Renderer::physical_bound`]: crate::Renderer::physical_bound
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub physical: Option<crate::PhysicalBound>,
    /// Progressive rendering: the passes, coarsest first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub passes: Vec<PassStats>,
}

/// One pass of a progressive render.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct PassStats {
    pub level: u32,
    /// Seconds from the start of the progressive render to this pass's image.
    pub s: f64,
    pub bytes_read: u64,
}

impl RenderStats {
    /// One flat JSON object.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("stats serialise")
    }

    /// A small aligned table.
    pub fn table(&self) -> String {
        let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
        let rows = [
            ("mode", self.mode.clone()),
            ("kernel", self.kernel.clone()),
            ("threads", self.threads.to_string()),
            ("image", format!("{}x{}", self.width, self.height)),
            ("load time", format!("{:.4} s", self.load_s)),
            ("render time", format!("{:.4} s", self.render_s)),
            ("total time", format!("{:.4} s", self.total_s)),
            ("samples", self.samples.to_string()),
            ("samples/s", format!("{:.1} M", self.samples_per_s / 1e6)),
            (
                "samples/s/thread",
                format!(
                    "{:.1} M",
                    self.samples_per_s / 1e6 / self.threads.max(1) as f64
                ),
            ),
            (
                "bricks read",
                format!("{} of {}", self.bricks_read, self.bricks),
            ),
            (
                "bytes read",
                format!("{} ({:.1} MiB)", self.bytes_read, mib(self.bytes_read)),
            ),
            (
                "bytes fetched",
                format!(
                    "{} ({:.1} MiB{})",
                    self.bytes_fetched,
                    mib(self.bytes_fetched),
                    if self.bytes_fetched == self.bytes_read {
                        ""
                    } else {
                        "; chunks of an image read in place"
                    }
                ),
            ),
            (
                "peak brick memory",
                format!("{:.1} MiB", mib(self.peak_brick_bytes)),
            ),
            (
                "time to first brick",
                format!("{:.4} s", self.first_brick_s),
            ),
            ("first brick read", format!("{:.4} s", self.first_read_s)),
            ("I/O busy", format!("{:.4} s", self.io_busy_s)),
            ("render busy", format!("{:.4} s", self.render_busy_s)),
            ("render stalled", format!("{:.4} s", self.stall_s)),
            (
                "optimal bound",
                format!(
                    "{:.4} s (total is {:.2}x the bound)",
                    self.bound_s,
                    self.total_s / self.bound_s.max(1e-9)
                ),
            ),
            ("bricks re-read", self.bricks_reread.to_string()),
            (
                "bricks skipped",
                format!("{} (transparent)", self.bricks_skipped),
            ),
            (
                "bricks occluded",
                format!(
                    "{} (no live ray reaches them; {} misses)",
                    self.bricks_occluded, self.occlusion_misses
                ),
            ),
            ("reach time", format!("{:.4} s", self.reach_s)),
            (
                "I/O stages",
                format!(
                    "read {:.4} s, CRC {:.4} s, decode {:.4} s, insert {:.4} s (wall, summed \
                     over readers); readers' CPU {:.4} s = {:.3} core-s/GB",
                    self.io_read_s,
                    self.io_verify_s,
                    self.io_decode_s,
                    self.io_insert_s,
                    self.io_cpu_s,
                    self.io_cpu_s / (self.bytes_read.max(1) as f64 / 1e9)
                ),
            ),
            ("scheduling steps", self.batches.to_string()),
        ];
        let mut rows = rows.to_vec();
        if let Some(p) = &self.physical {
            rows.push((
                "physical bound",
                format!(
                    "{:.4} s = max(resident render {:.4} s, {:.1} MiB at {:.2} GB/s = {:.4} s) \
                     (total is {:.2}x the bound)",
                    p.physical_bound_s,
                    p.resident_render_s,
                    mib(self.bytes_read),
                    p.sequential_bytes_per_s / 1e9,
                    p.sequential_read_s,
                    self.total_s / p.physical_bound_s.max(1e-9)
                ),
            ));
            rows.push((
                "again, warm",
                format!(
                    "{:.4} s (the frame from the renderer's cache: {:.2}x the resident render)",
                    p.warm_frame_s,
                    p.warm_frame_s / p.resident_render_s.max(1e-9)
                ),
            ));
        }
        let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        rows.iter()
            .map(|(k, v)| format!("{k:<w$}  {v}\n"))
            .collect()
    }
}
