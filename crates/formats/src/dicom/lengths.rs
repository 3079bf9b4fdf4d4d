//! Element lengths checked against the file before dicom-rs reads it: dicom-rs reserves and
//! zero-fills a value's declared length before reading it, so a length of 4 GiB in a 1 KiB
//! file would cost 4 GiB of memory before the read fails. This walk reads only element
//! headers (tag, VR, length), descending into sequences and items, and refuses any value or
//! item that would end past its container (the file, a sequence, an item). A deflated data
//! set is inflated as a stream (nothing kept) and walked the same way, its container the
//! inflated bytes, at most [`MAX_INFLATED`]: a deflate bomb is refused before dicom-rs
//! inflates it into memory.

use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use flate2::read::DeflateDecoder;

use brickcast_store::InputError;

use super::message::format_err;

const UNDEFINED: u32 = 0xFFFF_FFFF;
const ITEM: (u16, u16) = (0xFFFE, 0xE000);
const ITEM_END: (u16, u16) = (0xFFFE, 0xE00D);
const SEQ_END: (u16, u16) = (0xFFFE, 0xE0DD);
/// Nesting deeper than this is refused (a file of nested empty sequences).
const MAX_DEPTH: u32 = 64;
/// Largest inflated data set of a deflated file (1 GiB; a deflated CT slice is well under
/// 1 MiB).
pub const MAX_INFLATED: u64 = 1 << 30;

/// What the walk reads: a file, skipped by seeking, or an inflated stream, skipped by reading.
trait Skip: Read {
    /// Skips `n` bytes; returns how many there were (fewer at the end of a stream).
    fn skip_bytes(&mut self, n: u64) -> io::Result<u64>;
}

impl Skip for BufReader<File> {
    fn skip_bytes(&mut self, n: u64) -> io::Result<u64> {
        self.seek_relative(n as i64)?;
        Ok(n)
    }
}

impl<R: Read> Skip for DeflateDecoder<R> {
    fn skip_bytes(&mut self, n: u64) -> io::Result<u64> {
        io::copy(&mut self.by_ref().take(n), &mut io::sink())
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    ExplicitLe,
    ExplicitBe,
    ImplicitLe,
}

struct Walk<R> {
    r: R,
    pos: u64,
    enc: Encoding,
}

/// An element header: tag (group, element), VR (explicit encodings), value length.
type Header = ((u16, u16), Option<[u8; 2]>, u32);

/// How a walk ends early: the reason, or the end of the file where an element would start.
enum Stop {
    Bad(String),
    Eof,
}

impl<R: Skip> Walk<R> {
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], Stop> {
        let mut b = [0u8; N];
        self.r.read_exact(&mut b).map_err(|_| Stop::Eof)?;
        self.pos += N as u64;
        Ok(b)
    }

    fn u16(&mut self, enc: Encoding) -> Result<u16, Stop> {
        let b = self.bytes::<2>()?;
        Ok(match enc {
            Encoding::ExplicitBe => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        })
    }

    fn u32(&mut self, enc: Encoding) -> Result<u32, Stop> {
        let b = self.bytes::<4>()?;
        Ok(match enc {
            Encoding::ExplicitBe => u32::from_be_bytes(b),
            _ => u32::from_le_bytes(b),
        })
    }

    fn skip(&mut self, n: u64) -> Result<(), Stop> {
        let done = self.r.skip_bytes(n).map_err(|e| Stop::Bad(e.to_string()))?;
        self.pos += done;
        if done < n {
            return Err(Stop::Bad(format!(
                "the inflated data set ends at byte {} inside a value",
                self.pos
            )));
        }
        Ok(())
    }

