//! TIFF input: multi-page files (classic and BigTIFF, every compression the reader takes),
//! OME-TIFF spacing and channels, stacks of single-slice files in natural order, and every
//! malformed case refused with a one-line error naming the file. Inputs are written here with
//! the `tiff` crate's encoder; the voxels read must equal the voxels written, and the store
//! built from a TIFF must equal, byte for byte, the store built from the same voxels raw.

use std::fs::File;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use brickcast_formats::tiff::{open_tiff, open_tiff_stack};
use brickcast_formats::{detect, open, InputKind, InputOptions, RawOptions, VolumeSource};
use brickcast_store::{VoxelType, WriteOptions};
use brickcast_testkit::one_line_error;
use brickcast_testkit::{store_bytes, Content, RawVolume};
use tiff::encoder::colortype::{self, ColorType};
use tiff::encoder::{Compression, DeflateLevel, TiffEncoder, TiffKind, TiffValue};
use tiff::tags::Tag;

/// All slices of a source, concatenated.
fn read_all(src: &mut dyn VolumeSource) -> Vec<u8> {
    let n = src.meta().slice_bytes();
    let mut out = vec![0u8; n * src.meta().dims[2] as usize];
    for s in out.chunks_exact_mut(n) {
        src.read_slice(s).expect("slice reads");
    }
    out
}

fn page<C: ColorType, W: Write + Seek, K: TiffKind>(
    enc: &mut TiffEncoder<W, K>,
    w: u32,
    h: u32,
    data: &[C::Inner],
    desc: Option<&str>,
) where
    [C::Inner]: TiffValue,
{
    let mut img = enc.new_image::<C>(w, h).unwrap();
    if let Some(d) = desc {
        img.encoder().write_tag(Tag::ImageDescription, d).unwrap();
    }
    img.write_data(data).unwrap();
}

fn le16(b: &[u8]) -> Vec<[u8; 2]> {
    b.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// Writes slices `zs` of `vol` as pages (the first with `desc`).
fn write_pages<W: Write + Seek, K: TiffKind>(
    enc: &mut TiffEncoder<W, K>,
    vol: &RawVolume,
    zs: impl Iterator<Item = u64>,
    desc: Option<&str>,
) {
    let [w, h, _] = vol.meta.dims;
    let n = (w * h) as usize * vol.meta.voxel_type.size();
    for (i, z) in zs.enumerate() {
        let b = &vol.bytes[z as usize * n..(z as usize + 1) * n];
        let d = if i == 0 { desc } else { None };
        let (w, h) = (w as u32, h as u32);
        match vol.meta.voxel_type {
            VoxelType::U8 => page::<colortype::Gray8, _, _>(enc, w, h, b, d),
            VoxelType::U16 => {
                let v: Vec<u16> = le16(b).into_iter().map(u16::from_le_bytes).collect();
                page::<colortype::Gray16, _, _>(enc, w, h, &v, d)
            }
            VoxelType::I16 => {
                let v: Vec<i16> = le16(b).into_iter().map(i16::from_le_bytes).collect();
                page::<colortype::GrayI16, _, _>(enc, w, h, &v, d)
            }
            VoxelType::F32 => {
                let v: Vec<f32> = b
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect();
                page::<colortype::Gray32Float, _, _>(enc, w, h, &v, d)
            }
        }
    }
}

/// Writes `vol` as one multi-page TIFF (BigTIFF when `big`).
fn write_tiff(path: &Path, vol: &RawVolume, c: Compression, big: bool, desc: Option<&str>) {
    let f = File::create(path).unwrap();
    let nz = vol.meta.dims[2];
    if big {
        let mut e = TiffEncoder::new_big(f).unwrap().with_compression(c);
        write_pages(&mut e, vol, 0..nz, desc);
    } else {
        let mut e = TiffEncoder::new(f).unwrap().with_compression(c);
        write_pages(&mut e, vol, 0..nz, desc);
    }
}

/// Writes each z-slice of `vol` to its own file `dir/{name(z)}`.
fn write_stack(dir: &Path, vol: &RawVolume, name: impl Fn(u64) -> String) -> Vec<PathBuf> {
    (0..vol.meta.dims[2])
        .map(|z| {
            let p = dir.join(name(z));
            let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
            write_pages(&mut e, vol, z..z + 1, None);
            p
        })
        .collect()
}

fn opts() -> WriteOptions {
    WriteOptions {
        brick: 16,
        halo: 1,
        ..WriteOptions::default()
    }
}

/// The store from `src` equals the store from `vol`'s raw voxels (same bricks, levels, header).
fn same_store_as_raw(src: &mut dyn VolumeSource, vol: &RawVolume) {
    let a = store_bytes(Path::new("input"), src, opts());
    let b = store_bytes(Path::new("input"), &mut vol.source(), opts());
    assert!(
        a == b,
        "store from TIFF differs from the store from raw voxels"
    );
}

fn volume(ty: VoxelType, seed: u64) -> RawVolume {
    RawVolume::random([21, 13, 9], ty, Content::Shapes, seed)
}

#[test]
fn multi_page_every_type_and_compression_reads_the_voxels_written() {
    let dir = tempfile::tempdir().unwrap();
    let compressions = [
        ("none", Compression::Uncompressed),
        ("lzw", Compression::Lzw),
        ("deflate", Compression::Deflate(DeflateLevel::Balanced)),
        ("packbits", Compression::Packbits),
    ];
    for (i, ty) in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ]
    .into_iter()
    .enumerate()
    {
        let vol = volume(ty, 7 + i as u64);
        for (name, c) in compressions {
            for big in [false, true] {
                let p = dir.path().join(format!("v_{}_{name}_{big}.tif", ty.name()));
                write_tiff(&p, &vol, c, big, None);
                assert_eq!(detect(&p), Some(InputKind::Tiff));
                let mut src = open_tiff(&p, &InputOptions::default()).unwrap();
                assert_eq!(src.meta().dims, vol.meta.dims, "{}", p.display());
                assert_eq!(src.meta().voxel_type, ty);
                assert_eq!(src.meta().spacing, [1.0; 3]);
                assert!(
                    read_all(&mut src) == vol.bytes,
                    "{}: voxels differ",
                    p.display()
                );
            }
        }
        // Through open(), converted: the same store as the raw voxels.
        let p = dir.path().join(format!("v_{}_lzw_false.tif", ty.name()));
        let mut src = open(&p, &InputOptions::default()).unwrap();
        same_store_as_raw(&mut *src, &vol);
    }
}

