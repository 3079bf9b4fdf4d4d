//! Several channels in one image (`docs/rendering.md` § Channels): 2- and 3-channel phantoms
//! against the float64 reference of `common/channels.rs`; images bit-identical across
//! execution modes, budgets and thread counts; a one-channel store through a channel list
//! equal to today's image; a channel turned off equal to the store written without it; MIP and
//! minimum intensity projections of several channels against their reference.

mod common;

use brickcast_exec::{minimum_budget, ChannelTransfer, Mode, RenderOptions};
use brickcast_render::{
    channel_transfer, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{MemStorage, Store, VoxelType, WriteOptions};
use common::cases::camera;
use common::channels::{
    channel_store, render_reference_channel_projection, render_reference_channels, RefChannel,
    RefProjection,
};
use common::reference::{compare, render_store, Scene, Volume};

const DIMS: [usize; 3] = [44, 38, 34];
const SPACING: [f64; 3] = [1.0, 1.0, 1.25];

/// Channel `c` of a microscopy-like phantom: a few blurred blobs per channel, at different
/// places (overlapping between channels), over a dim background with a little texture.
fn phantom(c: usize) -> Volume {
    Volume::from_fn(DIMS, VoxelType::U16, SPACING, |p| phantom_value(c, p))
}

/// [`phantom`] upside down (bright background, dark blobs): what a minimum projection shows.
fn dark_phantom(c: usize) -> Volume {
    Volume::from_fn(DIMS, VoxelType::U16, SPACING, |p| {
        1100.0 - phantom_value(c, p)
    })
}

fn phantom_value(c: usize, [i, j, k]: [usize; 3]) -> f64 {
    let blobs: [&[([f64; 3], f64, f64)]; 3] = [
        &[
            ([14.0, 16.0, 15.0], 7.0, 900.0),
            ([30.0, 24.0, 20.0], 5.0, 600.0),
        ],
        &[
            ([22.0, 18.0, 17.0], 8.0, 700.0),
            ([10.0, 28.0, 22.0], 4.0, 950.0),
        ],
        &[
            ([28.0, 12.0, 12.0], 6.0, 800.0),
            ([18.0, 22.0, 26.0], 6.5, 500.0),
        ],
    ];
    let p = [i as f64, j as f64, k as f64];
    let mut v = 40.0 + ((i * 7 + j * 3 + k * 5 + c * 11) % 13) as f64;
    for &(centre, r, peak) in blobs[c % 3] {
        let d2: f64 = (0..3).map(|a| (p[a] - centre[a]).powi(2)).sum();
        v += peak * (-d2 / (r * r)).exp();
    }
    v
}

fn opts() -> WriteOptions {
    WriteOptions {
        brick: 8,
        halo: 1,
        ..WriteOptions::default()
    }
}

const COLOURS: [&str; 3] = ["green", "magenta", "cyan"];
const RANGES: [[f64; 2]; 3] = [[100.0, 900.0], [80.0, 1000.0], [60.0, 700.0]];

fn list(shown: &[usize]) -> Vec<ChannelTransfer> {
    shown
        .iter()
        .map(|&c| ChannelTransfer {
            channel: c as u32,
            transfer: channel_transfer(COLOURS[c]).unwrap(),
            range: Some(ValueRange {
                lo: RANGES[c][0],
                hi: RANGES[c][1],
            }),
            on: true,
        })
        .collect()
}

/// The reference's view of the channels `shown` of `vols`: each in its colour over its range.
fn ref_channels<'a>(
    vols: &'a [Volume],
    shown: &[usize],
    ranges: &[[f64; 2]],
) -> Vec<RefChannel<'a>> {
    shown
        .iter()
        .map(|&c| RefChannel {
            volume: &vols[c],
            tf: channel_transfer(COLOURS[c]).unwrap(),
            range: ValueRange {
                lo: ranges[c][0],
                hi: ranges[c][1],
            },
        })
        .collect()
}

fn frame_opts(camera: &Camera, channels: Option<Vec<ChannelTransfer>>) -> RenderOptions {
    let mut o = RenderOptions::default();
    o.frame.camera = camera.clone();
    o.frame.channels = channels;
    o
}

fn render(store: &Store<MemStorage>, o: &RenderOptions) -> Image {
    render_store(store, o)
}

