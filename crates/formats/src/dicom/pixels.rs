//! One frame's stored values, decoded on demand: native frames sliced from the pixel data,
//! compressed frames checked (codestream) and then decoded by dicom-rs's adapter for their
//! transfer syntax, one frame at a time. A panic inside a dependency becomes a one-line error.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use brickcast_store::InputError;
use dicom_core::value::{PrimitiveValue, Value};
use dicom_dictionary_std::tags;
use dicom_encoding::transfer_syntax::Codec;
use dicom_object::DefaultDicomObject;
use dicom_transfer_syntax_registry::{TransferSyntaxIndex, TransferSyntaxRegistry};

use super::codestream::{check_frame, decode_rle, Shape};
use super::header::{ImageFile, Layout};
use super::lengths::check_lengths;
use super::message::{chain, format_err, one_line, tag_name};
use super::series::Slice;
use super::syntax::{syntax_name, Family};

/// The message of a caught panic.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    let m = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into());
    one_line(&m)
}

/// Runs `f`, a call into a dependency, turning a panic into an error about `path`.
fn guarded<T>(path: &Path, what: &str, f: impl FnOnce() -> T) -> Result<T, InputError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        format_err(
            path,
            format!(
                "{what} failed inside dicom-rs (panic: {})",
                panic_message(&*p)
            ),
        )
    })
}

/// Decodes frames, keeping the last file opened so the frames of a multi-frame file are read
/// from one opening.
#[derive(Default)]
pub(super) struct FrameReader {
    open: Option<(PathBuf, DefaultDicomObject)>,
    bytes: Vec<u8>,
}

impl FrameReader {
    fn object(&mut self, file: &ImageFile) -> Result<&DefaultDicomObject, InputError> {
        let path = &file.path;
        if self.open.as_ref().is_none_or(|(p, _)| p != path) {
            self.open = None;
            check_lengths(path)?;
            let obj = guarded(path, "reading the file", || dicom_object::open_file(path))?
                .map_err(|e| {
                    format_err(path, format!("not a readable DICOM file: {}", chain(&e)))
                })?;
            let ts = obj.meta().transfer_syntax();
            if ts != file.syntax {
                return Err(format_err(
                    path,
                    format!(
                        "transfer syntax is now {}, not the {} its header gave when the series \
                         was scanned",
                        syntax_name(ts),
                        syntax_name(&file.syntax)
                    ),
                ));
            }
            self.open = Some((path.clone(), obj));
        }
        match &self.open {
            Some((_, obj)) => Ok(obj),
            None => Err(format_err(path, "not opened")),
        }
    }

    /// Decodes the stored values of slice `s` into `out` (rows × cols, x fastest).
    pub(super) fn stored_values(
        &mut self,
        s: &Slice,
        out: &mut Vec<i64>,
    ) -> Result<(), InputError> {
        let file = &*s.file;
        let layout = file.layout;
        let mut bytes = std::mem::take(&mut self.bytes);
        let r = self
            .object(file)
            .and_then(|obj| frame_bytes(obj, s, &mut bytes));
        self.bytes = bytes;
        r?;
        unpack(&layout, &self.bytes, out);
        Ok(())
    }
}

/// The bytes of frame `s.plane.frame` (little endian samples) into `buf`.
fn frame_bytes(obj: &DefaultDicomObject, s: &Slice, buf: &mut Vec<u8>) -> Result<(), InputError> {
    let file = &*s.file;
    let (path, layout, k) = (&file.path, file.layout, s.plane.frame as usize);
    let elem = obj
        .element_opt(tags::PIXEL_DATA)
        .ok()
        .flatten()
        .ok_or_else(|| format_err(path, format!("missing {}", tag_name(tags::PIXEL_DATA))))?;
    buf.clear();
    match elem.value() {
        Value::Primitive(p) => {
            let big_endian = file.syntax == "1.2.840.10008.1.2.2";
            native_frame(path, p, layout, file.frames, k, big_endian, buf)?;
        }
        Value::PixelSequence(seq) => {
            let frags = seq.fragments();
            if file.family == Family::Rle && frags.len() != file.frames as usize {
                return Err(s.err(format!(
                    "RLE pixel data holds {} fragments for {} frames (one per frame)",
                    frags.len(),
                    file.frames
                )));
            }
            let first = frame_fragment(s, frags, seq.offset_table())?;
            let shape = Shape {
                rows: layout.rows,
                cols: layout.cols,
                bytes_per_sample: layout.bytes_per_sample(),
            };
            if file.family == Family::Rle {
                // Decoded here (every bit depth, nothing allocated beyond the frame).
                decode_rle(first, shape, buf).map_err(|w| s.err(w))?;
                return finish(s, buf);
            }
            check_frame(file.family, first, shape).map_err(|w| s.err(w))?;
            let ts = TransferSyntaxRegistry
                .get(&file.syntax)
                .ok_or_else(|| format_err(path, syntax_name(&file.syntax)))?;
            let Codec::EncapsulatedPixelData(Some(decoder), _) = ts.codec() else {
                return Err(format_err(
                    path,
                    format!(
                        "encapsulated pixel data, but no decoder for {}",
                        syntax_name(&file.syntax)
                    ),
                ));
            };
            guarded(path, "decoding the pixel data", || {
                decoder.decode_frame(obj, k as u32, buf)
            })?
            .map_err(|e| s.err(format!("pixel data: {}", chain(&e))))?;
        }
        Value::Sequence(_) => {
            return Err(format_err(
                path,
                format!("{} is a sequence, not pixels", tag_name(tags::PIXEL_DATA)),
            ))
        }
    }
    finish(s, buf)
}

