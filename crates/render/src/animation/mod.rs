//! Animations: a sequence of frames of one size written as a directory of PNG frames, an
//! animated GIF, an APNG or (through `ffmpeg`) an MP4 — streamed frame by frame, and like
//! every other output of brickcast written in full or not at all.
//!
//! * **PNG frames** (`OUT` without an extension, or an existing directory): `frame-0000.png`,
//!   `frame-0001.png`, … (at least four digits, more when N > 10000), each exactly the PNG
//!   [`Image::write_png`] writes. They are staged in a hidden temporary directory and moved
//!   into `OUT` (created) only when all are written.
//! * **GIF** (`.gif`): GIF has 1-bit transparency, so frames are composited over black (a
//!   render with a background is opaque already). Grey frames use a global palette of the 256
//!   greys and are exact; colour frames get their own palette of at most 256 colours (exact
//!   when a frame has at most 256, else quantised by NeuQuant at speed
//!   [`GIF_QUANTISE_SPEED`]). Delays are whole centiseconds: [`gif_delay`]. Loops forever.
//! * **APNG** (`.apng`): lossless; every frame holds exactly the pixels of the PNG frame
//!   (grey, RGB or RGBA, 8 bit), with delay [`apng_delay`]. Loops forever.
//! * **MP4** (`.mp4`): `ffmpeg` from `PATH` reads raw frames (grey or RGB over black) on its
//!   standard input and encodes H.264 (its default for MP4) in `yuv420p`, padding an odd
//!   width or height with one black column or row. Without `ffmpeg`:
//!   [`AnimationError::NoFfmpeg`].
//!
//! Files are written to a temporary file beside `OUT` and renamed over it by
//! [`AnimationWriter::finish`]; an `OUT` that exists must be a regular file (a directory for
//! PNG frames): a device, a FIFO or a socket is refused, never replaced. Dropping a writer
//! without finishing it (an error, Ctrl-C) removes everything it wrote and stops `ffmpeg`.
//! Temporaries are `brickcast_store::AtomicFile`s, locked while written, so a later run of
//! the same output removes what a killed one left behind.

use std::fmt;
use std::fs;
use std::io::{self, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use brickcast_store::AtomicFile;

use crate::error::RenderError;
use crate::image::{to_u8, Image};

/// The slowest frame rate accepted, frames per second (a GIF delay must fit 16 bits of
/// centiseconds).
pub const MIN_FPS: f64 = 0.01;
/// The fastest frame rate accepted, frames per second.
pub const MAX_FPS: f64 = 1000.0;
/// NeuQuant's speed for colour GIF frames (1 is slowest and best, 30 fastest; 10 is the
/// `gif` crate's recommended compromise).
pub const GIF_QUANTISE_SPEED: i32 = 10;

/// How an animation is stored, chosen by its path ([`AnimationFormat::for_path`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnimationFormat {
    /// A directory of PNG frames.
    PngFrames,
    Gif,
    Apng,
    Mp4,
}

impl AnimationFormat {
    /// The format `path` asks for: an existing directory, or a path without an extension,
    /// is a directory of PNG frames; `.gif`, `.apng` and `.mp4` (any case) those formats;
    /// any other extension is [`AnimationError::UnknownFormat`].
    pub fn for_path(path: &Path) -> Result<AnimationFormat, AnimationError> {
        if path.is_dir() {
            return Ok(AnimationFormat::PngFrames);
        }
        let Some(ext) = path.extension() else {
            return Ok(AnimationFormat::PngFrames);
        };
        match ext.to_string_lossy().to_ascii_lowercase().as_str() {
            "gif" => Ok(AnimationFormat::Gif),
            "apng" => Ok(AnimationFormat::Apng),
            "mp4" => Ok(AnimationFormat::Mp4),
            _ => Err(AnimationError::UnknownFormat {
                path: path.to_path_buf(),
                ext: ext.to_string_lossy().chars().take(16).collect(),
            }),
        }
    }

    /// As messages name it.
    pub fn name(self) -> &'static str {
        match self {
            AnimationFormat::PngFrames => "PNG frames",
            AnimationFormat::Gif => "GIF",
            AnimationFormat::Apng => "APNG",
            AnimationFormat::Mp4 => "MP4",
        }
    }
}