#[test]
fn signed_bytes_widen_to_i16() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("i8.tif");
    let [w, h, nz] = [5u32, 4, 3];
    let vals: Vec<i8> = (0..w * h * nz)
        .map(|i| (i as i32 * 37 % 256 - 128) as i8)
        .collect();
    let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    for z in 0..nz as usize {
        let s = &vals[z * (w * h) as usize..(z + 1) * (w * h) as usize];
        page::<colortype::GrayI8, _, _>(&mut e, w, h, s, None);
    }
    drop(e);
    let mut src = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::I16);
    let want = RawVolume::from_slice(
        [5, 4, 3],
        &vals.iter().map(|&v| v as i16).collect::<Vec<_>>(),
    );
    assert!(read_all(&mut src) == want.bytes);
}

#[test]
fn spacing_from_ome_xml_else_from_the_option_else_one() {
    let dir = tempfile::tempdir().unwrap();
    let vol = volume(VoxelType::U16, 3).with_spacing([0.5, 0.25, 2.0]);
    let ome = |extra: &str| {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?><OME xmlns=\"http://www.openmicroscopy.org/Schemas/OME/2016-06\"><Image ID=\"Image:0\"><Pixels ID=\"Pixels:0\" DimensionOrder=\"XYZCT\" Type=\"uint16\" SizeX=\"21\" SizeY=\"13\" SizeZ=\"9\" SizeC=\"1\" SizeT=\"1\" {extra}><Channel ID=\"Channel:0:0\" SamplesPerPixel=\"1\"/><TiffData/></Pixels></Image></OME>"
        )
    };
    let p = dir.path().join("v.ome.tif");
    let d = ome("PhysicalSizeX=\"0.5\" PhysicalSizeY=\"0.25\" PhysicalSizeZ=\"2\"");
    write_tiff(&p, &vol, Compression::Lzw, false, Some(&d));
    let mut src = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(src.meta().spacing, [0.5, 0.25, 2.0]);
    same_store_as_raw(&mut src, &vol);

    // No PhysicalSizeZ: z from --spacing; x and y still from the OME-XML.
    let p = dir.path().join("noz.ome.tif");
    write_tiff(
        &p,
        &vol,
        Compression::Uncompressed,
        true,
        Some(&ome("PhysicalSizeX=\"0.5\" PhysicalSizeY=\"0.25\"")),
    );
    let o = InputOptions::from(RawOptions {
        spacing: Some([9.0, 9.0, 3.0]),
        ..RawOptions::default()
    });
    assert_eq!(open_tiff(&p, &o).unwrap().meta().spacing, [0.5, 0.25, 3.0]);

    // Plain TIFF: --spacing, or 1.
    let p = dir.path().join("plain.tif");
    write_tiff(
        &p,
        &vol,
        Compression::Uncompressed,
        false,
        Some("made by a test"),
    );
    assert_eq!(open_tiff(&p, &o).unwrap().meta().spacing, [9.0, 9.0, 3.0]);
    assert_eq!(
        open_tiff(&p, &InputOptions::default())
            .unwrap()
            .meta()
            .spacing,
        [1.0; 3]
    );

    // OME-XML that disagrees with the pages, or does not parse, is refused.
    let p = dir.path().join("wrong.ome.tif");
    write_tiff(
        &p,
        &vol,
        Compression::Uncompressed,
        false,
        Some(&ome("").replace("SizeZ=\"9\"", "SizeZ=\"8\"")),
    );
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "8 z × 1 channels × 1 time points = 8 planes, but the file holds 9 pages",
    );
    let p = dir.path().join("broken.ome.tif");
    write_tiff(
        &p,
        &vol,
        Compression::Uncompressed,
        false,
        Some("<?xml version=\"1.0\"?><OME><Image>"),
    );
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "OME-XML does not parse",
    );
}