/// Checks that a decoded frame holds the frame's bytes, and drops any padding after them.
fn finish(s: &Slice, buf: &mut Vec<u8>) -> Result<(), InputError> {
    let layout = s.file.layout;
    let n = layout.frame_bytes();
    if buf.len() < n {
        return Err(s.err(format!(
            "pixel data decodes to {} bytes, not the {n} of {}",
            buf.len(),
            layout.describe()
        )));
    }
    buf.truncate(n);
    Ok(())
}

/// Frame `k` of native pixel data, as little-endian bytes.
fn native_frame(
    path: &Path,
    p: &PrimitiveValue,
    layout: Layout,
    frames: u32,
    k: usize,
    big_endian: bool,
    buf: &mut Vec<u8>,
) -> Result<(), InputError> {
    let n = layout.frame_bytes();
    let truncated = |found: usize| InputError::Truncated {
        path: path.to_path_buf(),
        expected: frames as u64 * n as u64,
        found: found as u64,
    };
    match p {
        PrimitiveValue::U8(b) => {
            let frame = b
                .get(k * n..(k + 1) * n)
                .ok_or_else(|| truncated(b.len()))?;
            buf.extend_from_slice(frame);
            if big_endian {
                let bps = layout.bytes_per_sample();
                buf.chunks_exact_mut(bps).for_each(|c| c.reverse());
            }
        }
        PrimitiveValue::U16(w) if n.is_multiple_of(2) => {
            let frame = w
                .get(k * n / 2..(k + 1) * n / 2)
                .ok_or_else(|| truncated(2 * w.len()))?;
            buf.extend(frame.iter().flat_map(|v| v.to_le_bytes()));
            if big_endian && layout.bytes_per_sample() == 4 {
                // Big-endian 32-bit samples read as 16-bit words: high word first.
                buf.chunks_exact_mut(4).for_each(|c| {
                    c.swap(0, 2);
                    c.swap(1, 3);
                });
            }
        }
        PrimitiveValue::U16(w) => {
            // An odd frame size of 8-bit samples in OW words: the byte stream, then the frame.
            let all: Vec<u8> = w.iter().flat_map(|v| v.to_le_bytes()).collect();
            let frame = all
                .get(k * n..(k + 1) * n)
                .ok_or_else(|| truncated(all.len()))?;
            buf.extend_from_slice(frame);
        }
        other => {
            let all = other.to_bytes();
            let frame = all
                .get(k * n..(k + 1) * n)
                .ok_or_else(|| truncated(all.len()))?;
            buf.extend_from_slice(frame);
        }
    }
    Ok(())
}

/// The first fragment of the frame of `s`: one fragment per frame, or the Basic Offset Table's.
fn frame_fragment<'a>(
    s: &Slice,
    frags: &'a [Vec<u8>],
    table: &[u32],
) -> Result<&'a [u8], InputError> {
    let (k, frames) = (s.plane.frame as usize, s.file.frames as usize);
    if frags.is_empty() {
        return Err(s.err("encapsulated pixel data holds no fragments"));
    }
    if frags.len() == frames || frames == 1 {
        return Ok(&frags[k.min(frags.len() - 1)]);
    }
    if table.len() == frames {
        let want = table[k] as u64;
        let mut at = 0u64;
        for f in frags {
            if at == want {
                return Ok(f);
            }
            at += 8 + f.len() as u64;
        }
    }
    Err(s.err(format!(
        "encapsulated pixel data holds {} fragments for {frames} frames, and no Basic Offset \
         Table says where the frame starts",
        frags.len()
    )))
}

/// Stored values from little-endian samples: HighBit, BitsStored and the sign applied.
fn unpack(layout: &Layout, data: &[u8], out: &mut Vec<i64>) {
    let shift = layout.high_bit + 1 - layout.bits_stored;
    let bits = layout.bits_stored as u32;
    let mask: u64 = (1u64 << bits) - 1;
    let sign = 1u64 << (bits - 1);
    let signed = layout.signed;
    let value = |raw: u64| -> i64 {
        let v = (raw >> shift) & mask;
        if signed && v & sign != 0 {
            v as i64 - (1i64 << bits)
        } else {
            v as i64
        }
    };
    out.clear();
    match layout.bytes_per_sample() {
        1 => out.extend(data.iter().map(|&b| value(b as u64))),
        2 => out.extend(
            data.chunks_exact(2)
                .map(|c| value(u16::from_le_bytes([c[0], c[1]]) as u64)),
        ),
        _ => out.extend(
            data.chunks_exact(4)
                .map(|c| value(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64)),
        ),
    }
}