    /// One element header: tag, VR (for explicit encodings) and length. Item and delimiter
    /// tags are always in implicit form.
    fn header(&mut self, enc: Encoding) -> Result<Header, Stop> {
        let tag = (self.u16(enc)?, self.u16(enc)?);
        if tag.0 == 0xFFFE || enc == Encoding::ImplicitLe {
            return Ok((tag, None, self.u32(enc)?));
        }
        let vr = self.bytes::<2>()?;
        let long = matches!(
            &vr,
            b"OB"
                | b"OD"
                | b"OF"
                | b"OL"
                | b"OV"
                | b"OW"
                | b"SQ"
                | b"SV"
                | b"UC"
                | b"UN"
                | b"UR"
                | b"UT"
                | b"UV"
        );
        let len = if long {
            self.skip(2)?;
            self.u32(enc)?
        } else {
            self.u16(enc)? as u32
        };
        Ok((tag, Some(vr), len))
    }

    /// Walks elements until `end` (a byte position) or, when `end` is `None`, until the
    /// delimiter `until` (or the end of the file at the top level).
    fn elements(&mut self, end: u64, until: Option<(u16, u16)>, depth: u32) -> Result<(), Stop> {
        if depth > MAX_DEPTH {
            return Err(Stop::Bad(format!(
                "sequences nested deeper than {MAX_DEPTH}"
            )));
        }
        while self.pos < end {
            let at = self.pos;
            let (tag, vr, len) = match self.header(self.enc) {
                Ok(h) => h,
                Err(Stop::Eof) if depth == 0 => return Ok(()),
                Err(e) => return Err(e),
            };
            if Some(tag) == until {
                return Ok(());
            }
            let sequence = vr.as_ref().is_some_and(|v| v == b"SQ");
            if len == UNDEFINED {
                if vr.as_ref().is_some_and(|v| v == b"UN") {
                    // An implicit-VR sequence inside an explicit data set: dicom-rs reads it
                    // as explicit and takes bytes of its items for lengths (gigabytes).
                    return Err(Stop::Bad(format!(
                        "element ({:04X},{:04X}) at byte {at} is a sequence of unknown VR (UN) \
                         and undefined length, which dicom-rs misreads",
                        tag.0, tag.1
                    )));
                }
                // Pixel fragments (pixel data, or any OB/OW value), else a sequence's items.
                let fragments = tag == (0x7FE0, 0x0010)
                    || vr.as_ref().is_some_and(|v| v == b"OB" || v == b"OW");
                self.items(end, depth + 1, fragments)?;
                continue;
            }
            let stop = self.pos + len as u64;
            if stop > end {
                return Err(Stop::Bad(format!(
                    "element ({:04X},{:04X}) at byte {at} declares {len} bytes, past the end \
                     of its {} at byte {end}",
                    tag.0,
                    tag.1,
                    if depth == 0 { "file" } else { "item" }
                )));
            }
            if sequence || (self.enc == Encoding::ImplicitLe && is_sequence_tag(tag)) {
                self.items(stop, depth + 1, false)?;
                if self.pos != stop {
                    let gap = stop.saturating_sub(self.pos);
                    self.skip(gap)?;
                }
            } else {
                self.skip(len as u64)?;
            }
        }
        Ok(())
    }

    /// The items of a sequence ending at `end` (defined length) or at its delimiter; the
    /// items of pixel data (`fragments`) are bytes, any other item a data set.
    fn items(&mut self, end: u64, depth: u32, fragments: bool) -> Result<(), Stop> {
        while self.pos < end {
            let at = self.pos;
            let (tag, _, len) = self.header(Encoding::ImplicitLe.min_for(self.enc))?;
            match tag {
                SEQ_END => return Ok(()),
                ITEM if len == UNDEFINED && !fragments => {
                    self.elements(end, Some(ITEM_END), depth)?
                }
                ITEM => {
                    let stop = self.pos + len as u64;
                    if stop > end {
                        return Err(Stop::Bad(format!(
                            "item at byte {at} declares {len} bytes, past the end of its \
                             sequence at byte {end}"
                        )));
                    }
                    // A data set item's elements are bounded by the item in turn.
                    if !fragments {
                        self.elements(stop, None, depth)?;
                    }
                    let gap = stop.saturating_sub(self.pos);
                    self.skip(gap)?;
                }
                _ => {
                    return Err(Stop::Bad(format!(
                        "({:04X},{:04X}) at byte {at} where a sequence item should be",
                        tag.0, tag.1
                    )))
                }
            }
        }
        Ok(())
    }
}

