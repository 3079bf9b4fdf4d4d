//! Distributed frames in one process (`render_local`: the ranks' regions, partials and binary
//! swap, without MPI) against the one-process frame: for every rank count from 1 to 8, every
//! 8-bit value within ±1 (docs/rendering.md § Distributed rendering), orthographic and
//! perspective, skipping on and off, the compositings that split by region, colour,
//! shading, background, crop, a coarser level and every execution mode.

use std::path::{Path, PathBuf};

use brickcast_exec::CancelToken;
use brickcast_mpi::{open, render_local, Job, MpiError};
use brickcast_request::{CompositingSpec, FrameSpec, SessionSpec, TransferSpec};
use brickcast_store::{MmapChoice, WriteOptions};
use brickcast_testkit::{store_bytes, Content, RawVolume};

/// A store file of `content` with anisotropic voxels, bricks of 8 and a halo of 2.
fn store(dir: &tempfile::TempDir, content: Content, seed: u64) -> PathBuf {
    let vol = RawVolume::random([37, 29, 44], brickcast_store::VoxelType::U8, content, seed)
        .with_spacing([1.0, 1.25, 0.8]);
    let opts = WriteOptions {
        brick: 8,
        halo: 2,
        ..WriteOptions::default()
    };
    let path = dir.path().join(format!("v{seed}.bcs"));
    std::fs::write(&path, store_bytes(&path, &mut vol.source(), opts)).unwrap();
    path
}

fn job(input: &Path, frame: FrameSpec) -> Job {
    Job {
        input: input.to_path_buf(),
        frame,
        session: SessionSpec {
            threads: 2,
            ..SessionSpec::default()
        },
        brick: 8,
        more_inputs: Vec::new(),
        image: Default::default(),
    }
}

/// The largest difference between the 8-bit images of `frame` in one process and over `n`
/// ranks, for n = 1..=8; also checks the summed bytes read against one process's.
fn check(name: &str, input: &Path, frame: FrameSpec) {
    let job = job(input, frame);
    let opener = || open(&job, MmapChoice::never());
    let o = opener().unwrap();
    let (want, one) = o.renderer.render(&o.frame, &CancelToken::new()).unwrap();
    let want8 = want.to_8bit();
    for n in 1..=8 {
        let (got, summary) = render_local(opener, n).unwrap();
        assert_eq!(
            (got.width, got.height, got.channels),
            (want.width, want.height, want.channels),
            "{name}, {n} ranks"
        );
        let got8 = got.to_8bit();
        let worst = got8
            .iter()
            .zip(&want8)
            .map(|(a, b)| (*a as i32 - *b as i32).abs())
            .max()
            .unwrap_or(0);
        assert!(worst <= 1, "{name}, {n} ranks: a value differs by {worst}");
        assert_eq!(summary.per_rank.len(), n);
        // Every sample is taken by one rank: the totals are one process's (occlusion, which
        // does not cross regions, only adds samples behind opaque matter).
        assert!(
            summary.samples >= one.samples,
            "{name}, {n} ranks: {} samples, one process {}",
            summary.samples,
            one.samples
        );
        // Without occlusion every rank reads only bricks its samples are based in, which one
        // process reads too.
        let occludes = matches!(
            job.frame.compositing,
            CompositingSpec::Ea | CompositingSpec::Iso
        ) && job.frame.skip_occluded;
        // MIP and minip rays stop where their value can no longer change, so whether the
        // prefetcher read a brick before its rays stopped depends on timing, in one process
        // as over ranks: bounded by the bricks the frame does not skip.
        let stops = matches!(
            job.frame.compositing,
            CompositingSpec::Mip | CompositingSpec::Minip
        );
        let work: u64 = summary.per_rank.iter().map(|r| r.work_bytes).sum();
        assert!(
            !stops || summary.bytes_read <= work,
            "{name}, {n} ranks: {} bytes read, {work} not skipped",
            summary.bytes_read
        );
        // Attenuated MIP's second pass (average) reads the region's transparent bricks too.
        let twice = job.frame.compositing == CompositingSpec::AttenuatedMip;
        assert!(
            occludes || stops || twice || summary.bytes_read <= one.bytes_read,
            "{name}, {n} ranks: {} bytes read, one process {}",
            summary.bytes_read,
            one.bytes_read
        );
        eprintln!(
            "{name}: {n} ranks: worst {worst}, bytes read {} (one process {}), samples {} ({})",
            summary.bytes_read, one.bytes_read, summary.samples, one.samples
        );
    }
}

