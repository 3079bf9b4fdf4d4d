//! TIFF input beyond the store's own voxel types and codecs, and the hostile cases that once
//! aborted or skipped: u32, i32, u64, i64, f16 and f64 pages converted by the one rule of
//! `brickcast_store::sample` (i8 through it too), zstd pages, LZMA and other unread
//! compressions refused by name, directories whose tag counts or page sizes reach beyond the
//! file refused before anything is allocated from them, and stack entries that are not
//! readable regular files named instead of skipped.
//!
//! Files are written with the `tiff` crate's encoder or, where it has no such option (zstd,
//! LZMA, f16, corrupted directories), by hand.

use std::fs::File;
use std::path::{Path, PathBuf};

use brickcast_formats::tiff::{open_tiff, open_tiff_stack};
use brickcast_formats::{open, InputOptions, RawOptions, VolumeSource};
use brickcast_store::sample::SampleType;
use brickcast_store::VoxelType;
use brickcast_testkit::one_line_error;
use tiff::encoder::colortype::{self, ColorType};
use tiff::encoder::{TiffEncoder, TiffValue};

fn read_all(src: &mut dyn VolumeSource) -> Vec<u8> {
    let n = src.meta().slice_bytes();
    let mut out = vec![0u8; n * src.meta().dims[2] as usize];
    for s in out.chunks_exact_mut(n) {
        src.read_slice(s).expect("slice reads");
    }
    out
}

fn not_tested(what: &str, why: &str) {
    brickcast_testkit::not_tested("tiff_types", what, why, brickcast_testkit::Expected::Maybe);
}

fn f32_opts() -> InputOptions {
    InputOptions::from(RawOptions {
        voxel_type: Some(VoxelType::F32),
        ..RawOptions::default()
    })
}

const W: u32 = 5;
const H: u32 = 4;
const NZ: usize = 3;

/// Writes `vals` (NZ pages of W×H) as a multi-page TIFF of colour type `C`.
fn write<C: ColorType>(p: &Path, vals: &[C::Inner])
where
    [C::Inner]: TiffValue,
{
    let mut e = TiffEncoder::new(File::create(p).unwrap()).unwrap();
    let n = (W * H) as usize;
    for z in 0..NZ {
        e.write_image::<C>(W, H, &vals[z * n..(z + 1) * n]).unwrap();
    }
}

fn le<T: Copy>(v: &[T], f: impl Fn(T) -> Vec<u8>) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

fn values(n: usize, f: impl Fn(usize) -> i64) -> Vec<i64> {
    (0..n).map(f).collect()
}

const N: usize = (W * H) as usize * NZ;

#[test]
fn wide_integers_become_the_narrowest_stored_type_that_holds_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // u32 labels up to 65535 → u16, exactly.
    let v = values(N, |i| (i as i64 * 4099) % 65536);
    let p = d.join("u32.tif");
    write::<colortype::Gray32>(&p, &v.iter().map(|&x| x as u32).collect::<Vec<_>>());
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.sample_type(), SampleType::U32);
    assert_eq!(s.meta().voxel_type, VoxelType::U16);
    assert_eq!(
        read_all(&mut s),
        le(&v, |x| (x as u16).to_le_bytes().to_vec())
    );
    // i32 within i16 → i16.
    let v = values(N, |i| i as i64 * 517 - 20000);
    let p = d.join("i32.tif");
    write::<colortype::GrayI32>(&p, &v.iter().map(|&x| x as i32).collect::<Vec<_>>());
    let mut s = open(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::I16);
    assert_eq!(
        read_all(&mut *s),
        le(&v, |x| (x as i16).to_le_bytes().to_vec())
    );
    // i64 beyond 16 bits but within ±2^24 → f32, exactly.
    let v = values(N, |i| (i as i64 - 30) * 250_000);
    let p = d.join("i64.tif");
    write::<colortype::GrayI64>(&p, &v);
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::F32);
    assert_eq!(
        read_all(&mut s),
        le(&v, |x| (x as f32).to_le_bytes().to_vec())
    );
    // u64 beyond 2^24: refused, naming --dtype f32, which accepts the rounding.
    let v: Vec<u64> = (0..N as u64).map(|i| (1 << 30) + i).collect();
    let p = d.join("u64.tif");
    write::<colortype::Gray64>(&p, &v);
    one_line_error(open_tiff(&p, &InputOptions::default()), &p, "--dtype f32");
    let mut s = open_tiff(&p, &f32_opts()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::F32);
    assert_eq!(
        read_all(&mut s),
        le(&v, |x| (x as f32).to_le_bytes().to_vec())
    );
}

