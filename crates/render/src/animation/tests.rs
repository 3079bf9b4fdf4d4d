//! Tests of the animation writers.
use super::*;

fn image(w: u32, h: u32, channels: usize, seed: u32) -> Image {
    let mut img = Image::new(w, h, channels);
    for (i, v) in img.data.iter_mut().enumerate() {
        *v = ((i as u32 * 37 + seed * 11) % 256) as f32 / 255.0;
    }
    if channels == 4 {
        // Premultiplied: colour at most alpha.
        for p in img.data.chunks_exact_mut(4) {
            for c in 0..3 {
                p[c] = p[c].min(p[3]);
            }
        }
    }
    img
}

fn shape(w: u32, h: u32, channels: usize) -> FrameShape {
    FrameShape {
        width: w,
        height: h,
        channels,
    }
}

#[test]
fn formats_follow_the_path() {
    let d = tempfile::tempdir().unwrap();
    let f = AnimationFormat::for_path;
    assert_eq!(f(Path::new("a.gif")).unwrap(), AnimationFormat::Gif);
    assert_eq!(f(Path::new("a.GIF")).unwrap(), AnimationFormat::Gif);
    assert_eq!(f(Path::new("x/a.apng")).unwrap(), AnimationFormat::Apng);
    assert_eq!(f(Path::new("a.mp4")).unwrap(), AnimationFormat::Mp4);
    assert_eq!(f(Path::new("frames")).unwrap(), AnimationFormat::PngFrames);
    let dotted = d.path().join("frames.d");
    fs::create_dir(&dotted).unwrap();
    assert_eq!(f(&dotted).unwrap(), AnimationFormat::PngFrames);
    for bad in ["a.png", "a.avi", "a.gif.partial"] {
        let e = f(Path::new(bad)).unwrap_err();
        assert!(
            e.to_string().contains("unknown animation format"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn delays_and_names() {
    assert_eq!(gif_delay(24.0), 4);
    assert_eq!(gif_delay(10.0), 10);
    assert_eq!(gif_delay(1000.0), 1);
    assert_eq!(gif_delay(0.01), 10000);
    assert_eq!(apng_delay(24.0), (1, 24));
    assert_eq!(apng_delay(0.5), (2, 1));
    let (n, d) = apng_delay(29.97);
    assert!((n as f64 / d as f64 - 1.0 / 29.97).abs() < 1e-9, "{n}/{d}");
    assert_eq!(frame_file_name(7, 24), "frame-0007.png");
    assert_eq!(frame_file_name(0, 1), "frame-0000.png");
    assert_eq!(frame_file_name(9999, 10000), "frame-9999.png");
    assert_eq!(frame_file_name(12, 10001), "frame-00012.png");
}

fn decode_png_frames(bytes: &[u8]) -> (png::OutputInfo, Vec<Vec<u8>>) {
    let mut reader = png::Decoder::new(io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let n = reader.info().animation_control.map_or(1, |a| a.num_frames);
    let mut frames = Vec::new();
    let mut info = None;
    for _ in 0..n {
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let i = reader.next_frame(&mut buf).unwrap();
        buf.truncate(i.buffer_size());
        frames.push(buf);
        info = Some(i);
    }
    (info.unwrap(), frames)
}

#[test]
fn apng_frames_are_the_png_pixels_and_gif_grey_frames_are_exact() {
    let d = tempfile::tempdir().unwrap();
    for channels in [1, 3, 4] {
        let imgs: Vec<Image> = (0..3).map(|s| image(5, 3, channels, s)).collect();
        let out = d.path().join(format!("a{channels}.apng"));
        let mut w =
            AnimationWriter::create(&out, AnimationFormat::Apng, shape(5, 3, channels), 3, 24.0)
                .unwrap();
        for img in &imgs {
            w.push(img).unwrap();
        }
        w.finish().unwrap();
        let (info, frames) = decode_png_frames(&fs::read(&out).unwrap());
        assert_eq!((info.width, info.height), (5, 3));
        assert_eq!(frames.len(), 3);
        for (f, img) in frames.iter().zip(&imgs) {
            assert_eq!(f, &img.to_8bit(), "{channels} channels");
        }
    }
    let imgs: Vec<Image> = (0..4).map(|s| image(6, 4, 1, s)).collect();
    let out = d.path().join("g.gif");
    let mut w =
        AnimationWriter::create(&out, AnimationFormat::Gif, shape(6, 4, 1), 4, 24.0).unwrap();
    for img in &imgs {
        w.push(img).unwrap();
    }
    w.finish().unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(fs::File::open(&out).unwrap()).unwrap();
    let mut n = 0;
    while let Some(frame) = dec.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height, frame.delay), (6, 4, 4));
        let grey: Vec<u8> = frame.buffer.chunks_exact(4).map(|p| p[0]).collect();
        assert_eq!(grey, imgs[n].to_8bit(), "frame {n}");
        n += 1;
    }
    assert_eq!(n, 4);
}

#[test]
fn colour_gif_frames_are_composited_over_black() {
    let d = tempfile::tempdir().unwrap();
    // Few colours: the palette is exact, so the decoded pixels are C over black.
    let mut img = Image::new(4, 2, 4);
    for (i, p) in img.data.chunks_exact_mut(4).enumerate() {
        let a = if i % 2 == 0 { 0.5 } else { 0.0 };
        p.copy_from_slice(&[a * 0.8, a * 0.4, 0.0, a]);
    }
    let out = d.path().join("c.gif");
    let mut w =
        AnimationWriter::create(&out, AnimationFormat::Gif, shape(4, 2, 4), 1, 10.0).unwrap();
    w.push(&img).unwrap();
    w.finish().unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(fs::File::open(&out).unwrap()).unwrap();
    let frame = dec.read_next_frame().unwrap().unwrap();
    assert_eq!(frame.delay, 10);
    let px: Vec<&[u8]> = frame.buffer.chunks_exact(4).collect();
    assert_eq!(px[0], [102, 51, 0, 255]);
    assert_eq!(px[1], [0, 0, 0, 255]);
}

#[test]
fn png_frames_appear_only_when_complete() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("frames");
    let mut w =
        AnimationWriter::create(&out, AnimationFormat::PngFrames, shape(3, 2, 1), 2, 24.0).unwrap();
    w.push(&image(3, 2, 1, 0)).unwrap();
    assert!(
        !out.exists(),
        "the directory appeared before the last frame"
    );
    w.push(&image(3, 2, 1, 1)).unwrap();
    w.finish().unwrap();
    let names: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(names, ["frame-0000.png", "frame-0001.png"]);
    let png = d.path().join("one.png");
    image(3, 2, 1, 1).write_png(&png).unwrap();
    assert_eq!(
        fs::read(out.join("frame-0001.png")).unwrap(),
        fs::read(&png).unwrap()
    );
    // Into the existing directory: frames replace their names, other files stay.
    fs::write(out.join("notes.txt"), "keep").unwrap();
    let mut w =
        AnimationWriter::create(&out, AnimationFormat::PngFrames, shape(3, 2, 1), 1, 24.0).unwrap();
    w.push(&image(3, 2, 1, 1)).unwrap();
    w.finish().unwrap();
    let mut left: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["frame-0000.png", "frame-0001.png", "notes.txt"]);
}