impl Encoding {
    /// Items and delimiters keep the data set's byte order.
    fn min_for(self, enc: Encoding) -> Encoding {
        match enc {
            Encoding::ExplicitBe => Encoding::ExplicitBe,
            _ => self,
        }
    }
}

/// Sequences an implicit-VR file cannot mark by VR: those the reader descends into.
fn is_sequence_tag(tag: (u16, u16)) -> bool {
    use dicom_core::dictionary::DataDictionary;
    use dicom_dictionary_std::StandardDataDictionary;
    StandardDataDictionary
        .by_tag(dicom_core::Tag(tag.0, tag.1))
        .is_some_and(|e| e.vr.relaxed() == dicom_core::VR::SQ)
}

/// Checks every element length of a DICOM file (preamble and meta group included) against
/// the file before dicom-rs reads it.
pub(super) fn check_lengths(path: &Path) -> Result<(), InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let f = File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    let mut w = Walk {
        r: BufReader::new(f),
        pos: 0,
        enc: Encoding::ExplicitLe,
    };
    let bad = |what: String| format_err(path, format!("not a readable DICOM file: {what}"));
    // The deflated data set after the meta group at `start`, walked as it inflates.
    let check_inflated = |start: u64| -> Result<(), Stop> {
        let mut f = File::open(path).map_err(|e| Stop::Bad(e.to_string()))?;
        f.seek(SeekFrom::Start(start))
            .map_err(|e| Stop::Bad(e.to_string()))?;
        let mut d = Walk {
            r: DeflateDecoder::new(BufReader::new(f)),
            pos: 0,
            enc: Encoding::ExplicitLe,
        };
        match d.elements(MAX_INFLATED, None, 0) {
            Err(Stop::Bad(what)) if what.contains(&format!("at byte {MAX_INFLATED}")) => {
                Err(Stop::Bad(format!(
                    "the deflated data set inflates past {} MiB (a deflate bomb?): {what}",
                    MAX_INFLATED >> 20
                )))
            }
            r => r,
        }?;
        // Anything still inflating past the bound is refused too.
        if d.pos >= MAX_INFLATED {
            return Err(Stop::Bad(format!(
                "the deflated data set inflates past {} MiB",
                MAX_INFLATED >> 20
            )));
        }
        Ok(())
    };
    let run = |w: &mut Walk<BufReader<File>>| -> Result<(), Stop> {
        w.skip(132)?;
        // The meta group: explicit VR little endian, its transfer syntax read on the way.
        let mut syntax = String::new();
        loop {
            let mark = w.pos;
            let group = w.u16(Encoding::ExplicitLe)?;
            w.r.seek(SeekFrom::Start(mark))
                .map_err(|e| Stop::Bad(e.to_string()))?;
            w.pos = mark;
            if group != 0x0002 {
                break;
            }
            let (tag, _, l) = w.header(Encoding::ExplicitLe)?;
            if w.pos + l as u64 > len {
                return Err(Stop::Bad(format!(
                    "file meta element ({:04X},{:04X}) declares {l} bytes, past the end of \
                     the file",
                    tag.0, tag.1
                )));
            }
            if tag == (0x0002, 0x0010) && l <= 64 {
                let mut b = vec![0u8; l as usize];
                w.r.read_exact(&mut b).map_err(|_| Stop::Eof)?;
                w.pos += l as u64;
                syntax = String::from_utf8_lossy(&b)
                    .trim_end_matches(['\0', ' '])
                    .to_string();
            } else {
                w.skip(l as u64)?;
            }
        }
        w.enc = match syntax.as_str() {
            "1.2.840.10008.1.2" => Encoding::ImplicitLe,
            "1.2.840.10008.1.2.2" => Encoding::ExplicitBe,
            "1.2.840.10008.1.2.1.99" => return check_inflated(w.pos),
            _ => Encoding::ExplicitLe,
        };
        w.elements(len, None, 0)
    };

    match run(&mut w) {
        Ok(()) | Err(Stop::Eof) => Ok(()),
        Err(Stop::Bad(what)) => Err(bad(what)),
    }
}