#[test]
fn ome_channels_and_time_points_pick_their_planes() {
    let dir = tempfile::tempdir().unwrap();
    // Two channels, three z, two time points, in XYCZT order (C fastest, then Z, then T).
    let (c, z, t) = (2u64, 3u64, 2u64);
    let vols: Vec<RawVolume> = (0..c * t).map(|i| volume(VoxelType::U8, 100 + i)).collect();
    let vols: Vec<RawVolume> = vols
        .into_iter()
        .map(|v| {
            let n = (21 * 13) as usize;
            RawVolume::new(
                brickcast_store::VolumeMeta {
                    dims: [21, 13, z],
                    ..v.meta.clone()
                },
                v.bytes[..n * z as usize].to_vec(),
            )
        })
        .collect();
    // Interleave the planes into one volume of c·z·t pages.
    let n = 21 * 13;
    let mut all = Vec::new();
    for ti in 0..t {
        for zi in 0..z {
            for ci in 0..c {
                let v = &vols[(ti * c + ci) as usize];
                all.extend_from_slice(&v.bytes[(zi * n) as usize..((zi + 1) * n) as usize]);
            }
        }
    }
    let pages = RawVolume::new(
        brickcast_store::VolumeMeta {
            dims: [21, 13, c * z * t],
            ..vols[0].meta.clone()
        },
        all,
    );
    let d = "<?xml version=\"1.0\"?><OME xmlns=\"http://www.openmicroscopy.org/Schemas/OME/2016-06\"><Image ID=\"Image:0\"><Pixels ID=\"Pixels:0\" DimensionOrder=\"XYCZT\" Type=\"uint8\" SizeX=\"21\" SizeY=\"13\" SizeZ=\"3\" SizeC=\"2\" SizeT=\"2\"/></Image></OME>";
    let p = dir.path().join("ct.ome.tif");
    write_tiff(
        &p,
        &pages,
        Compression::Deflate(DeflateLevel::Fast),
        false,
        Some(d),
    );
    for ti in 0..t {
        for ci in 0..c {
            let o = InputOptions {
                channel: Some(ci),
                time: Some(ti),
                ..InputOptions::default()
            };
            let mut src = open_tiff(&p, &o).unwrap();
            assert_eq!(src.meta().dims, [21, 13, 3]);
            assert!(
                read_all(&mut src) == vols[(ti * c + ci) as usize].bytes,
                "channel {ci} time {ti}"
            );
        }
    }
    let o = InputOptions {
        channel: Some(2),
        ..InputOptions::default()
    };
    one_line_error(
        open_tiff(&p, &o),
        &p,
        "--channel 2: the image has 2 channel(s)",
    );
    // --channel on a plain TIFF is refused rather than ignored.
    let q = dir.path().join("plain.tif");
    write_tiff(&q, &pages, Compression::Uncompressed, false, None);
    one_line_error(open_tiff(&q, &o), &q, "need an OME-TIFF");
}

