//! The automatic transfer-function range: the value range a frame without `--tf-range` maps to
//! `[0, 1]`, chosen from the store's [`Histogram`] so that the background (air, padding outside
//! the scanned field) is transparent and the object spans the ramp. docs/rendering.md
//! § The default range states the algorithm; this file implements exactly that:
//!
//! 1. **Padding spikes** are left out: a fine bin holding at least 0.1% of the voxels and at
//!    least 8 times as many as each of the 6 bins around it (3 each side), when it is the
//!    lowest occupied bin or holds one of [`PADDING_VALUES`].
//! 2. **The background mode** is left out: in the lowest quarter of what remains, the highest
//!    point of the histogram smoothed over [`smoothing_radius`] bins each side; walking up from
//!    it to the first valley (the lowest point before the smoothed counts rise again above
//!    1.5 × that low plus 1% of the peak, or the first point below 0.5% of the peak), the hump
//!    up to the valley is the background when it holds at least 5% of the remaining voxels and
//!    the valley is below half the peak.
//! 3. What remains is **the object**. Its range is `[P1, P99.5]` (percentiles of its voxels,
//!    interpolated within a bin; integer data rounds `lo` down and `hi` up).
//! 4. **Presets**: an OME-Zarr `omero` window wins when the image has one. Data in Hounsfield
//!    units — a signed type (i16, f32) whose background mode lies in [−1100, −900] (air), or
//!    `Modality` CT — whose object is at least 10% soft tissue ([−200, 200] HU) is a patient
//!    CT: the bone window ([`CT_WINDOWS`] `ct-bone`) when at least 2% of the object is above
//!    300 HU, else the soft-tissue window. Everything else (MR, microscopy, simulations, CT
//!    not in HU, HU data without soft tissue) keeps the percentiles.

use crate::histogram::Histogram;
use brickcast_store::VoxelType;
use serde::Serialize;

/// Values scanners and converters write outside the scanned field.
pub const PADDING_VALUES: [f64; 7] = [-3024.0, -3000.0, -2048.0, -2000.0, -1024.0, -1000.0, 0.0];

/// CT windows in Hounsfield units, named as `--tf-range` accepts them: the ramps (first
/// non-zero opacity to the end of the rise) of 3D Slicer's volume-rendering presets
/// (`Modules/Loadable/VolumeRendering/Resources/presets.xml`): `ct-bone` CT-Bones,
/// `ct-soft-tissue` CT-Muscle, `ct-lung` CT-Lung's opaque band, `ct-vessels`
/// CT-Chest-Contrast-Enhanced.
pub const CT_WINDOWS: [(&str, [f64; 2]); 4] = [
    ("ct-bone", [152.19, 952.0]),
    ("ct-soft-tissue", [-155.407, 217.641]),
    ("ct-lung", [-600.0, -400.0]),
    ("ct-vessels", [67.0106, 251.105]),
];

/// The CT window called `name` ([`CT_WINDOWS`]).
pub fn ct_window(name: &str) -> Option<[f64; 2]> {
    CT_WINDOWS.iter().find(|(n, _)| *n == name).map(|&(_, w)| w)
}

/// What the input's own metadata says, where it says anything.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RangeHints {
    /// DICOM `Modality` (`CT`, `MR`, …).
    pub modality: Option<String>,
    /// An OME-Zarr `omero.channels[c].window` `[start, end]`.
    pub window: Option<[f64; 2]>,
}

/// The automatic range and how it was chosen.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AutoRange {
    /// `[lo, hi]`, `lo < hi`.
    pub range: [f64; 2],
    /// `ct-bone`, `ct-soft-tissue`, `omero-window`, `percentiles` or `full` (nothing to go
    /// on: the header's `[min(0, vmin), vmax]`).
    pub preset: &'static str,
    /// Why, in a sentence.
    pub reason: String,
    /// Padding values left out (each a spike of the histogram).
    pub padding: Vec<f64>,
    /// The background mode left out: values below this one (none: no background mode).
    pub background_below: Option<f64>,
    /// The object's `[P1, P99.5]`, whatever the preset.
    pub percentiles: Option<[f64; 2]>,
}

/// Smoothing radius for the background mode, in fine bins.
pub fn smoothing_radius(bins: usize) -> usize {
    (bins / 200).max(2)
}