#[test]
fn two_and_three_channels_match_the_float64_reference() {
    let vols: Vec<Volume> = (0..3).map(phantom).collect();
    let mut failures = Vec::new();
    for n in [2usize, 3] {
        let refs: Vec<&Volume> = vols[..n].iter().collect();
        let store = channel_store(&refs, opts());
        assert_eq!(store.channels(), n as u32);
        let shown: Vec<usize> = (0..n).collect();
        for (vi, view) in [[0.0, 0.0, 1.0], [1.0, 0.7, 0.4], [-0.3, 1.0, -0.8]]
            .into_iter()
            .enumerate()
        {
            for projection in [
                Projection::Orthographic,
                Projection::Perspective { fov_degrees: 40.0 },
            ] {
                let cam = Camera {
                    projection,
                    step: 0.7,
                    ..camera(view, 96)
                };
                let scene = Scene::new(&vols[0], cam.clone());
                let chans = ref_channels(&vols, &shown, &RANGES);
                let reference = render_reference_channels(&chans, &scene);
                assert!(reference.data.iter().any(|&v| v > 0.05), "black reference");
                let image = render(&store, &frame_opts(&cam, Some(list(&shown))));
                let cmp = compare(&image, &reference);
                let label = format!("{n} channels, view {vi}, {projection:?}");
                eprintln!("{}", cmp.line(&label));
                failures.extend(cmp.check_contract(&label, 96 * 96).err());
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn images_are_bit_identical_across_modes_budgets_and_threads() {
    let cam = camera([1.0, 0.6, 0.3], 80);
    for compositing in [
        Compositing::EmissionAbsorption,
        Compositing::Mip,
        Compositing::MinIp,
    ] {
        let vols: Vec<Volume> = match compositing {
            Compositing::MinIp => (0..3).map(dark_phantom).collect(),
            _ => (0..3).map(phantom).collect(),
        };
        let store = channel_store(&vols.iter().collect::<Vec<_>>(), opts());
        let mut chans = list(&[0, 1, 2]);
        if compositing == Compositing::MinIp {
            chans.iter_mut().for_each(|c| c.range = None);
        }
        let mut base = frame_opts(&cam, Some(chans));
        base.frame.compositing = compositing;
        base.frame.mode = Mode::Conventional;
        base.session.threads = 1;
        let want = render(&store, &base);
        assert!(
            want.data.iter().any(|&v| v > 0.05),
            "{compositing:?}: black"
        );
        let min = minimum_budget(&store);
        for mode in [Mode::Conventional, Mode::Data, Mode::Program] {
            for memory in [None, Some(min * 6), Some(min * 40)] {
                for threads in [1, 2, 3] {
                    let mut o = base.clone();
                    o.frame.mode = mode;
                    o.session.memory = memory;
                    o.session.threads = threads;
                    let got = render(&store, &o);
                    assert!(
                        got.data == want.data,
                        "{compositing:?}: {mode:?}, memory {memory:?}, {threads} threads differ"
                    );
                }
            }
        }
        // Skipping is exact: without it the image is the same.
        let mut o = base.clone();
        o.frame.skip_empty = false;
        o.frame.skip_occluded = false;
        assert!(render(&store, &o).data == want.data, "{compositing:?}");
    }
}

#[test]
fn channel_projections_match_the_float64_reference() {
    let mut failures = Vec::new();
    for (projection, compositing) in [
        (RefProjection::Max, Compositing::Mip),
        (RefProjection::Min, Compositing::MinIp),
    ] {
        let vols: Vec<Volume> = (0..3)
            .map(|c| match projection {
                RefProjection::Max => phantom(c),
                RefProjection::Min => dark_phantom(c),
            })
            .collect();
        let store = channel_store(&[&vols[0], &vols[1], &vols[2]], opts());
        let ranges: [[f64; 2]; 3] = match projection {
            RefProjection::Max => RANGES,
            // Over the dark blobs' values and the bright background's.
            RefProjection::Min => [[150.0, 1080.0], [100.0, 1070.0], [250.0, 1090.0]],
        };
        for shown in [&[0usize, 1][..], &[0, 1, 2], &[2]] {
            for (vi, view) in [[0.0, 0.0, 1.0], [1.0, 0.7, 0.4]].into_iter().enumerate() {
                for projection_kind in [
                    Projection::Orthographic,
                    Projection::Perspective { fov_degrees: 40.0 },
                ] {
                    let cam = Camera {
                        projection: projection_kind,
                        step: 0.7,
                        ..camera(view, 80)
                    };
                    let scene = Scene::new(&vols[0], cam.clone());
                    let chans = ref_channels(&vols, shown, &ranges);
                    let reference = render_reference_channel_projection(&chans, &scene, projection);
                    assert!(reference.data.iter().any(|&v| v > 0.05), "black reference");
                    let mut l = list(shown);
                    for c in l.iter_mut() {
                        let r = ranges[c.channel as usize];
                        c.range = Some(ValueRange { lo: r[0], hi: r[1] });
                    }
                    let mut o = frame_opts(&cam, Some(l));
                    o.frame.compositing = compositing;
                    let image = render(&store, &o);
                    assert_eq!(image.channels, 4);
                    let cmp = compare(&image, &reference);
                    let label =
                        format!("{compositing:?} of {shown:?}, view {vi}, {projection_kind:?}");
                    eprintln!("{}", cmp.line(&label));
                    failures.extend(cmp.check_contract(&label, 80 * 80).err());
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_channel_projection_over_a_background_is_its_rgba_composited() {
    let vols: Vec<Volume> = (0..2).map(phantom).collect();
    let store = channel_store(&[&vols[0], &vols[1]], opts());
    let cam = camera([0.4, 1.0, 0.3], 48);
    let mut o = frame_opts(&cam, Some(list(&[0, 1])));
    o.frame.compositing = Compositing::Mip;
    let rgba = render(&store, &o);
    let bg = [0.1f32, 0.2, 0.05];
    o.frame.background = Some(bg.map(f64::from));
    let over = render(&store, &o);
    assert_eq!((rgba.channels, over.channels), (4, 3));
    let want: Vec<f32> = rgba
        .data
        .chunks(4)
        .flat_map(|p| (0..3).map(move |c| p[c] + (1.0 - p[3]) * bg[c]))
        .collect();
    assert!(over.data == want);
    assert!(rgba.data.chunks(4).any(|p| p[3] > 0.1));
}

#[test]
fn one_channel_through_a_channel_list_is_todays_image() {
    let vol = phantom(0);
    let store = vol.store(8, 1);
    let cam = camera([1.0, 0.4, 0.2], 64);
    let mut today = frame_opts(&cam, None);
    today.frame.transfer = channel_transfer("green").unwrap();
    today.frame.range = Some(ValueRange {
        lo: RANGES[0][0],
        hi: RANGES[0][1],
    });
    let want = render(&store, &today);
    let got = render(&store, &frame_opts(&cam, Some(list(&[0]))));
    assert!(got.data == want.data && got.channels == want.channels);
    // And the store's defaults: every channel on, its own range.
    let mut plain = frame_opts(&cam, None);
    plain.frame.transfer = TransferFunction::Linear;
    let want = render(&store, &plain);
    let mut one = frame_opts(&cam, None);
    one.frame.channels = Some(vec![ChannelTransfer {
        transfer: TransferFunction::Linear,
        range: None,
        ..ChannelTransfer::default_for(0)
    }]);
    assert!(render(&store, &one).data == want.data);
}

#[test]
fn a_channel_turned_off_equals_the_store_without_it() {
    let vols: Vec<Volume> = (0..3).map(phantom).collect();
    let three = channel_store(&[&vols[0], &vols[1], &vols[2]], opts());
    let cam = camera([0.5, 1.0, 0.3], 64);
    // Channel 1 off: channels 0 and 2 of the 3-channel store…
    let mut off = list(&[0, 1, 2]);
    off[1].on = false;
    let got = render(&three, &frame_opts(&cam, Some(off)));
    // …are the 2-channel store of channels 0 and 2.
    let two = channel_store(&[&vols[0], &vols[2]], opts());
    let mut l = list(&[0, 2]);
    l[1].channel = 1;
    let want = render(&two, &frame_opts(&cam, Some(l)));
    assert!(got.data == want.data);
    // One channel left: the one-channel store of it, bit for bit.
    let one = vols[2].store(8, 1);
    let mut only = list(&[0, 1, 2]);
    only[0].on = false;
    only[1].on = false;
    let got = render(&three, &frame_opts(&cam, Some(only)));
    let mut today = frame_opts(&cam, None);
    today.frame.transfer = channel_transfer("cyan").unwrap();
    today.frame.range = Some(ValueRange {
        lo: RANGES[2][0],
        hi: RANGES[2][1],
    });
    let want = render(&one, &today);
    assert!(got.data == want.data && got.channels == want.channels);
}

#[test]
fn default_channels_use_each_channels_own_range_and_colour() {
    let vols: Vec<Volume> = (0..2).map(phantom).collect();
    let store = channel_store(&[&vols[0], &vols[1]], opts());
    for (c, v) in vols.iter().enumerate() {
        assert_eq!(store.channel_range(c as u32), v.min_max());
    }
    let cam = camera([1.0, 1.0, 1.0], 48);
    let got = render(&store, &frame_opts(&cam, None));
    let explicit: Vec<ChannelTransfer> = (0..2).map(ChannelTransfer::default_for).collect();
    let want = render(&store, &frame_opts(&cam, Some(explicit)));
    assert!(got.data == want.data && got.channels == 4);
}

#[test]
fn bad_channel_requests_are_one_line_errors() {
    let vols: Vec<Volume> = (0..2).map(phantom).collect();
    let store = channel_store(&[&vols[0], &vols[1]], opts());
    let cam = camera([1.0, 0.0, 0.0], 16);
    let err = |o: &RenderOptions| {
        let e = match brickcast_exec::render(&store, o, std::time::Instant::now()) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        };
        assert!(!e.contains('\n'), "{e}");
        e
    };
    let mut l = list(&[0, 1]);
    l[1].channel = 5;
    assert!(err(&frame_opts(&cam, Some(l))).contains("channel 5 does not exist"));
    let mut l = list(&[0, 1]);
    l[1].channel = 0;
    assert!(err(&frame_opts(&cam, Some(l))).contains("given twice"));
    let mut l = list(&[0, 1]);
    l.iter_mut().for_each(|c| c.on = false);
    assert!(err(&frame_opts(&cam, Some(l))).contains("no channel is shown"));
    let mut o = frame_opts(&cam, None);
    o.frame.compositing = Compositing::Average;
    assert!(err(&o).contains("emission-absorption, mip or minip"));
    // A projection keeps at most five channels' extrema per ray.
    let many: Vec<Volume> = (0..6).map(phantom).collect();
    let six = channel_store(&many.iter().collect::<Vec<_>>(), opts());
    let mut o = frame_opts(&cam, None);
    o.frame.compositing = Compositing::Mip;
    let e = match brickcast_exec::render(&six, &o, std::time::Instant::now()) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("at most 5"), "{e}");
    let one = vols[0].store(8, 1);
    let r = brickcast_exec::render(
        &one,
        &frame_opts(&cam, Some(list(&[1]))),
        std::time::Instant::now(),
    );
    let e = match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("channel 1 does not exist"), "{e}");
}

#[test]
fn coarser_levels_have_every_channel() {
    // Each channel's levels are its own (docs/format.md § Channels): level 1 of the 2-channel
    // store with channel 1 off is level 1 of the store of channel 0, bit for bit.
    let vols: Vec<Volume> = (0..2).map(phantom).collect();
    let two = channel_store(&[&vols[0], &vols[1]], opts());
    assert!(two.level_count() > 1);
    let one = vols[0].store(8, 1);
    let cam = camera([1.0, 0.5, 0.2], 48);
    let mut off = list(&[0, 1]);
    off[1].on = false;
    let mut o = frame_opts(&cam, Some(off));
    o.frame.level = brickcast_exec::LevelChoice::Fixed(1);
    let got = render(&two, &o);
    let mut today = frame_opts(&cam, None);
    today.frame.transfer = channel_transfer("green").unwrap();
    today.frame.range = Some(ValueRange {
        lo: RANGES[0][0],
        hi: RANGES[0][1],
    });
    today.frame.level = brickcast_exec::LevelChoice::Fixed(1);
    assert!(render(&one, &today).data == got.data);
    // Both channels at level 1 render (and differ from channel 0 alone).
    let mut both = frame_opts(&cam, Some(list(&[0, 1])));
    both.frame.level = brickcast_exec::LevelChoice::Fixed(1);
    assert!(render(&two, &both).data != got.data);
}