/// The size and channels every frame of an animation has (an [`Image`]'s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameShape {
    pub width: u32,
    pub height: u32,
    /// 1 (grey), 3 (RGB over a background) or 4 (premultiplied RGBA).
    pub channels: usize,
}

impl FrameShape {
    /// The shape of `image`.
    pub fn of(image: &Image) -> FrameShape {
        FrameShape {
            width: image.width,
            height: image.height,
            channels: image.channels,
        }
    }
}

impl fmt::Display for FrameShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.channels {
            1 => "grey",
            3 => "RGB",
            4 => "RGBA",
            _ => "?",
        };
        write!(f, "{}x{} {kind}", self.width, self.height)
    }
}

/// Why an animation cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum AnimationError {
    /// The output's extension names no animation format.
    #[error(
        "{}: unknown animation format `.{ext}`: use .gif, .apng or .mp4, or a path without an \
         extension for a directory of PNG frames",
        path.display()
    )]
    UnknownFormat { path: PathBuf, ext: String },
    /// The output of PNG frames exists and is not a directory.
    #[error(
        "{}: cannot write the frames: it is {kind}, not a directory",
        path.display()
    )]
    NotADirectory { path: PathBuf, kind: &'static str },
    /// A file could not be created, written or renamed (or is a special file).
    #[error("{}: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// MP4 output without `ffmpeg` on `PATH`.
    #[error(
        "{}: MP4 output needs ffmpeg, which was not found on PATH: install it (e.g. `apt-get \
         install ffmpeg`), or write .gif, .apng or a directory of PNG frames",
        path.display()
    )]
    NoFfmpeg { path: PathBuf },
    /// `ffmpeg` could not be started, or failed.
    #[error("{}: ffmpeg failed: {what}", path.display())]
    Ffmpeg { path: PathBuf, what: String },
    /// The GIF or PNG encoder refused the frames.
    #[error("{}: {format} encoding failed: {what}", path.display())]
    Encode {
        path: PathBuf,
        format: &'static str,
        what: String,
    },
    /// A frame of another size or kind than the animation's.
    #[error("{}: frame {index} is {got}, the animation's frames are {want}", path.display())]
    Shape {
        path: PathBuf,
        index: u32,
        want: FrameShape,
        got: FrameShape,
    },
    /// [`AnimationWriter::finish`] before every frame was pushed, or a push after the last.
    #[error("{}: {written} frames were written, the animation has {frames}", path.display())]
    FrameCount {
        path: PathBuf,
        written: u32,
        frames: u32,
    },
    /// An animation of no frames.
    #[error("{}: an animation needs at least one frame", path.display())]
    NoFrames { path: PathBuf },
    /// A frame rate outside [`MIN_FPS`]..=[`MAX_FPS`].
    #[error("frame rate {0:.3e} must be between {MIN_FPS} and {MAX_FPS} frames per second")]
    Fps(f64),
    /// A frame's pixels could not be allocated or its PNG written.
    #[error(transparent)]
    Render(#[from] RenderError),
}

/// The GIF delay of each frame at `fps` frames per second: whole centiseconds,
/// `round(100 / fps)`, at least 1 (so 24 fps plays at 25: 4 cs).
pub fn gif_delay(fps: f64) -> u16 {
    (100.0 / fps).round().clamp(1.0, u16::MAX as f64) as u16
}

/// The APNG delay of each frame at `fps` frames per second, as the fraction `num/den`
/// seconds with 16-bit terms nearest to `1 / fps` (the smallest denominator among equals):
/// `1/fps` exactly for a whole `fps` up to 65535.
pub fn apng_delay(fps: f64) -> (u16, u16) {
    let t = 1.0 / fps;
    let mut best = (1u16, 1u16, f64::INFINITY);
    for den in 1..=u16::MAX {
        let num = (t * den as f64).round();
        if !(1.0..=u16::MAX as f64).contains(&num) {
            continue;
        }
        let err = (num / den as f64 - t).abs();
        if err < best.2 {
            best = (num as u16, den, err);
            if err == 0.0 {
                break;
            }
        }
    }
    (best.0, best.1)
}

