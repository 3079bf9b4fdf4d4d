//! NIfTI-1 through `input::open`: small volumes written in every supported variant (`.nii` and
//! `.nii.gz`, every type and byte order) must stream back as the expected little-endian voxels
//! with the right meta; malformed headers must give an error naming the file.

use std::fs;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{VolumeSource, VoxelType};
use brickcast_testkit::{RawVolume, VOXEL_TYPES};

mod inputs;

use inputs::*;

// ---------------------------------------------------------------- NIfTI-1

/// Fields of a hand-written NIfTI-1 header.
#[derive(Clone)]
struct Nii {
    dim: [i16; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f32; 8],
    vox_offset: f32,
    scl_slope: f32,
    scl_inter: f32,
    qform_code: i16,
    sform_code: i16,
    qoffset: [f32; 3],
    srow_t: [f32; 3],
    magic: [u8; 4],
    sizeof_hdr: i32,
}

fn nii_code(ty: VoxelType) -> (i16, i16) {
    match ty {
        VoxelType::U8 => (2, 8),
        VoxelType::U16 => (512, 16),
        VoxelType::I16 => (4, 16),
        VoxelType::F32 => (16, 32),
    }
}

impl Nii {
    fn for_vol(v: &RawVolume) -> Nii {
        let (datatype, bitpix) = nii_code(v.voxel_type());
        Nii {
            dim: [
                3,
                v.meta.dims[0] as i16,
                v.meta.dims[1] as i16,
                v.meta.dims[2] as i16,
                1,
                1,
                1,
                1,
            ],
            datatype,
            bitpix,
            pixdim: [
                1.0,
                v.meta.spacing[0] as f32,
                v.meta.spacing[1] as f32,
                v.meta.spacing[2] as f32,
                1.0,
                1.0,
                1.0,
                1.0,
            ],
            vox_offset: 352.0,
            scl_slope: 1.0,
            scl_inter: 0.0,
            qform_code: 1,
            sform_code: 0,
            qoffset: [-10.0, 20.0, 30.5],
            srow_t: [0.0; 3],
            magic: *b"n+1\0",
            sizeof_hdr: 348,
        }
    }

    /// The 348-byte header, 4 extension bytes and padding up to `vox_offset`.
    fn encode(&self, order: ByteOrder) -> Vec<u8> {
        let mut b = vec![0u8; 348];
        let big = order == ByteOrder::Big;
        let i16b = |v: i16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let i32b = |v: i32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        b[0..4].copy_from_slice(&i32b(self.sizeof_hdr));
        b[38] = b'r'; // regular
        for (i, d) in self.dim.iter().enumerate() {
            b[40 + 2 * i..42 + 2 * i].copy_from_slice(&i16b(*d));
        }
        b[70..72].copy_from_slice(&i16b(self.datatype));
        b[72..74].copy_from_slice(&i16b(self.bitpix));
        for (i, p) in self.pixdim.iter().enumerate() {
            b[76 + 4 * i..80 + 4 * i].copy_from_slice(&f32b(*p));
        }
        b[108..112].copy_from_slice(&f32b(self.vox_offset));
        b[112..116].copy_from_slice(&f32b(self.scl_slope));
        b[116..120].copy_from_slice(&f32b(self.scl_inter));
        b[123] = 2; // xyzt_units: mm
        b[252..254].copy_from_slice(&i16b(self.qform_code));
        b[254..256].copy_from_slice(&i16b(self.sform_code));
        for a in 0..3 {
            b[268 + 4 * a..272 + 4 * a].copy_from_slice(&f32b(self.qoffset[a]));
            // srow_x/y/z at 280/296/312, translation is the fourth element.
            b[280 + 16 * a + 12..280 + 16 * a + 16].copy_from_slice(&f32b(self.srow_t[a]));
        }
        b[344..348].copy_from_slice(&self.magic);
        b.extend([0u8; 4]); // no extensions
        if self.vox_offset.is_finite() && self.vox_offset as usize > b.len() {
            b.resize(self.vox_offset as usize, 0xee);
        }
        b
    }
}