fn frame() -> FrameSpec {
    FrameSpec {
        size: [40, 36],
        view: [1.0, 0.35, -0.6],
        ..FrameSpec::default()
    }
}

#[test]
fn emission_absorption_orthographic_and_perspective() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::Shapes, 7);
    check("ea ortho", &s, frame());
    check(
        "ea perspective",
        &s,
        FrameSpec {
            perspective: Some(40.0),
            view: [-0.3, -1.0, 0.5],
            ..frame()
        },
    );
    // A camera inside the volume: regions behind the eye and all around it.
    check(
        "ea perspective inside",
        &s,
        FrameSpec {
            perspective: Some(60.0),
            zoom: 4.0,
            ..frame()
        },
    );
    check(
        "ea no skipping",
        &s,
        FrameSpec {
            skip_empty: false,
            skip_occluded: false,
            ..frame()
        },
    );
}

#[test]
fn colour_shading_background_crop_and_levels() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::HalfSpace, 11);
    check(
        "viridis",
        &s,
        FrameSpec {
            tf: TransferSpec::Name("viridis".into()),
            ..frame()
        },
    );
    check(
        "shaded over a background",
        &s,
        FrameSpec {
            shading: true,
            background: Some([0.2, 0.3, 0.9]),
            perspective: Some(30.0),
            ..frame()
        },
    );
    check(
        "grey background, crop",
        &s,
        FrameSpec {
            background: Some([0.5, 0.5, 0.5]),
            crop: Some([3.0, 30.5, -2.0, 20.0, 5.0, 40.0]),
            ..frame()
        },
    );
    check(
        "level 1",
        &s,
        FrameSpec {
            level: Some(1),
            ..frame()
        },
    );
}

#[test]
fn mip_and_additive() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::Blocks, 3);
    check(
        "mip",
        &s,
        FrameSpec {
            compositing: CompositingSpec::Mip,
            ..frame()
        },
    );
    check(
        "additive colour perspective",
        &s,
        FrameSpec {
            compositing: CompositingSpec::Additive,
            tf: TransferSpec::Name("hot".into()),
            perspective: Some(50.0),
            ..frame()
        },
    );
}

#[test]
fn every_execution_mode() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::Sparse, 5);
    for mode in [
        brickcast_exec::Mode::Conventional,
        brickcast_exec::Mode::Data,
        brickcast_exec::Mode::Program,
    ] {
        check(&format!("{mode:?}"), &s, FrameSpec { mode, ..frame() });
    }
}

#[test]
fn minip_average_and_attenuated_mip_from_counted_samples() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::Shapes, 13);
    for (name, c) in [
        ("minip", CompositingSpec::Minip),
        ("average", CompositingSpec::Average),
        ("attenuated-mip", CompositingSpec::AttenuatedMip),
    ] {
        check(
            &format!("{name} ortho"),
            &s,
            FrameSpec {
                compositing: c,
                ..frame()
            },
        );
        check(
            &format!("{name} perspective inside, crop"),
            &s,
            FrameSpec {
                compositing: c,
                perspective: Some(60.0),
                zoom: 3.0,
                crop: Some([2.0, 33.5, 1.0, 27.0, 0.0, 41.0]),
                ..frame()
            },
        );
    }
}

