//! Byte counts as people write them — `64MiB`, `1GiB`, `100MB`, `1.5G`, `4096` — the one parser
//! behind every memory budget (`--memory` on the command line, `memory=` in Python).

use std::num::IntErrorKind;

/// Parses a byte count: a whole or decimal number and an optional unit (B, KB, KiB, MB, MiB,
/// GB, GiB, TB, TiB, or K/M/G/T for the decimal ones; case-insensitive); decimal numbers are
/// rounded down to whole bytes. At least one byte and at most `u64::MAX`. The error says what
/// is wrong in brickcast's words, without repeating the value.
pub fn parse_byte_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let mult: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kb" => 1_000,
        "kib" => 1 << 10,
        "m" | "mb" => 1_000_000,
        "mib" => 1 << 20,
        "g" | "gb" => 1_000_000_000,
        "gib" => 1 << 30,
        "t" | "tb" => 1_000_000_000_000,
        "tib" => 1 << 40,
        _ if num.is_empty() => return Err("expected a size such as 64MiB, 1GiB or 100MB".into()),
        u => {
            return Err(format!(
                "unknown unit `{}` (use B, KB, KiB, MB, MiB, GB, GiB, TB or TiB)",
                clip(u)
            ))
        }
    };
    let too_large = || format!("too large (at most {} bytes)", u64::MAX);
    let bytes = if num.contains('.') {
        let v: f64 = num
            .parse()
            .map_err(|_| "expected a size such as 64MiB, 1GiB or 100MB".to_string())?;
        let b = (v * mult as f64).floor();
        // 2^64 is the first value that does not fit.
        if b >= 18446744073709551616.0 {
            return Err(too_large());
        }
        b as u64
    } else {
        let v = num.parse::<u64>().map_err(|e| match e.kind() {
            IntErrorKind::PosOverflow => too_large(),
            _ => "expected a size such as 64MiB, 1GiB or 100MB".to_string(),
        })?;
        v.checked_mul(mult).ok_or_else(too_large)?
    };
    if bytes == 0 {
        return Err("must be at least one byte".into());
    }
    if bytes == 0 {
        return Err("must be at least one byte".into());
    }
    Ok(bytes)
}

/// User text as an error message quotes it: at most 40 characters.
fn clip(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(MAX - 1).collect();
        format!("{head}…")
    }
}

/// `12.0MiB`-style sizes for messages.
pub fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b}B")
    } else {
        format!("{:.1}{}", (v * 10.0).ceil() / 10.0, UNITS[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_sizes_parse_units_decimals_and_refuse_nonsense() {
        assert_eq!(parse_byte_size("64MiB"), Ok(64 << 20));
        assert_eq!(parse_byte_size(" 1gib "), Ok(1 << 30));
        assert_eq!(parse_byte_size("100MB"), Ok(100_000_000));
        assert_eq!(parse_byte_size("1.5K"), Ok(1500));
        assert_eq!(parse_byte_size("4096"), Ok(4096));
        assert_eq!(parse_byte_size("18446744073709551615"), Ok(u64::MAX));
        assert!(parse_byte_size("18446744073709551616")
            .unwrap_err()
            .contains("too large"));
        assert!(parse_byte_size("17179869184GiB")
            .unwrap_err()
            .contains("too large"));
        assert!(parse_byte_size("0")
            .unwrap_err()
            .contains("at least one byte"));
        assert!(parse_byte_size("0.4")
            .unwrap_err()
            .contains("at least one byte"));
        assert!(parse_byte_size("lots")
            .unwrap_err()
            .contains("expected a size"));
        assert!(parse_byte_size("5 parsecs")
            .unwrap_err()
            .contains("unknown unit `parsecs`"));
    }
}