#[test]
fn stacks_read_in_natural_order_from_a_directory_or_a_glob() {
    let dir = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([17, 11, 12], VoxelType::I16, Content::Shapes, 5);
    // slice_1 … slice_12: byte order would put slice_10 before slice_2.
    write_stack(dir.path(), &vol, |z| format!("slice_{}.tif", z + 1));
    std::fs::write(dir.path().join("notes.txt"), "not a slice").unwrap();
    assert_eq!(detect(dir.path()), Some(InputKind::TiffStack));
    let mut src = open_tiff_stack(dir.path(), &InputOptions::default()).unwrap();
    let names: Vec<String> = src
        .files()
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names[..3], ["slice_1.tif", "slice_2.tif", "slice_3.tif"]);
    assert_eq!(names[11], "slice_12.tif");
    assert_eq!(src.meta().dims, [17, 11, 12]);
    assert!(read_all(&mut src) == vol.bytes);

    // A glob through open(), with --spacing: the same store as raw.
    let pattern = dir.path().join("slice_*.tif");
    assert_eq!(detect(&pattern), Some(InputKind::TiffStack));
    let o = InputOptions::from(RawOptions {
        spacing: Some([0.5, 0.5, 1.5]),
        ..RawOptions::default()
    });
    let mut src = open(&pattern, &o).unwrap();
    same_store_as_raw(&mut *src, &vol.clone().with_spacing([0.5, 0.5, 1.5]));

    // A glob that matches a subset.
    let mut src =
        open_tiff_stack(&dir.path().join("slice_1?.tif"), &InputOptions::default()).unwrap();
    assert_eq!(src.meta().dims[2], 3);
    let n = src.meta().slice_bytes();
    assert!(read_all(&mut src) == vol.bytes[9 * n..]);
}

#[test]
fn stack_slices_of_another_size_or_type_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let vol = volume(VoxelType::U16, 9);
    write_stack(dir.path(), &vol, |z| format!("s{z:02}.tif"));
    // s05 becomes 21x12.
    let small = RawVolume::random([21, 12, 1], VoxelType::U16, Content::Shapes, 1);
    let bad = write_stack(dir.path(), &small, |_| "s05.tif".into()).remove(0);
    one_line_error(
        open_tiff_stack(dir.path(), &InputOptions::default()),
        &bad,
        "slice is 21x12 u16 but",
    );
    // ... or of another type.
    let other = RawVolume::random([21, 13, 1], VoxelType::U8, Content::Shapes, 1);
    write_stack(dir.path(), &other, |_| "s05.tif".into());
    let m = one_line_error(
        open_tiff_stack(dir.path(), &InputOptions::default()),
        &bad,
        "slice is 21x13 u8 but",
    );
    assert!(m.contains("s00.tif is 21x13 u16"), "{m}");
    // ... or a multi-page file.
    write_tiff(&bad, &vol, Compression::Uncompressed, false, None);
    one_line_error(
        open_tiff_stack(dir.path(), &InputOptions::default()),
        &bad,
        "more than one page",
    );
    // ... or not a TIFF at all.
    std::fs::write(&bad, b"this is not a tiff file at all").unwrap();
    one_line_error(
        open_tiff_stack(dir.path(), &InputOptions::default()),
        &bad,
        "not a valid TIFF",
    );
}

#[test]
fn empty_stacks_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nothing_*.tif");
    one_line_error(
        open_tiff_stack(&p, &InputOptions::default()),
        &p,
        "matches no files",
    );
    one_line_error(
        open_tiff_stack(dir.path(), &InputOptions::default()),
        dir.path(),
        "no .tif or .tiff files",
    );
    let p = dir.path().join("bad[glob");
    one_line_error(
        open_tiff_stack(&p, &InputOptions::default()),
        &p,
        "not a valid glob pattern",
    );
}

#[test]
fn pages_of_another_size_or_type_are_refused_naming_the_page() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mixed.tif");
    let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    page::<colortype::Gray16, _, _>(&mut e, 4, 4, &[1u16; 16], None);
    page::<colortype::Gray16, _, _>(&mut e, 4, 4, &[2u16; 16], None);
    page::<colortype::Gray16, _, _>(&mut e, 4, 3, &[3u16; 12], None);
    drop(e);
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "page 3 is 4x3 u16 but page 1 is 4x4 u16",
    );

    let p = dir.path().join("mixedtype.tif");
    let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    page::<colortype::Gray16, _, _>(&mut e, 4, 4, &[1u16; 16], None);
    page::<colortype::Gray32Float, _, _>(&mut e, 4, 4, &[2f32; 16], None);
    drop(e);
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "page 2 is 4x4 f32 but page 1 is 4x4 u16",
    );
}