/// The name of PNG frame `i` of an animation of `frames` frames: `frame-0007.png`, with at
/// least four digits and as many as the last frame needs.
pub fn frame_file_name(i: u32, frames: u32) -> String {
    let digits = frames.saturating_sub(1).max(1).ilog10() as usize + 1;
    format!("frame-{i:0w$}.png", w = digits.max(4))
}

/// Writes an animation frame by frame (see the module documentation): [`create`] checks the
/// output and opens the encoder (starting `ffmpeg` for MP4), [`push`] adds the next frame,
/// [`finish`] completes the file and renames it into place. Dropping it unfinished removes
/// everything it wrote.
///
/// [`create`]: AnimationWriter::create
/// [`push`]: AnimationWriter::push
/// [`finish`]: AnimationWriter::finish
pub struct AnimationWriter {
    path: PathBuf,
    shape: FrameShape,
    frames: u32,
    written: u32,
    sink: Sink,
}

impl fmt::Debug for AnimationWriter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("AnimationWriter")
            .field("path", &self.path)
            .field("shape", &self.shape)
            .field("frames", &self.frames)
            .field("written", &self.written)
            .finish_non_exhaustive()
    }
}

enum Sink {
    Frames(PngFrames),
    Gif(GifSink),
    Apng(ApngSink),
    Mp4(Mp4Sink),
}

struct PngFrames {
    /// Where the frames are written first: the locked temporary directory that becomes the
    /// output, or (when it existed) one inside it that is removed at the end.
    staging: AtomicFile,
    /// Whether the output directory existed (frames are moved into it) or not (the staging
    /// directory becomes it).
    existed: bool,
}

struct GifSink {
    tmp: AtomicFile,
    encoder: gif::Encoder<BufWriter<fs::File>>,
    delay: u16,
}

struct ApngSink {
    tmp: AtomicFile,
    writer: png::Writer<BufWriter<fs::File>>,
}

struct Mp4Sink {
    child: Child,
    stdin: Option<ChildStdin>,
    /// ffmpeg's standard error, for the message when it fails.
    log: fs::File,
    /// The output being written; removed (when `finish` has not taken it) only after `drop`
    /// has stopped ffmpeg, which writes into it and could otherwise recreate it.
    tmp: Option<AtomicFile>,
}