/// The automatic range of `h`.
pub fn auto_range(h: &Histogram, hints: &RangeHints) -> AutoRange {
    let full = |reason: String| AutoRange {
        range: h.range,
        preset: "full",
        reason,
        padding: Vec::new(),
        background_below: None,
        percentiles: None,
    };
    if let Some([a, b]) = hints.window {
        if a.is_finite() && b.is_finite() && a < b {
            return AutoRange {
                range: [a, b],
                preset: "omero-window",
                reason: "the OME-Zarr metadata's omero window of the channel".into(),
                padding: Vec::new(),
                background_below: None,
                percentiles: None,
            };
        }
    }
    let total = h.total();
    if total == 0 {
        return full("no finite voxels to count".into());
    }
    let n = h.fine.len();
    let mut counts = h.fine.clone();
    // 1. Padding spikes.
    let first = counts.iter().position(|&c| c > 0).unwrap_or(0);
    let mut padding = Vec::new();
    for (i, &c) in h.fine.iter().enumerate() {
        if c == 0 || c * 1000 < total {
            continue;
        }
        let around = (i.saturating_sub(3)..=(i + 3).min(n - 1))
            .filter(|&j| j != i)
            .map(|j| h.fine[j])
            .max()
            .unwrap_or(0);
        if c < 8 * around.max(1) {
            continue;
        }
        let held = PADDING_VALUES
            .iter()
            .copied()
            .find(|&p| p >= h.bin_lo(i) && p < h.bin_lo(i) + h.width);
        if i == first || held.is_some() {
            let lowest = if h.integer() {
                h.bin_lo(i)
            } else {
                h.bin_value(i)
            };
            padding.push(held.unwrap_or(lowest));
            counts[i] = 0;
        }
    }
    let remaining: u64 = counts.iter().sum();
    let Some(a) = counts.iter().position(|&c| c > 0) else {
        return AutoRange {
            padding,
            ..full("every voxel is padding".into())
        };
    };
    let b = counts.iter().rposition(|&c| c > 0).unwrap_or(a);
    // 2. The background mode.
    let r = smoothing_radius(n);
    let mut prefix = vec![0u64; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + counts[i];
    }
    let smooth = |i: usize| {
        let (lo, hi) = (i.saturating_sub(r), (i + r).min(n - 1));
        (prefix[hi + 1] - prefix[lo]) as f64 / (hi - lo + 1) as f64
    };
    let quarter = a + (b - a) / 4;
    let p = (a..=quarter)
        .max_by(|&x, &y| smooth(x).total_cmp(&smooth(y)).then(y.cmp(&x)))
        .unwrap_or(a);
    let peak = smooth(p);
    let mut valley = p;
    let mut i = p;
    while i < b {
        i += 1;
        let s = smooth(i);
        if s < smooth(valley) {
            valley = i;
        }
        if s <= peak * 0.005 {
            valley = i;
            break;
        }
        if s >= 1.5 * smooth(valley) + 0.01 * peak {
            break;
        }
    }
    let hump = prefix[valley + 1] - prefix[a];
    let mut cut = a;
    let mut background_below = None;
    let mut mode_value = None;
    if valley < b && hump * 20 >= remaining && smooth(valley) <= 0.5 * peak {
        cut = valley + 1;
        background_below = Some(h.bin_lo(cut));
        mode_value = Some(h.bin_value(p));
    }
    // 3. The object's percentiles.
    let object: u64 = prefix[b + 1] - prefix[cut];
    let pct = |q: f64| {
        let target = q * object as f64;
        let mut cum = 0.0;
        for (i, &c) in counts.iter().enumerate().take(b + 1).skip(cut) {
            let next = cum + c as f64;
            if next >= target && c > 0 {
                return h.bin_lo(i) + h.width * ((target - cum) / c as f64).clamp(0.0, 1.0);
            }
            cum = next;
        }
        h.bin_lo(b) + h.width
    };
    let (mut lo, mut hi) = (pct(0.01), pct(0.995));
    if h.integer() {
        (lo, hi) = (lo.floor(), hi.ceil());
    }
    let object_first = (cut..=b).find(|&i| counts[i] > 0).unwrap_or(b);
    if object_first == b || hi <= lo {
        // One value left (a mask, markers on a blank volume): from the lowest value counted
        // to it, so that it maps to 1, not to 0.
        lo = h.bin_lo(first);
        hi = h.bin_value(b);
        if hi <= lo {
            hi = lo + h.width;
        }
    }
    let percentiles = [lo, hi];
    let bg = match (mode_value, background_below) {
        (Some(m), Some(c)) => format!("the background mode at {m} (values below {c})"),
        _ => "no background mode".into(),
    };
    let pad = if padding.is_empty() {
        "no padding".to_string()
    } else {
        format!(
            "padding {}",
            padding
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let excluded = format!("{pad} and {bg} left out");
    // 4. Presets.
    let signed = matches!(h.voxel_type, VoxelType::I16 | VoxelType::F32);
    let air = mode_value.is_some_and(|m| (-1100.0..=-900.0).contains(&m));
    let dicom_ct = hints
        .modality
        .as_deref()
        .is_some_and(|m| m.eq_ignore_ascii_case("CT"));
    if (signed && air) || dicom_ct {
        let frac = |from: f64, to: f64| {
            let (i0, i1) = (h.bin_of(from).max(cut), h.bin_of(to).min(b));
            if i1 < i0 || object == 0 {
                0.0
            } else {
                (prefix[i1 + 1] - prefix[i0]) as f64 / object as f64
            }
        };
        let soft = frac(-200.0, 200.0);
        let bone = frac(300.0, f64::INFINITY);
        let why = if dicom_ct {
            "DICOM Modality CT".to_string()
        } else {
            format!(
                "values in Hounsfield units (air at {})",
                mode_value.unwrap_or(-1000.0)
            )
        };
        if soft >= 0.10 {
            let (name, what) = if bone >= 0.02 {
                (
                    "ct-bone",
                    format!("{:.0}% of the object above 300 HU", 100.0 * bone),
                )
            } else {
                (
                    "ct-soft-tissue",
                    format!("only {:.1}% of the object above 300 HU", 100.0 * bone),
                )
            };
            return AutoRange {
                range: ct_window(name).expect("a listed window"),
                preset: name,
                reason: format!(
                    "{why}, {:.0}% soft tissue, {what}; {excluded}",
                    100.0 * soft
                ),
                padding,
                background_below,
                percentiles: Some(percentiles),
            };
        }
        return AutoRange {
            range: percentiles,
            preset: "percentiles",
            reason: format!(
                "{why} but only {:.0}% soft tissue (not a patient CT): the object's P1–P99.5; \
                 {excluded}",
                100.0 * soft
            ),
            padding,
            background_below,
            percentiles: Some(percentiles),
        };
    }
    AutoRange {
        range: percentiles,
        preset: "percentiles",
        reason: format!("the object's P1–P99.5; {excluded}"),
        padding,
        background_below,
        percentiles: Some(percentiles),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_testkit::Rng;

    /// A CT-like phantom: `pad` voxels of −2000, `air` voxels of air (≈ −1000 with noise), and
    /// an object uniform in `[lo, hi]`.
    fn ct(pad: usize, air: usize, object: usize, lo: f64, hi: f64) -> Vec<f64> {
        let mut rng = Rng::new(7);
        let mut v = vec![-2000.0; pad];
        v.extend((0..air).map(|_| (-1000.0 + 30.0 * (rng.unit() - 0.5)).round()));
        v.extend((0..object).map(|_| (lo + (hi - lo) * rng.unit()).round()));
        v
    }

    #[test]
    fn ct_phantom_with_padding_gives_a_range_inside_the_object() {
        let v = ct(300_000, 200_000, 100_000, 200.0, 3000.0);
        let h = Histogram::of_values(VoxelType::I16, v.iter().copied());
        let a = auto_range(&h, &RangeHints::default());
        let [lo, hi] = a.range;
        assert!((200.0..=3000.0).contains(&lo), "{a:?}");
        assert!((200.0..=3000.0).contains(&hi) && lo < hi, "{a:?}");
        assert!(hi - lo > 2000.0, "the object spans the ramp: {a:?}");
        assert_eq!(a.padding, vec![-2000.0], "{a:?}");
        assert!(
            a.background_below.is_some_and(|c| c > -985.0 && c <= 200.0),
            "{a:?}"
        );
        // Not a patient (no soft tissue): percentiles, not a CT window.
        assert_eq!(a.preset, "percentiles", "{a:?}");
    }

    #[test]
    fn patient_ct_gets_a_ct_window() {
        let mut v = ct(300_000, 200_000, 0, 0.0, 0.0);
        let mut rng = Rng::new(9);
        // Soft tissue around 40 HU, fat around −100, and bone.
        v.extend((0..150_000).map(|_| (40.0 + 60.0 * (rng.unit() - 0.5)).round()));
        v.extend((0..40_000).map(|_| (-100.0 + 40.0 * (rng.unit() - 0.5)).round()));
        v.extend((0..20_000).map(|_| (400.0 + 1200.0 * rng.unit()).round()));
        let h = Histogram::of_values(VoxelType::I16, v.iter().copied());
        let a = auto_range(&h, &RangeHints::default());
        assert_eq!(a.preset, "ct-bone", "{a:?}");
        assert_eq!(a.range, ct_window("ct-bone").unwrap());
        // Without bone: the soft-tissue window.
        let no_bone: Vec<f64> = v.iter().copied().filter(|&x| x < 300.0).collect();
        let h = Histogram::of_values(VoxelType::I16, no_bone);
        let a = auto_range(&h, &RangeHints::default());
        assert_eq!(a.preset, "ct-soft-tissue", "{a:?}");
    }

    #[test]
    fn u8_mr_like_volume_gives_percentiles_of_the_head() {
        // Background noise near 0 (60%), tissue 60..200.
        let mut rng = Rng::new(3);
        let mut v: Vec<f64> = (0..600_000)
            .map(|_| (8.0 * rng.unit() * rng.unit()).floor())
            .collect();
        v.extend((0..400_000).map(|_| (60.0 + 140.0 * rng.unit()).floor()));
        let h = Histogram::of_values(VoxelType::U8, v.iter().copied());
        let a = auto_range(&h, &RangeHints::default());
        assert_eq!(a.preset, "percentiles", "{a:?}");
        let [lo, hi] = a.range;
        // P1 and P99.5 of a uniform 60..200: 61.4 and 199.3.
        assert!((59.0..=63.0).contains(&lo), "{a:?}");
        assert!((198.0..=200.0).contains(&hi), "{a:?}");
        // The same data without a background: no mode is cut.
        let head: Vec<f64> = v.iter().copied().filter(|&x| x >= 60.0).collect();
        let a = auto_range(
            &Histogram::of_values(VoxelType::U8, head),
            &RangeHints::default(),
        );
        assert_eq!(a.background_below, None, "{a:?}");
        assert!((59.0..=63.0).contains(&a.range[0]), "{a:?}");
    }

    #[test]
    fn a_spike_at_the_minimum_is_padding_and_an_omero_window_wins() {
        let mut rng = Rng::new(5);
        let mut v = vec![0.0; 50_000];
        v.extend((0..50_000).map(|_| (1000.0 + 2000.0 * rng.unit()).floor()));
        let h = Histogram::of_values(VoxelType::U16, v.iter().copied());
        let a = auto_range(&h, &RangeHints::default());
        assert_eq!(a.padding, vec![0.0], "{a:?}");
        assert!(a.range[0] >= 1000.0, "{a:?}");
        let hints = RangeHints {
            window: Some([100.0, 900.0]),
            ..RangeHints::default()
        };
        let a = auto_range(&h, &hints);
        assert_eq!((a.preset, a.range), ("omero-window", [100.0, 900.0]));
    }

    #[test]
    fn degenerate_inputs_give_a_usable_range() {
        let a = auto_range(
            &Histogram::of_values(VoxelType::U8, [7.0; 100]),
            &RangeHints::default(),
        );
        assert!(a.range[0] < a.range[1], "{a:?}");
        // A mask: 0 and 255.
        let mut v = vec![0.0; 1000];
        v.extend([255.0; 300]);
        let a = auto_range(
            &Histogram::of_values(VoxelType::U8, v),
            &RangeHints::default(),
        );
        assert_eq!(a.range, [0.0, 255.0], "{a:?}");
        // Markers: a few voxels of 255 on a blank volume stay visible (255 maps to 1).
        let mut v = vec![0.0; 35_000];
        v.extend([255.0; 2]);
        let a = auto_range(
            &Histogram::of_values(VoxelType::U8, v),
            &RangeHints::default(),
        );
        assert_eq!(a.range, [0.0, 255.0], "{a:?}");
        let a = auto_range(
            &Histogram::of_values(VoxelType::F32, [f64::NAN; 4]),
            &RangeHints::default(),
        );
        assert_eq!(a.preset, "full");
    }
}