#[test]
fn f64_is_read_when_exact_in_f32_and_rounded_only_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let exact: Vec<f64> = (0..N).map(|i| i as f64 * 0.25 - 3.0).collect();
    let p = dir.path().join("exact.tif");
    write::<colortype::Gray64Float>(&p, &exact);
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::F32);
    assert_eq!(
        read_all(&mut s),
        le(&exact, |x| (x as f32).to_le_bytes().to_vec())
    );

    let inexact: Vec<f64> = (0..N).map(|i| i as f64 * 0.1).collect();
    let p = dir.path().join("inexact.tif");
    write::<colortype::Gray64Float>(&p, &inexact);
    one_line_error(open_tiff(&p, &InputOptions::default()), &p, "--dtype f32");
    let mut s = open_tiff(&p, &f32_opts()).unwrap();
    assert_eq!(
        read_all(&mut s),
        le(&inexact, |x| (x as f32).to_le_bytes().to_vec())
    );
}

#[test]
fn stacks_of_wide_types_are_surveyed_and_converted_too() {
    let dir = tempfile::tempdir().unwrap();
    let v = values(N, |i| i as i64 * 3);
    let n = (W * H) as usize;
    for z in 0..NZ {
        let p = dir.path().join(format!("s{z}.tif"));
        let px: Vec<u32> = v[z * n..(z + 1) * n].iter().map(|&x| x as u32).collect();
        TiffEncoder::new(File::create(&p).unwrap())
            .unwrap()
            .write_image::<colortype::Gray32>(W, H, &px)
            .unwrap();
    }
    let mut s = open_tiff_stack(dir.path(), &InputOptions::default()).unwrap();
    assert_eq!(s.sample_type(), SampleType::U32);
    assert_eq!(s.meta().voxel_type, VoxelType::I16);
    assert_eq!(
        read_all(&mut s),
        le(&v, |x| (x as i16).to_le_bytes().to_vec())
    );
}

// ---------------------------------------------------------------- hand-written TIFF

/// One page of a hand-written classic little-endian TIFF: one strip of `data` (already
/// compressed), grey, one sample per pixel.
struct Page {
    w: u32,
    h: u32,
    bits: u16,
    /// SampleFormat: 1 unsigned, 2 signed, 3 float.
    format: u16,
    compression: u16,
    data: Vec<u8>,
}

/// Offsets of the directory entries written, per page: `(entry offset, tag)`.
type Entries = Vec<Vec<(usize, u16)>>;

