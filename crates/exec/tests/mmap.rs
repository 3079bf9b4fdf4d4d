//! A store file opened with mapping permitted (`IoOptions::mmap`) renders bit for bit like the
//! same file read with `pread`, in every mode, with and without a memory budget — also when a
//! compressed brick shifts the bricks after it off their voxel alignment; emulated devices
//! are never mapped.

use std::time::Instant;

use brickcast_exec::{
    minimum_budget, open_store, render, FrameRequest, IoOptions, Mode, RenderOptions,
    SessionOptions,
};
use brickcast_render::{Camera, Projection};
use brickcast_store::{Compression, Levels, MmapChoice, VoxelType, WriteOptions, CODEC_NONE};
use brickcast_testkit::{Content, RawVolume};

fn auto() -> MmapChoice {
    // SAFETY: the stores of this test are temporary files that nothing changes while open.
    unsafe { MmapChoice::auto() }
}

fn options(mode: Mode, memory: Option<u64>) -> RenderOptions {
    RenderOptions {
        frame: FrameRequest {
            camera: Camera {
                projection: Projection::Orthographic,
                view: [0.5, 0.3, 1.0],
                width: 40,
                height: 32,
                ..Camera::default()
            },
            mode,
            ..FrameRequest::default()
        },
        session: SessionOptions {
            threads: 2,
            readers: 3,
            memory,
            ..SessionOptions::default()
        },
    }
}

#[test]
fn a_mapped_store_renders_like_a_read_one() {
    let d = tempfile::tempdir().unwrap();
    for (ty, content, c, seed) in [
        (VoxelType::U8, Content::Shapes, Compression::None, 1),
        (VoxelType::U16, Content::HalfSpace, Compression::None, 2),
        (VoxelType::I16, Content::Shapes, Compression::Lz4, 3),
        (VoxelType::F32, Content::Blocks, Compression::Zstd(1), 4),
    ] {
        let vol = RawVolume::random([34, 29, 23], ty, content, seed);
        let path = d.path().join(format!("{ty}-{c}.bcs"));
        let o = WriteOptions {
            brick: 8,
            halo: 2,
            levels: Levels::Auto,
            compression: c,
        };
        let bytes = brickcast_testkit::store_bytes(&path, &mut vol.source(), o);
        std::fs::write(&path, bytes).unwrap();
        let (read, _) = open_store(&path, &IoOptions::default()).unwrap();
        let mapped_io = IoOptions {
            mmap: auto(),
            ..IoOptions::default()
        };
        let (mapped, _) = open_store(&path, &mapped_io).unwrap();
        assert!(!read.is_mapped());
        assert!(mapped.is_mapped(), "{ty} {c}");
        if c == Compression::None {
            // Uncompressed and aligned: every brick is a view of the mapping.
            let n = mapped.grid().brick_count();
            assert!((0..n).all(|i| mapped.read_brick(i).unwrap().data().is_mapped()));
        } else {
            // Some uncompressed bricks lie off their voxel alignment (the copy path), or the
            // store is all compressed: either way not every brick is a view.
            let size = ty.size() as u64;
            let odd = mapped
                .index()
                .iter()
                .any(|e| e.codec() != CODEC_NONE || e.offset % size != 0);
            assert!(odd, "{ty} {c}");
        }
        let min = minimum_budget(&read);
        for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
            for memory in [None, Some(min * 3)] {
                let o = options(mode, memory);
                let (want, ws) = render(&read, &o, Instant::now()).unwrap();
                let (got, gs) = render(&mapped, &o, Instant::now()).unwrap();
                let what = format!("{ty} {c} {mode:?} {memory:?}");
                assert!(got.data == want.data, "{what}");
                // Budgets count decoded bytes, mapped or not.
                if let (Some(m), Mode::Data | Mode::Program) = (memory, mode) {
                    assert!(gs.peak_brick_bytes <= m, "{what}: {gs:?}");
                }
                assert_eq!(gs.bytes_read, ws.bytes_read, "{what}");
            }
        }
    }
}

#[test]
fn emulated_and_direct_devices_are_never_mapped() {
    let d = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([20, 18, 16], VoxelType::U16, Content::Shapes, 5);
    let path = d.path().join("s.bcs");
    let bytes = brickcast_testkit::store_bytes(&path, &mut vol.source(), WriteOptions::default());
    std::fs::write(&path, bytes).unwrap();
    for io in [
        IoOptions {
            throttle: Some(1 << 40),
            ..IoOptions::default()
        },
        IoOptions {
            latency: Some(std::time::Duration::from_micros(1)),
            ..IoOptions::default()
        },
    ] {
        let io = IoOptions { mmap: auto(), ..io };
        let (s, _) = open_store(&path, &io).unwrap();
        assert!(!s.is_mapped(), "{io:?}");
    }
    // Direct I/O may be unsupported by the temporary directory's file system: only where it
    // opens.
    let io = IoOptions {
        direct: true,
        mmap: auto(),
        ..IoOptions::default()
    };
    if let Ok((s, _)) = open_store(&path, &io) {
        assert!(!s.is_mapped());
    }
}
