//! Brick codecs: how a brick's voxel bytes are stored (docs/format.md § Compressed bricks).
//!
//! A compressed brick is stored as a 4-byte CRC-32 of its decoded voxel bytes followed by the
//! codec's payload: a raw LZ4 block (codec 1, `lz4_flex`) or one Zstandard frame (codec 2,
//! the reference C library through the `zstd` crate). The index CRC covers the stored bytes
//! (so corruption is found before anything is decoded); the inner CRC covers what the decoder
//! produced (so a decoder that disagrees with the encoder cannot yield a silently wrong
//! image). The decoded length must equal the geometry's exactly.

use std::cell::RefCell;
use std::fmt;
use std::str::FromStr;

pub use crate::header::CODEC_NONE;
/// Codec 1: a 4-byte CRC-32 of the voxels, then a raw LZ4 block (no frame, no size prefix).
pub const CODEC_LZ4: u8 = 1;
/// Codec 2: a 4-byte CRC-32 of the voxels, then one Zstandard frame.
pub const CODEC_ZSTD: u8 = 2;
/// Bytes before a compressed brick's payload: the CRC-32 of the decoded voxels.
pub const CODEC_PREFIX: u64 = 4;
/// Default Zstandard level of `--compression zstd`.
pub const DEFAULT_ZSTD_LEVEL: i32 = 3;

/// How the writer stores bricks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// Every brick as is (codec 0): the format before compression, byte for byte.
    #[default]
    None,
    /// LZ4 blocks (codec 1).
    Lz4,
    /// Zstandard frames at this level, 1..=22 (codec 2).
    Zstd(i32),
}

impl Compression {
    /// The codec code this compression writes (bricks it does not shrink are stored as
    /// codec 0 whatever it is).
    pub fn codec(self) -> u8 {
        match self {
            Compression::None => CODEC_NONE,
            Compression::Lz4 => CODEC_LZ4,
            Compression::Zstd(_) => CODEC_ZSTD,
        }
    }
}

impl fmt::Display for Compression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Compression::None => f.write_str("none"),
            Compression::Lz4 => f.write_str("lz4"),
            Compression::Zstd(l) => write!(f, "zstd:{l}"),
        }
    }
}

impl FromStr for Compression {
    type Err = String;
    /// `none`, `lz4`, `zstd` or `zstd:LEVEL` (1..=22).
    fn from_str(s: &str) -> Result<Compression, String> {
        match s {
            "none" => return Ok(Compression::None),
            "lz4" => return Ok(Compression::Lz4),
            "zstd" => return Ok(Compression::Zstd(DEFAULT_ZSTD_LEVEL)),
            _ => {}
        }
        if let Some(l) = s.strip_prefix("zstd:") {
            return match l.parse::<i32>() {
                Ok(l) if (1..=22).contains(&l) => Ok(Compression::Zstd(l)),
                _ => Err(format!("zstd level `{l}` (expected a whole number 1..=22)")),
            };
        }
        Err(format!(
            "unknown compression `{s}` (expected none, lz4, zstd or zstd:LEVEL)"
        ))
    }
}

/// The name of a codec code, for messages and `info`.
pub fn codec_name(codec: u8) -> &'static str {
    match codec {
        CODEC_NONE => "none",
        CODEC_LZ4 => "lz4",
        CODEC_ZSTD => "zstd",
        _ => "unknown",
    }
}

/// Whether this build decodes `codec`.
pub fn codec_known(codec: u8) -> bool {
    matches!(codec, CODEC_NONE | CODEC_LZ4 | CODEC_ZSTD)
}

/// A brick encoder: the writer holds one (with its Zstandard context) for the whole store.
pub(crate) struct Encoder {
    compression: Compression,
    zstd: Option<zstd::bulk::Compressor<'static>>,
    out: Vec<u8>,
}

impl Encoder {
    pub fn new(compression: Compression) -> std::io::Result<Encoder> {
        let zstd = match compression {
            Compression::Zstd(l) => Some(zstd::bulk::Compressor::new(l)?),
            _ => None,
        };
        Ok(Encoder {
            compression,
            zstd,
            out: Vec::new(),
        })
    }