fn hand_tiff(pages: &[Page]) -> (Vec<u8>, Entries) {
    let mut b = b"II*\0\0\0\0\0".to_vec();
    let mut link = 4usize; // where the offset of the next directory goes
    let mut entries = Vec::new();
    for p in pages {
        let strip = b.len();
        b.extend_from_slice(&p.data);
        if b.len() % 2 == 1 {
            b.push(0);
        }
        let ifd = b.len();
        b[link..link + 4].copy_from_slice(&(ifd as u32).to_le_bytes());
        let tags: [(u16, u16, u32); 10] = [
            (256, 4, p.w),
            (257, 4, p.h),
            (258, 3, p.bits as u32),
            (259, 3, p.compression as u32),
            (262, 3, 1),
            (273, 4, strip as u32),
            (277, 3, 1),
            (278, 4, p.h),
            (279, 4, p.data.len() as u32),
            (339, 3, p.format as u32),
        ];
        b.extend_from_slice(&(tags.len() as u16).to_le_bytes());
        let mut offs = Vec::new();
        for (tag, ty, v) in tags {
            offs.push((b.len(), tag));
            b.extend_from_slice(&tag.to_le_bytes());
            b.extend_from_slice(&ty.to_le_bytes());
            b.extend_from_slice(&1u32.to_le_bytes());
            if ty == 3 {
                b.extend_from_slice(&(v as u16).to_le_bytes());
                b.extend_from_slice(&[0, 0]);
            } else {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        link = b.len();
        b.extend_from_slice(&[0; 4]);
        entries.push(offs);
    }
    (b, entries)
}

/// `data` as a zstd frame of raw (stored) blocks: what a zstd decoder reads without any
/// entropy coding, so the test needs no zstd encoder.
fn zstd_raw(data: &[u8]) -> Vec<u8> {
    let mut f = vec![0x28, 0xb5, 0x2f, 0xfd];
    // Frame header: single segment, 4-byte content size, no checksum, no dictionary.
    f.push(0xa0);
    f.extend_from_slice(&(data.len() as u32).to_le_bytes());
    let blocks: Vec<&[u8]> = data.chunks(1 << 17).collect();
    for (i, c) in blocks.iter().enumerate() {
        let last = (i + 1 == blocks.len()) as u32;
        let h = last | ((c.len() as u32) << 3);
        f.extend_from_slice(&h.to_le_bytes()[..3]);
        f.extend_from_slice(c);
    }
    f
}

#[test]
fn zstd_pages_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37u32, 29u32);
    let slices: Vec<Vec<u8>> = (0..4)
        .map(|z| {
            (0..w * h)
                .flat_map(|i| ((i * 7 + z * 1000) as u16).to_le_bytes())
                .collect()
        })
        .collect();
    let pages: Vec<Page> = slices
        .iter()
        .map(|s| Page {
            w,
            h,
            bits: 16,
            format: 1,
            compression: 50000,
            data: zstd_raw(s),
        })
        .collect();
    let p = dir.path().join("zstd.tif");
    std::fs::write(&p, hand_tiff(&pages).0).unwrap();
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().dims, [37, 29, 4]);
    assert_eq!(s.meta().voxel_type, VoxelType::U16);
    assert_eq!(read_all(&mut s), slices.concat());
}

#[test]
fn half_float_pages_widen_to_f32() {
    let dir = tempfile::tempdir().unwrap();
    let halves: [u16; 6] = [0x0000, 0x3c00, 0xc000, 0x7bff, 0x0001, 0x3555];
    let want: [f32; 6] = [0.0, 1.0, -2.0, 65504.0, 5.960_464_5e-8, 0.333_251_95];
    let p = dir.path().join("f16.tif");
    let page = Page {
        w: 3,
        h: 2,
        bits: 16,
        format: 3,
        compression: 1,
        data: le(&halves, |x| x.to_le_bytes().to_vec()),
    };
    std::fs::write(&p, hand_tiff(&[page]).0).unwrap();
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::F32);
    assert_eq!(read_all(&mut s), le(&want, |x| x.to_le_bytes().to_vec()));
}

#[test]
fn lzma_and_other_unread_compressions_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (code, name) in [
        (34925u16, "LZMA compression"),
        (7, "JPEG compression"),
        (50001, "WebP compression"),
        (34887, "LERC compression"),
        (4, "CCITT Group 4 fax compression"),
        (40000, "an unknown scheme compression"),
    ] {
        let p = dir.path().join(format!("c{code}.tif"));
        let page = Page {
            w: 4,
            h: 4,
            bits: 8,
            format: 1,
            compression: code,
            data: vec![0; 16],
        };
        std::fs::write(&p, hand_tiff(&[page]).0).unwrap();
        let e = one_line_error(open_tiff(&p, &InputOptions::default()), &p, name);
        assert!(e.contains(&format!("TIFF compression {code}")), "{e}");
        assert!(e.contains("zstd"), "the message names what is read: {e}");
    }
}

fn small_page() -> Page {
    Page {
        w: 4,
        h: 4,
        bits: 8,
        format: 1,
        compression: 1,
        data: (0..16).collect(),
    }
}

