//! NIfTI-1 input: single-file `.nii` and `.nii.gz`. The `nifti` crate parses the 348-byte
//! header; the voxels after `vox_offset` are streamed slice by slice.
//!
//! Supported: datatypes uint8, uint16, int16 and float32 (with the matching `bitpix`);
//! `dim[0]` 3 (or more with every extra dimension 1); either byte order (the one in which
//! `sizeof_hdr` reads 348). Scaled data (`scl_slope` other than 0 or 1, or a non-zero
//! `scl_inter`) is refused because the store holds raw values, and so are non-finite scale
//! factors. Spacing is `|pixdim[1..4]|`;
//! the origin (informational) is the qform offset, else the sform translation.

use std::io::{BufReader, Read};
use std::path::Path;

use ::nifti::{Endianness, NiftiHeader, NiftiType};

use super::stream::open_file;
use super::{
    format_err, io_err, open_data, unsupported, ByteOrder, Compression, Skip, StreamSource,
};
use crate::error::{InputError, Num};
use crate::source::VolumeMeta;
use crate::voxel::VoxelType;

const NIFTI1_HEADER: usize = 348;

/// An f32 header value as the f64 of its shortest decimal form (`0.8f32` → `0.8`, not
/// `0.800000011920929`): what the writer of the file meant.
fn widen(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// Reads up to `buf.len()` bytes; returns how many were read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Opens a NIfTI-1 volume (`.nii` or `.nii.gz`, gzip recognised by its magic) as a slice stream.
pub fn open_nifti(path: &Path) -> Result<StreamSource, InputError> {
    let bad = |what: String| format_err(path, what);
    let io = io_err(path);
    let mut file = BufReader::new(open_file(path)?.0);
    let mut magic = [0u8; 2];
    let got = read_full(&mut file, &mut magic).map_err(&io)?;
    let gzip = got == 2 && magic == [0x1f, 0x8b];
    drop(file);
    let file = BufReader::new(open_file(path)?.0);
    let mut reader: Box<dyn Read> = if gzip {
        Box::new(flate2::read::MultiGzDecoder::new(file))
    } else {
        Box::new(file)
    };
    let mut hb = [0u8; NIFTI1_HEADER];
    let got = read_full(&mut reader, &mut hb).map_err(&io)?;
    if got < 4 {
        return Err(bad(format!(
            "{got} bytes is too short for a NIfTI-1 header ({NIFTI1_HEADER} bytes)"
        )));
    }
    let sizeof_hdr = [
        i32::from_le_bytes(hb[..4].try_into().expect("4")),
        i32::from_be_bytes(hb[..4].try_into().expect("4")),
    ];
    if sizeof_hdr.contains(&540) {
        return Err(unsupported(path, "NIfTI-2 (only NIfTI-1 is supported)"));
    }
    if !sizeof_hdr.contains(&(NIFTI1_HEADER as i32)) {
        return Err(bad(format!(
            "not a NIfTI-1 file (sizeof_hdr is {}, expected {NIFTI1_HEADER})",
            sizeof_hdr[0]
        )));
    }
    if got < NIFTI1_HEADER {
        return Err(bad(format!(
            "{got} bytes is too short for a NIfTI-1 header ({NIFTI1_HEADER} bytes)"
        )));
    }
    drop(reader);
    // The byte order is the one in which sizeof_hdr reads 348. dim[0] is checked here, as read
    // in that order: the nifti crate guesses the order from dim[0] and would report an out of
    // range value byte-swapped.
    let big = sizeof_hdr[0] != NIFTI1_HEADER as i32;
    let dim0 = if big {
        i16::from_be_bytes([hb[40], hb[41]])
    } else {
        i16::from_le_bytes([hb[40], hb[41]])
    };
    if !(3..=7).contains(&dim0) {
        return Err(bad(format!(
            "dim[0] = {dim0}: only 3-D volumes are supported{}",
            if (1..=7).contains(&dim0) {
                ""
            } else {
                " (a NIfTI-1 dim[0] is 1 to 7)"
            }
        )));
    }
    let h = NiftiHeader::from_reader(&hb[..]).map_err(|e| match e {
        ::nifti::NiftiError::InvalidFormat => bad(format!(
            "not a NIfTI-1 file (magic {:?}, expected \"n+1\")",
            String::from_utf8_lossy(&hb[344..347])
        )),
        e => bad(format!("invalid NIfTI-1 header: {e}")),
    })?;
    if &h.magic == b"ni1\0" {
        return Err(unsupported(
            path,
            "NIfTI-1 header/image pair (magic \"ni1\": the voxels are in a separate .img file)",
        ));
    }

    if (h.endianness == Endianness::Big) != big || h.dim[0] as i16 != dim0 {
        return Err(bad(format!(
            "inconsistent byte order (sizeof_hdr reads 348 {}-endian, dim[0] does not)",
            if big { "big" } else { "little" }
        )));
    }
    let nd = dim0 as usize;
    if let Some(a) = (4..=nd).find(|&a| h.dim[a] != 1) {
        return Err(unsupported(
            path,
            format!(
                "{nd}-D NIfTI with dim[{a}] = {} (only 3-D volumes, extra dimensions of size 1)",
                h.dim[a] as i16
            ),
        ));
    }
    let mut dims = [0u64; 3];
    for (a, out) in dims.iter_mut().enumerate() {
        let d = h.dim[a + 1] as i16;
        if d <= 0 {
            return Err(bad(format!(
                "dim[{}] = {d}: every dimension must be at least 1",
                a + 1
            )));
        }
        *out = d as u64;
    }

    let ty = match h.data_type() {
        Ok(NiftiType::Uint8) => VoxelType::U8,
        Ok(NiftiType::Uint16) => VoxelType::U16,
        Ok(NiftiType::Int16) => VoxelType::I16,
        Ok(NiftiType::Float32) => VoxelType::F32,
        Ok(other) => {
            return Err(unsupported(
                path,
                format!(
                    "NIfTI datatype {other:?} (code {}; supported: uint8, uint16, int16, float32)",
                    h.datatype
                ),
            ))
        }
        Err(_) => return Err(bad(format!("unknown NIfTI datatype code {}", h.datatype))),
    };

    let bits = 8 * ty.size() as i16;
    if h.bitpix != bits {
        return Err(bad(format!(
            "bitpix {} does not match datatype {} ({ty}, {bits} bits per voxel)",
            h.bitpix, h.datatype
        )));
    }

    // scl_slope 0 means no scaling (scl_inter is then ignored); 1 with scl_inter 0 is the
    // identity. A non-finite scale factor is not a scaling anyone meant: refuse it.
    let (slope, inter) = (h.scl_slope, h.scl_inter);
    if !slope.is_finite() || (slope != 0.0 && !inter.is_finite()) {
        return Err(bad(format!(
            "scl_slope = {}, scl_inter = {}: the scale factors must be finite",
            Num(slope),
            Num(inter)
        )));
    }
    if slope != 0.0 && (slope != 1.0 || inter != 0.0) {
        return Err(unsupported(
            path,
            format!(
                "scaled voxel values (scl_slope = {}, scl_inter = {}); the store holds raw values",
                Num(slope),
                Num(inter)
            ),
        ));
    }

    let mut spacing = [1.0f64; 3];
    for (a, out) in spacing.iter_mut().enumerate() {
        let p = widen(h.pixdim[a + 1].abs());
        if !p.is_finite() || p == 0.0 {
            return Err(bad(format!(
                "pixdim[{}] = {}: voxel spacing must be finite and non-zero",
                a + 1,
                Num(h.pixdim[a + 1])
            )));
        }
        *out = p;
    }
    let origin = if h.qform_code <= 0 && h.sform_code > 0 {
        [h.srow_x[3], h.srow_y[3], h.srow_z[3]].map(widen)
    } else {
        [h.quatern_x, h.quatern_y, h.quatern_z].map(widen)
    };

    let vox = h.vox_offset;
    if !vox.is_finite() || vox < NIFTI1_HEADER as f32 || vox.fract() != 0.0 {
        return Err(bad(format!(
            "vox_offset {}: must be a whole number of bytes, at least {NIFTI1_HEADER}",
            Num(vox)
        )));
    }
    let order = match h.endianness {
        Endianness::Little => ByteOrder::Little,
        Endianness::Big => ByteOrder::Big,
    };
    let meta = VolumeMeta {
        dims,
        voxel_type: ty,
        spacing,
        origin,
    };
    if gzip {
        open_data(
            path,
            path,
            0,
            Skip::Bytes(vox as u64),
            Compression::Gzip,
            meta,
            order,
        )
    } else {
        open_data(
            path,
            path,
            vox as u64,
            Skip::Bytes(0),
            Compression::None,
            meta,
            order,
        )
    }
}