#[test]
fn unsupported_pixels_are_refused_naming_what() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rgb.tif");
    TiffEncoder::new(File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::RGB8>(2, 2, &[0u8; 12])
        .unwrap();
    one_line_error(
        open_tiff(&p, &InputOptions::default()),
        &p,
        "RGB(8) pixels: brickcast reads one grey channel",
    );
    // u32, f64 and the other wide types are read (tests/tiff_types.rs).
}

#[test]
fn truncated_and_foreign_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let vol = volume(VoxelType::U16, 11);
    let p = dir.path().join("full.tif");
    write_tiff(&p, &vol, Compression::Uncompressed, false, None);
    let bytes = std::fs::read(&p).unwrap();
    // The encoder writes each page's data before its directory: cutting the file in the
    // middle loses the last directories (refused at open) ...
    let cut = dir.path().join("cut.tif");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let r = open_tiff(&cut, &InputOptions::default()).and_then(|mut s| {
        let mut buf = vec![0; s.meta().slice_bytes()];
        for _ in 0..s.meta().dims[2] {
            s.read_slice(&mut buf)?;
        }
        Ok(())
    });
    one_line_error(r, &cut, "");
    // ... as is a header alone, and a file that is no TIFF.
    let head = dir.path().join("head.tif");
    std::fs::write(&head, &bytes[..6]).unwrap();
    one_line_error(
        open_tiff(&head, &InputOptions::default()),
        &head,
        "truncated",
    );
    let junk = dir.path().join("junk.tif");
    std::fs::write(&junk, vec![7u8; 100]).unwrap();
    one_line_error(
        open_tiff(&junk, &InputOptions::default()),
        &junk,
        "not a valid TIFF",
    );
    let missing = dir.path().join("missing.tif");
    one_line_error(open_tiff(&missing, &InputOptions::default()), &missing, "");
}

#[test]
fn imagej_hyperstacks_give_spacing_and_channels() {
    use tiff::encoder::Rational;
    use tiff::tags::ResolutionUnit;
    let dir = tempfile::tempdir().unwrap();
    // Two channels × three slices, channel fastest, as ImageJ writes them.
    let chans = [volume(VoxelType::U16, 40), volume(VoxelType::U16, 41)];
    let (w, h) = (21u32, 13u32);
    let n = (w * h) as usize;
    let p = dir.path().join("hyper.tif");
    let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    for z in 0..3 {
        for (c, v) in chans.iter().enumerate() {
            let px: Vec<u16> = (0..n).map(|i| v.value(z * n + i) as u16).collect();
            let mut img = e.new_image::<colortype::Gray16>(w, h).unwrap();
            if z == 0 && c == 0 {
                img.encoder()
                    .write_tag(
                        Tag::ImageDescription,
                        "ImageJ=1.53t\nimages=6\nchannels=2\nslices=3\nhyperstack=true\nunit=micron\nspacing=2.5\n",
                    )
                    .unwrap();
            }
            img.resolution(ResolutionUnit::None, Rational { n: 4, d: 1 });
            img.write_data(&px).unwrap();
        }
    }
    drop(e);
    for (c, v) in chans.iter().enumerate() {
        let o = InputOptions {
            channel: Some(c as u64),
            ..InputOptions::default()
        };
        let mut src = open_tiff(&p, &o).unwrap();
        assert_eq!(src.meta().dims, [21, 13, 3]);
        assert_eq!(src.meta().spacing, [0.25, 0.25, 2.5]);
        assert!(read_all(&mut src) == v.bytes[..3 * n * 2], "channel {c}");
    }
}

#[test]
fn reduced_resolution_pages_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let vol = volume(VoxelType::U8, 50);
    let p = dir.path().join("thumb.tif");
    let mut e = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    let n = 21 * 13;
    for z in 0..9 {
        e.write_image::<colortype::Gray8>(21, 13, &vol.bytes[z * n..(z + 1) * n])
            .unwrap();
        if z == 4 {
            // A thumbnail in the middle of the chain, of another size and type.
            let mut img = e.new_image::<colortype::RGB8>(3, 2).unwrap();
            img.encoder().write_tag(Tag::NewSubfileType, 1u32).unwrap();
            img.write_data(&[0u8; 18]).unwrap();
        }
    }
    drop(e);
    let mut src = open_tiff(&p, &InputOptions::default()).unwrap();
    assert_eq!(src.meta().dims, [21, 13, 9]);
    assert!(read_all(&mut src) == vol.bytes);
}