#[test]
fn tag_counts_beyond_the_file_are_refused_before_anything_is_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let (good, entries) = hand_tiff(&[small_page(), small_page()]);
    let p = dir.path().join("good.tif");
    std::fs::write(&p, &good).unwrap();
    assert_eq!(
        open_tiff(&p, &InputOptions::default()).unwrap().meta().dims,
        [4, 4, 2]
    );
    // StripOffsets (273) of page 2 claiming 2^31 LONG values: the decoder would reserve
    // 2^31 × 32 bytes before reading them.
    for (page, tag, count) in [
        (1usize, 273u16, 1u32 << 31),
        (0, 279, u32::MAX),
        (1, 258, 1 << 28),
    ] {
        let mut b = good.clone();
        let (at, _) = entries[page].iter().find(|e| e.1 == tag).copied().unwrap();
        b[at + 4..at + 8].copy_from_slice(&count.to_le_bytes());
        let q = dir.path().join(format!("count{page}_{tag}.tif"));
        std::fs::write(&q, &b).unwrap();
        let e = one_line_error(
            open_tiff(&q, &InputOptions::default()),
            &q,
            "beyond the end of the file",
        );
        assert!(
            e.contains(&format!(
                "page {}: tag {tag} claims {count} values",
                page + 1
            )),
            "{e}"
        );
    }
    // A directory claiming more entries than the file holds.
    let mut b = good.clone();
    let ifd = entries[0][0].0 - 2;
    b[ifd..ifd + 2].copy_from_slice(&60000u16.to_le_bytes());
    let q = dir.path().join("entries.tif");
    std::fs::write(&q, &b).unwrap();
    one_line_error(
        open_tiff(&q, &InputOptions::default()),
        &q,
        "claims 60000 entries",
    );
    // A page of 2^20 × 2^20 from 16 stored bytes: no slice buffer is sized from it.
    let mut b = good.clone();
    for tag in [256u16, 257, 278] {
        let (at, _) = entries[0].iter().find(|e| e.1 == tag).copied().unwrap();
        b[at + 8..at + 12].copy_from_slice(&(1u32 << 20).to_le_bytes());
    }
    let q = dir.path().join("huge-page.tif");
    std::fs::write(&q, &b).unwrap();
    one_line_error(
        open_tiff(&q, &InputOptions::default()),
        &q,
        "cannot be decoded from the 16 bytes",
    );
}

#[test]
fn bigtiff_counts_beyond_the_file_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.tif");
    let mut e = TiffEncoder::new_big(File::create(&p).unwrap()).unwrap();
    e.write_image::<colortype::Gray8>(4, 4, &[7u8; 16]).unwrap();
    drop(e);
    let mut b = std::fs::read(&p).unwrap();
    // The first directory's offset, its entry count, then entries of 20 bytes.
    let ifd = u64::from_le_bytes(b[8..16].try_into().unwrap()) as usize;
    let n = u64::from_le_bytes(b[ifd..ifd + 8].try_into().unwrap()) as usize;
    let mut patched = false;
    for k in 0..n {
        let at = ifd + 8 + 20 * k;
        if u16::from_le_bytes([b[at], b[at + 1]]) == 273 {
            b[at + 4..at + 12].copy_from_slice(&(1u64 << 40).to_le_bytes());
            patched = true;
        }
    }
    assert!(patched);
    std::fs::write(&p, &b).unwrap();
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "tag 273 claims 1099511627776 values",
    );
}

// ---------------------------------------------------------------- stacks: no silent gaps

fn write_slices(dir: &Path, n: usize) -> Vec<PathBuf> {
    (0..n)
        .map(|z| {
            let p = dir.join(format!("slice_{}.tif", z + 1));
            TiffEncoder::new(File::create(&p).unwrap())
                .unwrap()
                .write_image::<colortype::Gray8>(3, 2, &[z as u8; 6])
                .unwrap();
            p
        })
        .collect()
}