impl Drop for Mp4Sink {
    fn drop(&mut self) {
        // Stop ffmpeg before the temporary file goes, so it cannot recreate it.
        self.stdin = None;
        if !matches!(self.child.try_wait(), Ok(Some(_))) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

fn io_err(path: &Path) -> impl Fn(io::Error) -> AnimationError + '_ {
    move |source| AnimationError::Output {
        path: path.to_path_buf(),
        source,
    }
}

/// `path` can take an output file ([`brickcast_store::check_output`]).
fn check_file(path: &Path, what: &str) -> Result<(), AnimationError> {
    brickcast_store::check_output(path, what).map_err(|e| AnimationError::Output {
        path: path.to_path_buf(),
        source: e.into_io(),
    })
}

/// A temporary file beside `path` (`brickcast_store::AtomicFile`: locked, so a later run
/// removes it if this one is killed).
fn temp_beside(path: &Path) -> Result<AtomicFile, AnimationError> {
    AtomicFile::create(path).map_err(io_err(path))
}

/// Renames a complete temporary file over `path` (with the umask's permissions, as images
/// are), after checking again that `path` has not become a special file meanwhile.
fn persist(tmp: AtomicFile, path: &Path, what: &str) -> Result<(), AnimationError> {
    tmp.commit_with(|| check_file(path, what), io_err(path))
}

/// The 8-bit pixels of `image` composited over black: grey (one byte) for one channel, else
/// RGB, plus an opaque alpha byte with `alpha`. A premultiplied RGBA image over black is its
/// colour `C` itself: `round(255·C)`.
fn over_black(image: &Image, alpha: bool) -> Result<Vec<u8>, RenderError> {
    if image.channels == 1 || (image.channels == 3 && !alpha) {
        return image.try_to_8bit();
    }
    let per = if alpha { 4 } else { 3 };
    let pixels = image.width as usize * image.height as usize;
    let bytes = pixels as u64 * per as u64;
    let mut out = Vec::new();
    out.try_reserve_exact(pixels * per)
        .map_err(|_| RenderError::ImageMemory {
            width: image.width,
            height: image.height,
            channels: per,
            bytes,
        })?;
    for p in image.data.chunks_exact(image.channels) {
        out.extend(p[..3].iter().map(|&c| to_u8(c)));
        if alpha {
            out.push(255);
        }
    }
    Ok(out)
}

impl AnimationWriter {
    /// Checks `path` for `format` and opens the animation of `frames` frames of `shape` at
    /// `fps` frames per second: for PNG frames, the staging directory; for GIF and APNG, the
    /// temporary file and the encoder; for MP4, the temporary file and `ffmpeg` (so a missing
    /// `ffmpeg` is found before anything is rendered).
    pub fn create(
        path: &Path,
        format: AnimationFormat,
        shape: FrameShape,
        frames: u32,
        fps: f64,
    ) -> Result<AnimationWriter, AnimationError> {
        if !(MIN_FPS..=MAX_FPS).contains(&fps) {
            return Err(AnimationError::Fps(fps));
        }
        if frames == 0 {
            return Err(AnimationError::NoFrames {
                path: path.to_path_buf(),
            });
        }
        if !matches!(shape.channels, 1 | 3 | 4) || shape.width == 0 || shape.height == 0 {
            return Err(AnimationError::Encode {
                path: path.to_path_buf(),
                format: format.name(),
                what: format!("frames of {shape} cannot be written"),
            });
        }
        let sink = match format {
            AnimationFormat::PngFrames => Sink::Frames(Self::create_frames(path, frames)?),
            AnimationFormat::Gif => Sink::Gif(Self::create_gif(path, shape, fps)?),
            AnimationFormat::Apng => Sink::Apng(Self::create_apng(path, shape, frames, fps)?),
            AnimationFormat::Mp4 => Sink::Mp4(Self::create_mp4(path, shape, fps)?),
        };
        Ok(AnimationWriter {
            path: path.to_path_buf(),
            shape,
            frames,
            written: 0,
            sink,
        })
    }

    fn create_frames(path: &Path, frames: u32) -> Result<PngFrames, AnimationError> {
        let existed = match fs::metadata(path) {
            Ok(m) if m.is_dir() => true,
            Ok(m) => {
                return Err(AnimationError::NotADirectory {
                    path: path.to_path_buf(),
                    kind: brickcast_store::file_kind(&m.file_type()),
                })
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => false,
            Err(e) => return Err(io_err(path)(e)),
        };
        let staging = if existed {
            // Frames will replace files of their names: those must be regular files.
            for i in 0..frames {
                check_file(&path.join(frame_file_name(i, frames)), "frame")?;
            }
            AtomicFile::create_dir(&path.join("frames"))
        } else {
            check_file(path, "frames")?;
            AtomicFile::create_dir(path)
        }
        .map_err(io_err(path))?;
        Ok(PngFrames { staging, existed })
    }

    fn create_gif(path: &Path, shape: FrameShape, fps: f64) -> Result<GifSink, AnimationError> {
        check_file(path, "GIF")?;
        let encode = |what: String| AnimationError::Encode {
            path: path.to_path_buf(),
            format: "GIF",
            what,
        };
        let (Ok(w), Ok(h)) = (u16::try_from(shape.width), u16::try_from(shape.height)) else {
            return Err(encode(format!(
                "frames of {shape} are larger than GIF allows (65535x65535)"
            )));
        };
        let tmp = temp_beside(path)?;
        let file = tmp.file().try_clone().map_err(io_err(path))?;
        let grey: Vec<u8> = (0..=255u8).flat_map(|g| [g, g, g]).collect();
        let palette: &[u8] = if shape.channels == 1 { &grey } else { &[] };
        let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, palette)
            .map_err(|e| encode(e.to_string()))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| encode(e.to_string()))?;
        Ok(GifSink {
            tmp,
            encoder,
            delay: gif_delay(fps),
        })
    }