    /// Encodes `raw`: returns the codec and the bytes to store. A brick that its codec does not
    /// make smaller is stored as is (codec 0), so a compressed brick is always shorter than
    /// the geometry's length.
    pub fn encode<'a>(&'a mut self, raw: &'a [u8]) -> std::io::Result<(u8, &'a [u8])> {
        let p = CODEC_PREFIX as usize;
        let n = match self.compression {
            Compression::None => return Ok((CODEC_NONE, raw)),
            Compression::Lz4 => {
                self.out
                    .resize(p + lz4_flex::block::get_maximum_output_size(raw.len()), 0);
                lz4_flex::block::compress_into(raw, &mut self.out[p..])
                    .map_err(std::io::Error::other)?
            }
            Compression::Zstd(_) => {
                self.out
                    .resize(p + zstd::zstd_safe::compress_bound(raw.len()), 0);
                let c = self.zstd.as_mut().expect("a zstd encoder has a context");
                c.compress_to_buffer(raw, &mut self.out[p..])?
            }
        };
        if p + n >= raw.len() {
            return Ok((CODEC_NONE, raw));
        }
        self.out.truncate(p + n);
        self.out[..p].copy_from_slice(&crc32fast::hash(raw).to_le_bytes());
        Ok((self.compression.codec(), &self.out))
    }
}

/// Why a compressed brick did not decode (the reader adds file and brick).
#[derive(Debug, PartialEq)]
pub enum DecodeProblem {
    /// The codec is not one this build knows.
    Unknown(u8),
    /// The stored bytes are not a valid stream of the codec (`what` from the decoder).
    Corrupt(String),
    /// The stream decoded to the wrong number of bytes.
    Length { decoded: u64, expected: u64 },
    /// The decoded voxels do not match the CRC stored before the payload.
    Checksum { stored: u32, computed: u32 },
}

impl fmt::Display for DecodeProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeProblem::Unknown(c) => write!(f, "codec {c} is not supported by this build"),
            DecodeProblem::Corrupt(w) => write!(f, "compressed data is corrupt ({w})"),
            DecodeProblem::Length { decoded, expected } => write!(
                f,
                "decompressed to {decoded} bytes, the geometry needs {expected}"
            ),
            DecodeProblem::Checksum { stored, computed } => write!(
                f,
                "decoded voxels fail their checksum (stored {stored:#010x}, computed \
                 {computed:#010x})"
            ),
        }
    }
}