#[test]
fn projections_that_do_not_split_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut f32_volume = RawVolume::random(
        [20, 18, 16],
        brickcast_store::VoxelType::F32,
        Content::Shapes,
        2,
    );
    f32_volume = f32_volume.with_spacing([1.0, 1.0, 1.0]);
    let float = dir.path().join("f.bcs");
    let opts = WriteOptions {
        brick: 8,
        ..WriteOptions::default()
    };
    std::fs::write(&float, store_bytes(&float, &mut f32_volume.source(), opts)).unwrap();
    for (input, c, want) in [
        (&float, CompositingSpec::AttenuatedMip, "float"),
        (&float, CompositingSpec::Average, "float"),
    ] {
        let j = job(
            input,
            FrameSpec {
                compositing: c,
                ..frame()
            },
        );
        match render_local(|| open(&j, MmapChoice::never()), 2) {
            Err(MpiError::Unsupported(m)) => assert!(m.contains(want), "{m}"),
            other => panic!("{c:?}: {:?}", other.map(|_| ())),
        }
    }
}

/// The isosurface over ranks: every rank also takes the samples next to its region (its box
/// reaches past its inner faces), so a hit's crossing uses the sample before it as in one
/// process; every value within ±1, orthographic and perspective, with a crop.
#[test]
fn isosurface_within_one_level() {
    let dir = tempfile::tempdir().unwrap();
    let s = store(&dir, Content::Shapes, 9);
    let iso = FrameSpec {
        compositing: CompositingSpec::Iso,
        ..frame()
    };
    check("iso ortho", &s, iso.clone());
    check(
        "iso perspective, crop, half steps",
        &s,
        FrameSpec {
            perspective: Some(50.0),
            step: 0.5,
            crop: Some([2.0, 33.5, 1.0, 27.0, 0.0, 41.0]),
            ..iso.clone()
        },
    );
    check(
        "iso coloured, steps of 1.7",
        &s,
        FrameSpec {
            tf: TransferSpec::Name("viridis".into()),
            step: 1.7,
            view: [-0.2, 1.0, 0.45],
            ..iso
        },
    );
}

/// A store of two channels (the same shape, different contents), bricks of 8.
fn two_channel_store(dir: &tempfile::TempDir) -> PathBuf {
    let a = RawVolume::random(
        [33, 27, 30],
        brickcast_store::VoxelType::U8,
        Content::Shapes,
        21,
    )
    .with_spacing([1.0, 1.1, 0.9]);
    let b = RawVolume::random(
        [33, 27, 30],
        brickcast_store::VoxelType::U8,
        Content::Blocks,
        22,
    )
    .with_spacing([1.0, 1.1, 0.9]);
    let (mut sa, mut sb) = (a.source(), b.source());
    let mut sources: [&mut dyn brickcast_store::VolumeSource; 2] = [&mut sa, &mut sb];
    let path = dir.path().join("two.bcs");
    let opts = WriteOptions {
        brick: 8,
        ..WriteOptions::default()
    };
    brickcast_store::write_store_file_channels(
        &path,
        &mut sources,
        opts,
        &mut |_, _| {},
        &std::sync::atomic::AtomicBool::new(false),
    )
    .unwrap();
    path
}

#[test]
fn several_channels_composite_as_colour() {
    let dir = tempfile::tempdir().unwrap();
    let s = two_channel_store(&dir);
    check("two channels", &s, frame());
    check(
        "two channels perspective over a background",
        &s,
        FrameSpec {
            perspective: Some(45.0),
            background: Some([0.1, 0.1, 0.2]),
            ..frame()
        },
    );
    let j = job(
        &s,
        FrameSpec {
            compositing: CompositingSpec::Mip,
            ..frame()
        },
    );
    match render_local(|| open(&j, MmapChoice::never()), 2) {
        Err(MpiError::Unsupported(m)) => assert!(m.contains("several channels"), "{m}"),
        other => panic!("{:?}", other.map(|_| ())),
    }
}