    fn create_apng(
        path: &Path,
        shape: FrameShape,
        frames: u32,
        fps: f64,
    ) -> Result<ApngSink, AnimationError> {
        check_file(path, "APNG")?;
        let encode = |e: png::EncodingError| AnimationError::Encode {
            path: path.to_path_buf(),
            format: "APNG",
            what: e.to_string(),
        };
        let tmp = temp_beside(path)?;
        let file = tmp.file().try_clone().map_err(io_err(path))?;
        let mut enc = crate::png_encoder(
            BufWriter::new(file),
            shape.width,
            shape.height,
            shape.channels,
        );
        enc.set_animated(frames, 0).map_err(encode)?;
        let (num, den) = apng_delay(fps);
        enc.set_frame_delay(num, den).map_err(encode)?;
        let writer = enc.write_header().map_err(encode)?;
        Ok(ApngSink { tmp, writer })
    }

    fn create_mp4(path: &Path, shape: FrameShape, fps: f64) -> Result<Mp4Sink, AnimationError> {
        check_file(path, "MP4")?;
        let tmp = temp_beside(path)?;
        let log = tempfile::tempfile().map_err(io_err(path))?;
        let stderr = log.try_clone().map_err(io_err(path))?;
        let mut cmd = Command::new("ffmpeg");
        cmd.args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
        ])
        .arg(if shape.channels == 1 { "gray" } else { "rgb24" })
        .arg("-video_size")
        .arg(format!("{}x{}", shape.width, shape.height))
        .arg("-framerate")
        .arg(format!("{fps}"))
        .args(["-i", "pipe:0", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
        .args([
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
            "-y",
        ])
        .arg(tmp.temp_path())
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::from(stderr));
        #[cfg(unix)]
        {
            // Its own process group: Ctrl-C reaches brickcast, which stops ffmpeg itself.
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(AnimationError::NoFfmpeg {
                    path: path.to_path_buf(),
                })
            }
            Err(e) => {
                return Err(AnimationError::Ffmpeg {
                    path: path.to_path_buf(),
                    what: format!("cannot start it: {e}"),
                })
            }
        };
        let stdin = child.stdin.take();
        Ok(Mp4Sink {
            child,
            stdin,
            log,
            tmp: Some(tmp),
        })
    }

    /// The output path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames pushed so far.
    pub fn written(&self) -> u32 {
        self.written
    }

    /// Adds the next frame, which must have the animation's shape.
    pub fn push(&mut self, image: &Image) -> Result<(), AnimationError> {
        let got = FrameShape::of(image);
        if got != self.shape {
            return Err(AnimationError::Shape {
                path: self.path.clone(),
                index: self.written,
                want: self.shape,
                got,
            });
        }
        if self.written == self.frames {
            return Err(AnimationError::FrameCount {
                path: self.path.clone(),
                written: self.written + 1,
                frames: self.frames,
            });
        }
        let path = &self.path;
        match &mut self.sink {
            Sink::Frames(f) => {
                image.write_png(
                    &f.staging
                        .temp_path()
                        .join(frame_file_name(self.written, self.frames)),
                )?;
            }
            Sink::Gif(g) => {
                let (w, h) = (image.width as u16, image.height as u16);
                let mut frame = if image.channels == 1 {
                    gif::Frame::from_indexed_pixels(w, h, image.try_to_8bit()?, None)
                } else {
                    let mut rgba = over_black(image, true)?;
                    gif::Frame::from_rgba_speed(w, h, &mut rgba, GIF_QUANTISE_SPEED)
                };
                frame.delay = g.delay;
                g.encoder
                    .write_frame(&frame)
                    .map_err(|e| gif_error(path, e))?;
            }
            Sink::Apng(a) => {
                let pixels = image.try_to_8bit()?;
                a.writer
                    .write_image_data(&pixels)
                    .map_err(|e| png_error(path, e))?;
            }
            Sink::Mp4(m) => {
                let pixels = over_black(image, false)?;
                let stdin = m.stdin.as_mut().expect("open until finish");
                if let Err(e) = stdin.write_all(&pixels) {
                    return Err(ffmpeg_failure(path, m, Some(e)));
                }
            }
        }
        self.written += 1;
        Ok(())
    }

    /// Completes the animation and renames it into place (for PNG frames: moves the frames
    /// into the directory, created if need be). Fails unless every frame was pushed.
    pub fn finish(self) -> Result<(), AnimationError> {
        if self.written != self.frames {
            return Err(AnimationError::FrameCount {
                path: self.path.clone(),
                written: self.written,
                frames: self.frames,
            });
        }
        let AnimationWriter {
            path, sink, frames, ..
        } = self;
        match sink {
            Sink::Frames(f) => finish_frames(f, &path, frames),
            Sink::Gif(g) => {
                let GifSink { tmp, encoder, .. } = g;
                let w = encoder.into_inner().map_err(|e| gif_error(&path, e))?;
                w.into_inner().map_err(|e| io_err(&path)(e.into_error()))?;
                persist(tmp, &path, "GIF")
            }
            Sink::Apng(a) => {
                let ApngSink { tmp, writer } = a;
                writer.finish().map_err(|e| png_error(&path, e))?;
                persist(tmp, &path, "APNG")
            }
            Sink::Mp4(mut m) => {
                m.stdin = None;
                let status = m.child.wait().map_err(|e| AnimationError::Ffmpeg {
                    path: path.clone(),
                    what: e.to_string(),
                })?;
                if !status.success() {
                    return Err(ffmpeg_failure(&path, &mut m, None));
                }
                let tmp = m.tmp.take().expect("present until finish");
                // ffmpeg wrote through its own descriptor of the same file.
                let written = tmp.file().metadata().map_err(io_err(&path))?.len();
                if written == 0 {
                    return Err(AnimationError::Ffmpeg {
                        path,
                        what: "it exited successfully but wrote nothing".into(),
                    });
                }
                persist(tmp, &path, "MP4")
            }
        }
    }
}

