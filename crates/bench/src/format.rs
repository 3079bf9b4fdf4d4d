//! How the benchmarks print numbers (the console tables and the report share these).

use crate::Summary;

/// A view direction as `x,y,z`.
pub(crate) fn view(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

/// Seconds: `median (min–max)`, three decimals.
pub(crate) fn secs(s: &Summary) -> String {
    format!("{:.3} ({:.3}–{:.3})", s.median, s.min, s.max)
}

/// A ratio: `median (min–max)`, two decimals.
pub(crate) fn ratio(s: &Summary) -> String {
    format!("{:.2} ({:.2}–{:.2})", s.median, s.min, s.max)
}

/// Bytes in MiB.
pub(crate) fn mib(b: u64) -> f64 {
    b as f64 / (1u64 << 20) as f64
}

/// A byte count in the largest unit that divides it: `100MB`, `64MiB`, `1500KB`, `1234B`.
pub fn bytes_name(b: u64) -> String {
    const UNITS: [(u64, &str); 6] = [
        (1_000_000_000, "GB"),
        (1 << 30, "GiB"),
        (1_000_000, "MB"),
        (1 << 20, "MiB"),
        (1_000, "KB"),
        (1 << 10, "KiB"),
    ];
    match UNITS
        .iter()
        .find(|(u, _)| b > 0 && b.checked_rem(*u) == Some(0))
    {
        Some((u, name)) => format!("{}{name}", b / u),
        None => format!("{b}B"),
    }
}

/// A device of `bps` bytes per second as the benchmarks name it: `throttle 100MB/s`.
pub fn throttle_name(bps: u64) -> String {
    format!("throttle {}/s", bytes_name(bps))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_names() {
        assert_eq!(throttle_name(100_000_000), "throttle 100MB/s");
        assert_eq!(throttle_name(2_000_000_000), "throttle 2GB/s");
        assert_eq!(throttle_name(1_500_000), "throttle 1500KB/s");
        assert_eq!(throttle_name(1234), "throttle 1234B/s");
        assert_eq!(bytes_name(100 << 20), "100MiB");
        assert_eq!(bytes_name(1 << 30), "1GiB");
        assert_eq!(bytes_name(0), "0B");
    }

    #[test]
    fn numbers() {
        let s = Summary::of(&[1.0, 2.0, 4.0]);
        assert_eq!(secs(&s), "2.000 (1.000–4.000)");
        assert_eq!(ratio(&s), "2.00 (1.00–4.00)");
        assert_eq!(view([0.3, -0.8, 0.4]), "0.3,-0.8,0.4");
        assert_eq!(mib(3 << 20), 3.0);
    }
}