#[test]
fn nifti_types_orders_and_gzip() {
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for ty in VOXEL_TYPES {
        for order in ORDERS {
            n += 1;
            let v = vol(ty, [6, 4, 3], [0.8, 0.8, 1.5], n);
            let file = [Nii::for_vol(&v).encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("v{n}.nii"));
            fs::write(&p, &file).unwrap();
            expect_volume(&format!(".nii {ty} {order:?}"), &p, &v);
            let p = dir.path().join(format!("v{n}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_volume(&format!(".nii.gz {ty} {order:?}"), &p, &v);
        }
    }
}

#[test]
fn nifti_variants() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::U16, [5, 3, 2], [2.0, 1.0, 0.5], 4);
    let edits: Vec<(&str, Edit<Nii>)> = vec![
        (
            "vox_offset 416",
            Box::new(|h: &mut Nii| h.vox_offset = 416.0),
        ),
        (
            "dim[0] 4 with dim[4] 1",
            Box::new(|h: &mut Nii| h.dim[0] = 4),
        ),
        (
            "dim[0] 5 with extra dims 1",
            Box::new(|h: &mut Nii| h.dim[0] = 5),
        ),
        (
            "negative pixdim",
            Box::new(|h: &mut Nii| h.pixdim[1] = -2.0),
        ),
        ("scl_slope 0", Box::new(|h: &mut Nii| h.scl_slope = 0.0)),
        (
            "scl_slope 0 with an intercept (ignored)",
            Box::new(|h: &mut Nii| (h.scl_slope, h.scl_inter) = (0.0, 5.0)),
        ),
        (
            "sform only",
            Box::new(|h: &mut Nii| {
                (h.qform_code, h.sform_code, h.srow_t) = (0, 2, [1.0, 2.0, 3.0])
            }),
        ),
    ];
    for (i, (name, edit)) in edits.into_iter().enumerate() {
        for order in ORDERS {
            let mut h = Nii::for_vol(&v);
            edit(&mut h);
            let file = [h.encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("v{i}{order:?}.nii"));
            fs::write(&p, &file).unwrap();
            expect_volume(&format!("{name} {order:?}"), &p, &v);
            let p = dir.path().join(format!("v{i}{order:?}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_volume(&format!("{name} {order:?} gz"), &p, &v);
        }
    }
    // The origin (informational) follows the qform offset, else the sform translation.
    let p = dir.path().join("v0Little.nii");
    assert_eq!(
        input::open(&p, &RawOptions::default())
            .unwrap()
            .meta()
            .origin,
        [-10.0, 20.0, 30.5]
    );
    let p = dir.path().join("v6Big.nii");
    assert_eq!(
        input::open(&p, &RawOptions::default())
            .unwrap()
            .meta()
            .origin,
        [1.0, 2.0, 3.0]
    );
}

#[test]
fn nifti_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::I16, [4, 3, 2], [1.0; 3], 2);
    let edits: Vec<(&str, Edit<Nii>, &[&str])> = vec![
        (
            "int32",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (8, 32)),
            // int32 is read now: this file holds i16 bytes, half of what int32 needs.
            &["truncated"],
        ),
        (
            "float64",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (64, 64)),
            &["truncated"],
        ),
        (
            "rgb24",
            Box::new(|h: &mut Nii| (h.datatype, h.bitpix) = (128, 24)),
            &["unsupported", "colour", "RGB24"],
        ),
        (
            "unknown datatype",
            Box::new(|h: &mut Nii| h.datatype = 3),
            &["datatype", "3"],
        ),
        (
            "dim[0] 2",
            // A 2-D image (dim[3] ignored): the file holds two slices' bytes for one.
            Box::new(|h: &mut Nii| h.dim[0] = 2),
            &["4x3x1"],
        ),
        (
            "dim[0] 0",
            Box::new(|h: &mut Nii| h.dim[0] = 0),
            &["dim[0] = 0"],
        ),
        (
            "dim[4] 2",
            // Two time points: the file holds one.
            Box::new(|h: &mut Nii| (h.dim[0], h.dim[4]) = (4, 2)),
            &["truncated"],
        ),
        (
            "dim[5] 3",
            Box::new(|h: &mut Nii| (h.dim[0], h.dim[5]) = (5, 3)),
            &["unsupported", "dim[5] = 3", "channels"],
        ),
        (
            "dim[2] 0",
            Box::new(|h: &mut Nii| h.dim[2] = 0),
            &["dim[2] = 0"],
        ),
        (
            "dim[3] negative",
            Box::new(|h: &mut Nii| h.dim[3] = -4),
            &["dim[3] = -4"],
        ),
        (
            "pixdim 0",
            Box::new(|h: &mut Nii| h.pixdim[2] = 0.0),
            &["pixdim[2] = 0"],
        ),
        (
            "pixdim inf",
            Box::new(|h: &mut Nii| h.pixdim[3] = f32::INFINITY),
            &["pixdim[3]"],
        ),
        (
            "vox_offset too small",
            Box::new(|h: &mut Nii| h.vox_offset = 100.0),
            &["vox_offset"],
        ),
        (
            "vox_offset fractional",
            Box::new(|h: &mut Nii| h.vox_offset = 352.5),
            &["vox_offset"],
        ),
        (
            "magic",
            Box::new(|h: &mut Nii| h.magic = *b"abc\0"),
            &["not a NIfTI-1"],
        ),
        (
            "header/image pair",
            Box::new(|h: &mut Nii| h.magic = *b"ni1\0"),
            &["ni1", ".hdr"],
        ),
        (
            "sizeof_hdr",
            Box::new(|h: &mut Nii| h.sizeof_hdr = 123),
            &["sizeof_hdr"],
        ),
        (
            "NIfTI-2",
            Box::new(|h: &mut Nii| h.sizeof_hdr = 540),
            &["NIfTI-2"],
        ),
    ];
    for (i, (name, edit, parts)) in edits.into_iter().enumerate() {
        let mut h = Nii::for_vol(&v);
        edit(&mut h);
        for order in ORDERS {
            let file = [h.encode(order), v.bytes_in(order)].concat();
            let p = dir.path().join(format!("bad{i}{order:?}.nii"));
            fs::write(&p, &file).unwrap();
            expect_error(&format!("{name} {order:?}"), &p, &p, parts);
            let p = dir.path().join(format!("bad{i}{order:?}.nii.gz"));
            fs::write(&p, gzip(&file)).unwrap();
            expect_error(&format!("{name} {order:?} gz"), &p, &p, parts);
        }
    }
    let good = [Nii::for_vol(&v).encode(ByteOrder::Little), v.bytes.clone()].concat();
    for (name, bytes, parts) in [
        ("short header", good[..200].to_vec(), &["too short"][..]),
        ("tiny file", good[..2].to_vec(), &["too short"][..]),
        (
            "short data",
            good[..good.len() - 3].to_vec(),
            &["truncated"][..],
        ),
        ("header only", good[..352].to_vec(), &["truncated"][..]),
    ] {
        let p = dir.path().join(format!("{}.nii", name.replace(' ', "_")));
        fs::write(&p, &bytes).unwrap();
        expect_error(name, &p, &p, parts);
        let p = dir
            .path()
            .join(format!("{}.nii.gz", name.replace(' ', "_")));
        fs::write(&p, gzip(&bytes)).unwrap();
        expect_error(&format!("{name} gz"), &p, &p, parts);
    }
}
