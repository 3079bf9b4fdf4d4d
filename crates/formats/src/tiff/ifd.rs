//! A check of a TIFF file's directory chain against the file's length, before the `tiff`
//! crate reads it: that crate sizes buffers from a tag's value count (`count × type size`,
//! up to its decoding limit) before it reads the values, so a corrupted count would make it
//! allocate gigabytes for a file of kilobytes.
//!
//! Every directory of the chain (classic TIFF and BigTIFF) is walked: its entry table must
//! lie inside the file, and every entry whose values do not fit in the entry itself must have
//! all `count × type size` bytes of them inside the file. Entries of an unknown type are
//! skipped (the decoder skips them too). A chain that loops stops the walk where it loops (the
//! decoder refuses it), and a header that is not TIFF stops it at once (the decoder says what
//! is wrong). Only sizes are checked here; what the values mean is the decoder's business.

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use brickcast_store::InputError;

use super::format_err;

/// Most entries of one directory: there are 65536 tag numbers, and a tag appears once.
const MAX_ENTRIES: u64 = 1 << 16;

/// Bytes per value of TIFF field type `t`, `None` for a type the decoder does not know.
fn type_size(t: u16) -> Option<u64> {
    Some(match t {
        1 | 2 | 6 | 7 => 1,              // BYTE, ASCII, SBYTE, UNDEFINED
        3 | 8 => 2,                      // SHORT, SSHORT
        4 | 9 | 11 | 13 => 4,            // LONG, SLONG, FLOAT, IFD
        5 | 10 | 12 | 16 | 17 | 18 => 8, // RATIONAL, SRATIONAL, DOUBLE, LONG8, SLONG8, IFD8
        _ => return None,
    })
}

struct Reader<'a> {
    r: BufReader<&'a File>,
    big_endian: bool,
}

impl Reader<'_> {
    fn bytes<const N: usize>(&mut self) -> std::io::Result<[u8; N]> {
        let mut b = [0u8; N];
        self.r.read_exact(&mut b)?;
        if self.big_endian {
            b.reverse();
        }
        Ok(b)
    }
    fn u16(&mut self) -> std::io::Result<u16> {
        self.bytes::<2>().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> std::io::Result<u32> {
        self.bytes::<4>().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> std::io::Result<u64> {
        self.bytes::<8>().map(u64::from_le_bytes)
    }
    /// An offset field: 4 bytes in classic TIFF, 8 in BigTIFF.
    fn offset(&mut self, big: bool) -> std::io::Result<u64> {
        if big {
            self.u64()
        } else {
            self.u32().map(u64::from)
        }
    }
}

/// Checks the directory chain of `file` (of `len` bytes) as the module says; errors name
/// `path` and the page (pages counted from 1 along the chain).
pub(super) fn check_directories(path: &Path, file: &File, len: u64) -> Result<(), InputError> {
    let mut f = file;
    if f.seek(SeekFrom::Start(0)).is_err() {
        return Ok(());
    }
    let mut r = Reader {
        r: BufReader::new(file),
        big_endian: false,
    };
    // Anything wrong with the header is left to the decoder, which names it.
    let Ok(order) = r.bytes::<2>() else {
        return Ok(());
    };
    r.big_endian = match &order {
        b"II" => false,
        b"MM" => true,
        _ => return Ok(()),
    };
    let big = match r.u16() {
        Ok(42) => false,
        Ok(43) => true,
        _ => return Ok(()),
    };
    if big && (r.u16().ok() != Some(8) || r.u16().ok() != Some(0)) {
        return Ok(());
    }
    let Ok(mut at) = r.offset(big) else {
        return Ok(());
    };
    let (count_bytes, entry_bytes, inline) = if big { (8, 20, 8) } else { (2, 12, 4) };
    let mut seen = HashSet::new();
    let mut page = 0u64;
    while at != 0 && seen.insert(at) {
        page += 1;
        let err = |what: String| format_err(path, format!("page {page}: {what}"));
        let eof = |_| {
            err(format!(
                "directory at offset {at} lies beyond the end of the file ({len} bytes)"
            ))
        };
        if r.r.seek(SeekFrom::Start(at)).is_err() || at.saturating_add(count_bytes) > len {
            return Err(eof(()));
        }
        let n = if big {
            r.u64().map_err(|_| eof(()))?
        } else {
            r.u16().map_err(|_| eof(()))? as u64
        };
        let end = n
            .checked_mul(entry_bytes)
            .and_then(|t| t.checked_add(at + count_bytes + inline));
        if n > MAX_ENTRIES || end.is_none_or(|e| e > len) {
            return Err(err(format!(
                "the directory at offset {at} claims {n} entries, more than the file's {len} \
                 bytes hold"
            )));
        }
        for _ in 0..n {
            let short = |_| err("directory cut short by the end of the file".into());
            let tag = r.u16().map_err(short)?;
            let ty = r.u16().map_err(short)?;
            let count = if big {
                r.u64().map_err(short)?
            } else {
                r.u32().map_err(short)? as u64
            };
            let value = r.offset(big).map_err(short)?;
            let Some(size) = type_size(ty) else {
                continue;
            };
            let Some(bytes) = count.checked_mul(size) else {
                return Err(err(format!(
                    "tag {tag} claims {count} values, more than any file holds"
                )));
            };
            if bytes > inline && value.checked_add(bytes).is_none_or(|e| e > len) {
                return Err(err(format!(
                    "tag {tag} claims {count} values ({bytes} bytes at offset {value}), beyond \
                     the end of the file ({len} bytes)"
                )));
            }
        }
        at = r
            .offset(big)
            .map_err(|_| err("directory cut short by the end of the file".into()))?;
    }
    Ok(())
}