struct Scratch {
    out: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

thread_local! {
    /// Each reader thread's decode buffer and Zstandard context, reused brick after brick.
    static SCRATCH: RefCell<Scratch> = const { RefCell::new(Scratch { out: Vec::new(), zstd: None }) };
}

/// Decodes the stored bytes of a brick of `codec` (not 0) to `expected` voxel bytes and
/// calls `f` with them; the bytes live in a buffer of the calling thread, reused between
/// calls.
pub(crate) fn decode_with<T>(
    codec: u8,
    stored: &[u8],
    expected: u64,
    f: impl FnOnce(&[u8]) -> T,
) -> Result<T, DecodeProblem> {
    if !codec_known(codec) || codec == CODEC_NONE {
        return Err(DecodeProblem::Unknown(codec));
    }
    let p = CODEC_PREFIX as usize;
    if stored.len() <= p {
        return Err(DecodeProblem::Corrupt(format!(
            "{} stored bytes leave no payload after the 4-byte checksum",
            stored.len()
        )));
    }
    let want = u32::from_le_bytes(stored[..p].try_into().expect("4 bytes"));
    let payload = &stored[p..];
    let expected_len = usize::try_from(expected).map_err(|_| DecodeProblem::Length {
        decoded: 0,
        expected,
    })?;
    SCRATCH.with(|s| {
        let s = &mut *s.borrow_mut();
        // One byte more than expected, so that a stream that decodes longer is told apart.
        s.out.resize(expected_len + 1, 0);
        let n = match codec {
            CODEC_LZ4 => lz4_flex::block::decompress_into(payload, &mut s.out)
                .map_err(|e| DecodeProblem::Corrupt(format!("lz4: {e}")))?,
            _ => {
                if s.zstd.is_none() {
                    s.zstd = Some(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| DecodeProblem::Corrupt(format!("zstd: {e}")))?,
                    );
                }
                let d = s.zstd.as_mut().expect("just made");
                d.decompress_to_buffer(payload, &mut s.out)
                    .map_err(|e| DecodeProblem::Corrupt(format!("zstd: {e}")))?
            }
        };
        if n != expected_len {
            return Err(DecodeProblem::Length {
                decoded: n as u64,
                expected,
            });
        }
        let voxels = &s.out[..n];
        let computed = crc32fast::hash(voxels);
        if computed != want {
            return Err(DecodeProblem::Checksum {
                stored: want,
                computed,
            });
        }
        Ok(f(voxels))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        (0..4096u32).map(|i| ((i / 64) % 7) as u8).collect()
    }

    #[test]
    fn parses_every_spelling_and_refuses_the_rest() {
        assert_eq!("none".parse(), Ok(Compression::None));
        assert_eq!("lz4".parse(), Ok(Compression::Lz4));
        assert_eq!("zstd".parse(), Ok(Compression::Zstd(3)));
        assert_eq!("zstd:19".parse(), Ok(Compression::Zstd(19)));
        for bad in ["zstd:0", "zstd:23", "zstd:x", "gzip", ""] {
            assert!(bad.parse::<Compression>().is_err(), "{bad}");
        }
        assert_eq!(Compression::Zstd(5).to_string(), "zstd:5");
    }

    #[test]
    fn round_trips_and_checks_every_codec() {
        let raw = sample();
        for c in [
            Compression::Lz4,
            Compression::Zstd(1),
            Compression::Zstd(19),
        ] {
            let mut enc = Encoder::new(c).unwrap();
            let (codec, stored) = enc.encode(&raw).unwrap();
            assert_eq!(codec, c.codec());
            assert!(stored.len() < raw.len() / 4, "{c}: {}", stored.len());
            let stored = stored.to_vec();
            let back = decode_with(codec, &stored, raw.len() as u64, |v| v.to_vec()).unwrap();
            assert_eq!(back, raw);
            // A wrong expected length is refused, shorter or longer.
            for wrong in [raw.len() as u64 - 1, raw.len() as u64 + 1] {
                assert!(matches!(
                    decode_with(codec, &stored, wrong, |_| ()),
                    Err(DecodeProblem::Length { .. }) | Err(DecodeProblem::Corrupt(_))
                ));
            }
            // A wrong inner checksum is refused.
            let mut bad = stored.clone();
            bad[0] ^= 1;
            assert!(matches!(
                decode_with(codec, &bad, raw.len() as u64, |_| ()),
                Err(DecodeProblem::Checksum { .. })
            ));
            // A truncated payload never decodes to the voxels.
            let cut = &stored[..stored.len() - 1];
            assert!(decode_with(codec, cut, raw.len() as u64, |_| ()).is_err());
        }
    }

    #[test]
    fn incompressible_bricks_are_stored_as_is() {
        let mut x = 0x1234_5678u32;
        let raw: Vec<u8> = (0..4096)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                x as u8
            })
            .collect();
        for c in [Compression::Lz4, Compression::Zstd(3)] {
            let mut enc = Encoder::new(c).unwrap();
            let (codec, stored) = enc.encode(&raw).unwrap();
            assert_eq!(codec, CODEC_NONE, "{c}");
            assert_eq!(stored, &raw[..]);
        }
    }

    #[test]
    fn unknown_codecs_are_named() {
        let e = decode_with(9, &[0; 16], 8, |_| ()).unwrap_err();
        assert_eq!(e.to_string(), "codec 9 is not supported by this build");
    }
}
