//! What a render measured, for people (`--stats`) and scripts (`--stats-json`).

use serde::Serialize;

/// Measurements of one render. Times are wall-clock seconds.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct RenderStats {
    pub mode: String,
    pub threads: usize,
    pub width: u32,
    pub height: u32,
    /// Open to image in memory (excludes writing the image file).
    pub total_s: f64,
    /// Opening the store and reading bricks.
    pub load_s: f64,
    /// Ray casting.
    pub render_s: f64,
    pub rays: u64,
    pub samples: u64,
    pub samples_per_s: f64,
    pub bricks: u64,
    pub bricks_read: u64,
    pub bytes_read: u64,
    /// Bytes held by decoded bricks at the peak.
    pub peak_brick_bytes: u64,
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
                "peak brick memory",
                format!("{:.1} MiB", mib(self.peak_brick_bytes)),
            ),
        ];
        let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        rows.iter()
            .map(|(k, v)| format!("{k:<w$}  {v}\n"))
            .collect()
    }
}
