//! Transfer syntaxes: which ones brickcast decodes, and the reason it gives for the others.

use std::path::Path;

use brickcast_store::InputError;
use dicom_transfer_syntax_registry::{TransferSyntaxIndex, TransferSyntaxRegistry};

use super::message::unsupported;

/// JPEG Extended (Process 2 & 4): 8-bit data decodes, 12-bit does not.
pub(super) const JPEG_EXTENDED: &str = "1.2.840.10008.1.2.4.51";
const JPEG_LS: [&str; 2] = ["1.2.840.10008.1.2.4.80", "1.2.840.10008.1.2.4.81"];

/// What a frame's compressed bytes are, for the checks made before a decoder sees them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Family {
    /// Native (uncompressed, or deflated as a whole): the frame is a slice of the pixel data.
    Native,
    Rle,
    /// JPEG (ITU T.81): baseline, extended, lossless.
    Jpeg,
    /// JPEG 2000 (and High-Throughput JPEG 2000) code streams.
    Jpeg2000,
}

/// The family of a transfer syntax brickcast decodes.
pub(super) fn family(uid: &str) -> Family {
    match uid {
        "1.2.840.10008.1.2.5" => Family::Rle,
        "1.2.840.10008.1.2.4.50"
        | JPEG_EXTENDED
        | "1.2.840.10008.1.2.4.57"
        | "1.2.840.10008.1.2.4.70" => Family::Jpeg,
        u if u.starts_with("1.2.840.10008.1.2.4.9") || u.starts_with("1.2.840.10008.1.2.4.20") => {
            Family::Jpeg2000
        }
        _ => Family::Native,
    }
}

/// The name of a transfer syntax for messages: its registered name and UID.
pub(super) fn syntax_name(uid: &str) -> String {
    match TransferSyntaxRegistry.get(uid) {
        Some(ts) => format!("{} ({uid})", ts.name()),
        None => format!("unknown transfer syntax {uid}"),
    }
}

/// Why 12-bit JPEG is refused (checked from BitsStored when the header is read, and from the
/// frame's SOF marker before decoding).
pub(super) const NO_12_BIT_JPEG: &str = "12-bit JPEG (DCT, sample precision 12): jpeg-decoder, \
    the pure-Rust decoder brickcast uses, reads 8-bit DCT JPEG only and no maintained pure-Rust \
    decoder reads 12-bit; decompress it first (dcmdjpeg from DCMTK, or gdcmconv --raw)";

/// Refuses a transfer syntax whose pixel data brickcast cannot decode, naming it and why;
/// `bits_stored` refuses 12-bit JPEG Extended.
pub(super) fn check_syntax(path: &Path, uid: &str, bits_stored: u16) -> Result<(), InputError> {
    if JPEG_LS.contains(&uid) {
        return Err(unsupported(
            path,
            format!(
                "transfer syntax {}: brickcast has no JPEG-LS decoder (dicom-rs decodes it \
                 only through CharLS, C++ built with cmake, which a plain Rust toolchain \
                 cannot build); decompress it first (dcmdjpls from DCMTK, or gdcmconv --raw)",
                syntax_name(uid)
            ),
        ));
    }
    if uid == JPEG_EXTENDED && bits_stored > 8 {
        return Err(unsupported(
            path,
            format!("transfer syntax {}: {NO_12_BIT_JPEG}", syntax_name(uid)),
        ));
    }
    match TransferSyntaxRegistry.get(uid) {
        Some(ts) if ts.can_decode_all() => Ok(()),
        Some(_) => Err(unsupported(
            path,
            format!(
                "transfer syntax {} (brickcast decodes uncompressed, deflated, RLE, JPEG \
                 baseline/lossless, 8-bit JPEG extended and JPEG 2000 DICOM)",
                syntax_name(uid)
            ),
        )),
        None => Err(unsupported(path, syntax_name(uid))),
    }
}