#[test]
fn unfinished_writers_leave_nothing_and_misuse_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    for name in ["a.gif", "a.apng", "frames"] {
        let out = d.path().join(name);
        let format = AnimationFormat::for_path(&out).unwrap();
        let mut w = AnimationWriter::create(&out, format, shape(3, 2, 4), 3, 24.0).unwrap();
        w.push(&image(3, 2, 4, 0)).unwrap();
        let e = w.push(&image(2, 2, 4, 0)).unwrap_err();
        assert!(e.to_string().contains("frame 1 is 2x2 RGBA"), "{e}");
        let e = w.finish().unwrap_err();
        assert!(e.to_string().contains("1 frames were written"), "{e}");
        assert_eq!(fs::read_dir(d.path()).unwrap().count(), 0, "{name}");
    }
    // Into an existing directory: its staging directory goes too.
    let out = d.path().join("existing");
    fs::create_dir(&out).unwrap();
    let mut w =
        AnimationWriter::create(&out, AnimationFormat::PngFrames, shape(3, 2, 1), 2, 24.0).unwrap();
    w.push(&image(3, 2, 1, 0)).unwrap();
    drop(w);
    assert_eq!(fs::read_dir(&out).unwrap().count(), 0);
    let e =
        AnimationWriter::create(&out, AnimationFormat::Gif, shape(3, 2, 1), 2, 0.001).unwrap_err();
    assert!(e.to_string().contains("frame rate"), "{e}");
}

#[test]
fn special_files_are_refused() {
    let e = AnimationWriter::create(
        Path::new("/dev/null"),
        AnimationFormat::PngFrames,
        shape(3, 2, 1),
        1,
        24.0,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("character device, not a directory"),
        "{e}"
    );
    let d = tempfile::tempdir().unwrap();
    let link = d.path().join("null.gif");
    #[cfg(unix)]
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    let e =
        AnimationWriter::create(&link, AnimationFormat::Gif, shape(3, 2, 1), 1, 24.0).unwrap_err();
    assert!(e.to_string().contains("character device"), "{e}");
    // A frame name taken by a directory inside an existing output directory.
    let out = d.path().join("frames");
    fs::create_dir_all(out.join("frame-0000.png")).unwrap();
    let e = AnimationWriter::create(&out, AnimationFormat::PngFrames, shape(3, 2, 1), 1, 24.0)
        .unwrap_err();
    assert!(e.to_string().contains("it is a directory"), "{e}");
}