fn gif_error(path: &Path, e: gif::EncodingError) -> AnimationError {
    match e {
        gif::EncodingError::Io(source) => io_err(path)(source),
        e => AnimationError::Encode {
            path: path.to_path_buf(),
            format: "GIF",
            what: e.to_string(),
        },
    }
}

fn png_error(path: &Path, e: png::EncodingError) -> AnimationError {
    match e {
        png::EncodingError::IoError(source) => io_err(path)(source),
        e => AnimationError::Encode {
            path: path.to_path_buf(),
            format: "APNG",
            what: e.to_string(),
        },
    }
}

/// ffmpeg's failure: its exit status and the last line it wrote to standard error (or the
/// write error when it said nothing).
fn ffmpeg_failure(path: &Path, m: &mut Mp4Sink, write: Option<io::Error>) -> AnimationError {
    m.stdin = None;
    let status = m.child.wait().ok();
    let mut log = String::new();
    let _ = m.log.rewind();
    let _ = Read::by_ref(&mut m.log)
        .take(1 << 16)
        .read_to_string(&mut log);
    let last = log.lines().map(str::trim).rfind(|l| !l.is_empty());
    let mut what = match (last, write) {
        (Some(l), _) => l.chars().take(200).collect(),
        (None, Some(e)) => format!("cannot send it frames: {e}"),
        (None, None) => "no message".to_string(),
    };
    if let Some(s) = status.filter(|s| !s.success()) {
        what = format!("{what} ({s})");
    }
    AnimationError::Ffmpeg {
        path: path.to_path_buf(),
        what,
    }
}

/// Moves the staged PNG frames into place: the staging directory becomes `path`, or (when
/// `path` existed) each frame is renamed into it.
fn finish_frames(f: PngFrames, path: &Path, frames: u32) -> Result<(), AnimationError> {
    if f.existed {
        for i in 0..frames {
            let name = frame_file_name(i, frames);
            let to = path.join(&name);
            check_file(&to, "frame")?;
            fs::rename(f.staging.temp_path().join(&name), &to).map_err(io_err(&to))?;
        }
        // The staging directory, now empty, is removed as `f` drops.
        return Ok(());
    }
    let appeared = || {
        if path.exists() {
            return Err(AnimationError::Output {
                path: path.to_path_buf(),
                source: io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    "appeared while the frames were rendered; nothing was written",
                ),
            });
        }
        Ok(())
    };
    f.staging.commit_with(appeared, io_err(path))?;
    Ok(())
}

#[cfg(test)]
mod tests;
