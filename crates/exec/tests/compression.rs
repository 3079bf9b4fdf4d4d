//! Compressed stores render bit-identically to the uncompressed store in every mode, at every
//! level and under memory budgets, and budgets count decoded bytes (a compressed brick takes
//! its full size in memory).

use std::time::Instant;

use brickcast_exec::{
    minimum_budget, render, FrameRequest, LevelChoice, Mode, RenderOptions, SessionOptions,
};
use brickcast_render::{Camera, Projection};
use brickcast_store::{Compression, Levels, MemStorage, Store, VoxelType, WriteOptions};
use brickcast_testkit::{memory_store, Content, RawVolume};

fn store(vol: &RawVolume, c: Compression) -> Store<MemStorage> {
    memory_store(
        "c.bcs".as_ref(),
        &mut vol.source(),
        WriteOptions {
            brick: 8,
            halo: 2,
            levels: Levels::Auto,
            compression: c,
        },
    )
}

fn options(mode: Mode, memory: Option<u64>, level: LevelChoice) -> RenderOptions {
    RenderOptions {
        frame: FrameRequest {
            camera: Camera {
                projection: Projection::Orthographic,
                view: [0.5, 0.3, 1.0],
                width: 36,
                height: 30,
                ..Camera::default()
            },
            mode,
            level,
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
fn every_codec_renders_like_the_uncompressed_store() {
    for (ty, content, seed) in [
        (VoxelType::U8, Content::HalfSpace, 1),
        (VoxelType::I16, Content::Shapes, 2),
        (VoxelType::F32, Content::Blocks, 3),
    ] {
        let vol = RawVolume::random([34, 29, 23], ty, content, seed);
        let plain = store(&vol, Compression::None);
        let min = minimum_budget(&plain);
        for c in [Compression::Lz4, Compression::Zstd(1), Compression::Zstd(9)] {
            let packed = store(&vol, c);
            assert!(packed.file_header().data_bytes < plain.file_header().data_bytes);
            // The budget floor is the largest decoded brick, whatever its stored length.
            assert_eq!(minimum_budget(&packed), min, "{ty} {c}");
            for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
                for level in [LevelChoice::Fixed(0), LevelChoice::Fixed(1)] {
                    for memory in [None, Some(min * 3)] {
                        let o = options(mode, memory, level);
                        let (want, _) = render(&plain, &o, Instant::now()).unwrap();
                        let (got, stats) = render(&packed, &o, Instant::now()).unwrap();
                        let what = format!("{ty} {c} {mode:?} {level:?} {memory:?}");
                        assert!(got.data == want.data, "{what}");
                        if let (Some(m), Mode::Data | Mode::Program) = (memory, mode) {
                            assert!(stats.peak_brick_bytes <= m, "{what}: {stats:?}");
                        }
                    }
                }
            }
        }
    }
}