#[test]
fn a_stack_entry_that_is_not_a_readable_regular_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_slices(dir.path(), 5);
    assert_eq!(
        open_tiff_stack(dir.path(), &InputOptions::default())
            .unwrap()
            .meta()
            .dims,
        [3, 2, 5]
    );
    let glob = dir.path().join("slice_*.tif");
    // A dangling symbolic link in place of slice 3: named, in the directory and in a glob.
    std::fs::remove_file(&files[2]).unwrap();
    std::os::unix::fs::symlink(dir.path().join("gone.tif"), &files[2]).unwrap();
    for p in [dir.path().to_path_buf(), glob.clone()] {
        let e = one_line_error(
            open_tiff_stack(&p, &InputOptions::default()),
            &files[2],
            "dangling symbolic link",
        );
        assert!(e.contains("slice_3.tif"), "{e}");
    }
    std::fs::remove_file(&files[2]).unwrap();
    // A directory with a TIFF name.
    std::fs::create_dir(&files[2]).unwrap();
    for p in [dir.path().to_path_buf(), glob.clone()] {
        one_line_error(
            open_tiff_stack(&p, &InputOptions::default()),
            &files[2],
            "is a directory",
        );
    }
    std::fs::remove_dir(&files[2]).unwrap();
    // A FIFO: named, not opened (opening it would block).
    let made = std::process::Command::new("mkfifo")
        .arg(&files[2])
        .status()
        .is_ok_and(|s| s.success());
    if made {
        for p in [dir.path().to_path_buf(), glob.clone()] {
            one_line_error(
                open_tiff_stack(&p, &InputOptions::default()),
                &files[2],
                "FIFO",
            );
        }
        std::fs::remove_file(&files[2]).unwrap();
    } else {
        not_tested("a FIFO among the slices", "mkfifo is not available");
    }
    // A file that cannot be opened for reading (not testable as root, who reads anything).
    write_slices(dir.path(), 5);
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&files[2], std::fs::Permissions::from_mode(0o000)).unwrap();
    if File::open(&files[2]).is_err() {
        one_line_error(
            open_tiff_stack(dir.path(), &InputOptions::default()),
            &files[2],
            "",
        );
    } else {
        not_tested("an unreadable slice", "running as root, who reads any file");
    }
    std::fs::set_permissions(&files[2], std::fs::Permissions::from_mode(0o644)).unwrap();
    // Files of other names are not slices and stay ignored.
    std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
    assert_eq!(
        open_tiff_stack(dir.path(), &InputOptions::default())
            .unwrap()
            .meta()
            .dims,
        [3, 2, 5]
    );
}

#[test]
fn a_fifo_given_as_a_tiff_file_is_refused_without_opening_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("pipe.tif");
    let made = std::process::Command::new("mkfifo")
        .arg(&p)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        not_tested("a FIFO as the TIFF file", "mkfifo is not available");
        return;
    }
    one_line_error(open_tiff(&p, &InputOptions::default()), &p, "FIFO");
}

/// One tiled page, hand-written: f32 samples with the floating-point predictor (3), whose
/// decoder keeps one tile row in a buffer of `tile_w × 4` bytes.
fn tiled_page(w: u32, h: u32, tile_w: u32, tile_h: u32, data: &[u8]) -> Vec<u8> {
    let mut b = b"II*\0\0\0\0\0".to_vec();
    let tile = b.len() as u32;
    b.extend_from_slice(data);
    let ifd = b.len() as u32;
    b[4..8].copy_from_slice(&ifd.to_le_bytes());
    let tags: [(u16, u16, u32); 12] = [
        (256, 4, w),
        (257, 4, h),
        (258, 3, 32),
        (259, 3, 1),
        (262, 3, 1),
        (277, 3, 1),
        (317, 3, 3),
        (322, 4, tile_w),
        (323, 4, tile_h),
        (324, 4, tile),
        (325, 4, data.len() as u32),
        (339, 3, 3),
    ];
    b.extend_from_slice(&(tags.len() as u16).to_le_bytes());
    for (tag, ty, v) in tags {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&ty.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        if ty == 3 {
            b.extend_from_slice(&(v as u16).to_le_bytes());
            b.extend_from_slice(&[0, 0]);
        } else {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b.extend_from_slice(&[0; 4]);
    b
}

#[test]
fn tiles_far_wider_than_their_page_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // A valid 16×16 tile of a 4×4 page, zeros (the predictor of zeros is zeros).
    let p = dir.path().join("tiled.tif");
    std::fs::write(&p, tiled_page(4, 4, 16, 16, &[0u8; 16 * 16 * 4])).unwrap();
    let mut s = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().dims, [4, 4, 1]);
    assert_eq!(read_all(&mut s), vec![0u8; 64]);
    // A tile 2^31 samples wide: its row buffer alone would be 8 GiB.
    let p = dir.path().join("wide-tile.tif");
    std::fs::write(&p, tiled_page(4, 4, 1 << 31, 16, &[0u8; 1024])).unwrap();
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "tiles 2147483648 samples wide for a page of 4x4",
    );
}
