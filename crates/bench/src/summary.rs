//! Median, minimum and maximum of repeated measurements.

use serde::{Deserialize, Deserializer, Serialize};

/// Median, minimum and maximum of a set of measurements (NaN for none).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    #[serde(deserialize_with = "nan_if_null")]
    pub median: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub min: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub max: f64,
    pub runs: usize,
}

impl Summary {
    /// The summary of `values`; the median of an even count is the mean of the middle two.
    pub fn of(values: &[f64]) -> Summary {
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let n = v.len();
        let median = if n == 0 {
            f64::NAN
        } else if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Summary {
            median,
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            runs: n,
        }
    }
}

/// The median of `values` (NaN for none).
pub(crate) fn median(values: &[f64]) -> f64 {
    Summary::of(values).median
}

/// JSON has no NaN: serde_json writes it as `null`, so read `null` back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_even_and_empty() {
        let s = Summary::of(&[3.0, 1.0, 2.0]);
        assert_eq!((s.median, s.min, s.max, s.runs), (2.0, 1.0, 3.0, 3));
        assert_eq!(Summary::of(&[4.0, 1.0, 2.0, 3.0]).median, 2.5);
        let e = Summary::of(&[]);
        assert!(e.median.is_nan() && e.min.is_nan() && e.max.is_nan());
        assert_eq!(e.runs, 0);
    }

    #[test]
    fn an_empty_summary_survives_json() {
        let json = serde_json::to_string(&Summary::of(&[])).unwrap();
        assert_eq!(json, r#"{"median":null,"min":null,"max":null,"runs":0}"#);
        let back: Summary = serde_json::from_str(&json).unwrap();
        assert!(back.median.is_nan() && back.min.is_nan() && back.max.is_nan());
    }
}
