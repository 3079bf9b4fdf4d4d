//! The messages of `docs/viewer.md`: what the page sends, how it is checked, the frame it
//! becomes, and the `brickcast render` command line that renders that frame alone.

use brickcast_exec::{FrameRequest, LevelChoice, MIN_SHADING_HALO};
use brickcast_render::{Compositing, Projection};
use brickcast_request::{scaled_text, ChannelSpec, CompositingSpec, FrameSpec, RangeSpec};
use serde::{Deserialize, Serialize};

use crate::presets::{shell_quote, Preset, MAX_OPACITY_SCALE};

/// The largest image side a client may ask for.
pub const MAX_SIDE: u32 = 4096;

/// What a client sends: one message type, a frame request.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderMessage {
    #[serde(rename = "type")]
    pub kind: MessageKind,
    /// The client's number for this request, echoed in its reply.
    pub id: u64,
    /// Index of the store (in the order of the command line).
    pub store: usize,
    /// A frame while the user drags: coarse, smaller, JPEG. Otherwise the exact PNG.
    pub interactive: bool,
    pub camera: CameraMessage,
    pub tf: TfMessage,
    pub compositing: CompositingMessage,
    /// Attenuated MIP's attenuation (default 0.05).
    #[serde(default = "default_attenuation")]
    pub attenuation: f64,
    /// The isosurface's threshold in data units (`iso`; none: the middle of the range).
    #[serde(default)]
    pub iso_threshold: Option<f64>,
    pub shading: bool,
    /// The level of the exact frame (0: full resolution).
    pub level: u32,
    /// RGB in [0, 1] to composite over, or none.
    #[serde(default)]
    pub background: Option<[f64; 3]>,
    /// The channels of a store of several (one row each on the page), or none: every
    /// channel in its default colour over its own range.
    #[serde(default)]
    pub channels: Option<Vec<ChannelMessage>>,
}

/// One channel row of the page: the channel, a colour (a name of
/// [`brickcast_render::CHANNEL_COLOURS`] or a named map — never a file), its value range and
/// whether it is shown.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMessage {
    pub channel: u32,
    pub color: String,
    pub range: [f64; 2],
    pub on: bool,
}

/// The most channel rows a request may carry.
pub const MAX_CHANNELS: usize = 64;

fn default_attenuation() -> f64 {
    brickcast_render::DEFAULT_ATTENUATION
}

/// The only message type.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MessageKind {
    Render,
}

/// The camera, as `brickcast render` takes it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMessage {
    pub view: [f64; 3],
    pub up: [f64; 3],
    pub width: u32,
    pub height: u32,
    pub zoom: f64,
    pub step: f64,
    #[serde(default)]
    pub focus: Option<[f64; 3]>,
    /// Field of view in degrees (perspective), or none (orthographic).
    #[serde(default)]
    pub perspective: Option<f64>,
    /// `[x0, x1, y0, y1, z0, z1]` in level-0 voxels, or none.
    #[serde(default)]
    pub crop: Option<[f64; 6]>,
}

/// The transfer function: a preset by name, the value range, an opacity factor.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfMessage {
    pub preset: String,
    pub range: [f64; 2],
    pub opacity: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CompositingMessage {
    Ea,
    Mip,
    Minip,
    Average,
    AttenuatedMip,
    Additive,
    Iso,
}

/// What the server knows of a store that a request is checked against.
#[derive(Clone, Debug)]
pub struct StoreFacts {
    /// The store's absolute path, for the command line.
    pub path: String,
    pub levels: u32,
    pub halo: u32,
    /// Channels of the store (1 but for a store of several).
    pub channels: u32,
}

/// A checked request: the frame and how to print it.
#[derive(Clone, Debug)]
pub struct Checked {
    pub id: u64,
    pub store: usize,
    pub interactive: bool,
    pub frame: FrameRequest,
    /// What `frame` is built from (`frame == spec.build()`), for a [`crate::FrameService`].
    pub spec: FrameSpec,
    /// The `brickcast render` command that renders `frame` alone.
    pub command: String,
}

/// One reply's header (`docs/viewer.md`); images follow it in the same binary message.
#[derive(Clone, Debug, Serialize)]
pub struct FrameHeader {
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub id: u64,
    pub store: usize,
    pub exact: bool,
    pub format: &'static str,
    pub width: u32,
    pub height: u32,
    pub level: u32,
    pub stats: FrameStats,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
}

/// The stats line.
#[derive(Clone, Debug, Serialize)]
pub struct FrameStats {
    pub total_ms: f64,
    pub encode_ms: f64,
    pub bytes_read: u64,
    pub bricks: u64,
    pub bricks_read: u64,
    pub cache_hits: u64,
    pub bricks_skipped: u64,
    pub bytes: usize,
}

fn finite<const N: usize>(v: &[f64; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn nonzero(v: &[f64; 3]) -> bool {
    finite(v) && v.iter().any(|&x| x != 0.0) && v.iter().all(|x| x.abs() < 1e12)
}

/// Checks a parsed message against the stores and presets and builds its frame. The error is
/// one line for the client's error reply.
pub fn check(
    m: &RenderMessage,
    stores: &[StoreFacts],
    presets: &[Preset],
) -> Result<Checked, String> {
    let store = stores
        .get(m.store)
        .ok_or_else(|| format!("store {} does not exist ({} served)", m.store, stores.len()))?;
    let c = &m.camera;
    if !(1..=MAX_SIDE).contains(&c.width) || !(1..=MAX_SIDE).contains(&c.height) {
        return Err(format!(
            "image size must be between 1 and {MAX_SIDE} a side"
        ));
    }
    if !nonzero(&c.view) || !nonzero(&c.up) {
        return Err("view and up must be finite, non-zero vectors".into());
    }
    if !(c.zoom.is_finite() && (1e-3..=1e4).contains(&c.zoom)) {
        return Err("zoom must be in [0.001, 10000]".into());
    }
    if !(c.step.is_finite() && (0.1..=16.0).contains(&c.step)) {
        return Err("step must be in [0.1, 16]".into());
    }
    if let Some(f) = c.focus {
        if !finite(&f) || f.iter().any(|x| x.abs() > 1e12) {
            return Err("focus must be a finite point".into());
        }
    }
    if let Some(fov) = c.perspective {
        if !(fov.is_finite() && (1.0..=150.0).contains(&fov)) {
            return Err("perspective field of view must be in [1, 150] degrees".into());
        }
    }
    if let Some(b) = c.crop {
        if !finite(&b)
            || (0..3).any(|a| b[2 * a] > b[2 * a + 1])
            || b.iter().any(|x| x.abs() > 1e12)
        {
            return Err("crop must be finite with x0 ≤ x1, y0 ≤ y1, z0 ≤ z1".into());
        }
    }
    let preset = presets
        .iter()
        .find(|p| p.name == m.tf.preset)
        .ok_or_else(|| "unknown transfer-function preset".to_string())?;
    let [lo, hi] = m.tf.range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err("range must be finite with lo < hi".into());
    }
    let k = m.tf.opacity;
    if !(k.is_finite() && (0.0..=MAX_OPACITY_SCALE).contains(&k)) {
        return Err(format!(
            "opacity factor must be in [0, {MAX_OPACITY_SCALE}]"
        ));
    }
    if m.shading && m.compositing != CompositingMessage::Ea {
        return Err("shading needs emission-absorption compositing".into());
    }
    if m.shading && store.halo < MIN_SHADING_HALO {
        return Err(format!(
            "shading needs a store with a halo of at least {MIN_SHADING_HALO} (this one has {})",
            store.halo
        ));
    }
    if m.compositing == CompositingMessage::Iso && store.halo < MIN_SHADING_HALO {
        return Err(format!(
            "iso needs a store with a halo of at least {MIN_SHADING_HALO} (this one has {}): \
             convert it with --halo 2",
            store.halo
        ));
    }
    if let Some(t) = m.iso_threshold {
        if !t.is_finite() {
            return Err("the iso threshold must be a finite number".into());
        }
    }
    if let Some(chs) = &m.channels {
        check_channels(chs, store.channels)?;
    }
    if m.level >= store.levels {
        return Err(format!(
            "level {} does not exist (the store has {})",
            m.level, store.levels
        ));
    }
    if let Some(b) = m.background {
        if !b.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)) {
            return Err("background components must be in [0, 1]".into());
        }
        if !matches!(
            m.compositing,
            CompositingMessage::Ea | CompositingMessage::Iso
        ) {
            return Err("a background needs emission-absorption or iso compositing".into());
        }
    }
    let spec = frame_spec(m, preset);
    let frame = spec.build().map_err(|e| e.spelled(|p| p.name().into()))?;
    // The command line writes the scaled function into a file first (the text gives the same
    // function as the frame's, bit for bit: `brickcast_request::scaled_text`).
    let file = (k != 1.0).then(|| scaled_text(&preset.transfer, k));
    let command = command_line(
        &store.path,
        &frame,
        &preset.arg,
        file.as_deref(),
        m.channels.as_deref(),
    );
    Ok(Checked {
        id: m.id,
        store: m.store,
        interactive: m.interactive,
        frame,
        spec,
        command,
    })
}

/// Channel rows: only for a store of several channels, each channel at most once and in the
/// store, a colour by name (a transfer-function file is the command line's, not a client's:
/// the server never opens a path a page names), a finite range with lo < hi.
fn check_channels(chs: &[ChannelMessage], channels: u32) -> Result<(), String> {
    if channels < 2 {
        return Err("channels apply to a store of several channels; this one has one".into());
    }
    if chs.len() > MAX_CHANNELS {
        return Err(format!("at most {MAX_CHANNELS} channel rows"));
    }
    let mut seen = std::collections::HashSet::new();
    for c in chs {
        if c.channel >= channels {
            return Err(format!(
                "channel {} does not exist (the store has {channels})",
                c.channel
            ));
        }
        if !seen.insert(c.channel) {
            return Err(format!("channel {} is listed twice", c.channel));
        }
        let named = brickcast_render::CHANNEL_COLOURS
            .iter()
            .any(|(n, _)| *n == c.color)
            || brickcast_render::NAMED_MAPS.contains(&c.color.as_str());
        if !named {
            return Err("unknown channel colour".into());
        }
        let [lo, hi] = c.range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err("a channel's range must be finite with lo < hi".into());
        }
    }
    Ok(())
}

/// The frame a (checked) message asks for, in the request layer's terms: the page's camera,
/// preset, range, opacity factor, compositing, shading, background and level; everything
/// else is `brickcast render`'s default.
pub fn frame_spec(m: &RenderMessage, preset: &Preset) -> FrameSpec {
    let c = &m.camera;
    FrameSpec {
        view: c.view,
        up: c.up,
        size: [c.width, c.height],
        step: c.step,
        zoom: c.zoom,
        focus: c.focus,
        crop: c.crop,
        perspective: c.perspective,
        tf: preset.spec(),
        tf_range: Some(RangeSpec::Values(m.tf.range)),
        opacity: m.tf.opacity,
        compositing: match m.compositing {
            CompositingMessage::Ea => CompositingSpec::Ea,
            CompositingMessage::Mip => CompositingSpec::Mip,
            CompositingMessage::Minip => CompositingSpec::Minip,
            CompositingMessage::Average => CompositingSpec::Average,
            CompositingMessage::AttenuatedMip => CompositingSpec::AttenuatedMip,
            CompositingMessage::Additive => CompositingSpec::Additive,
            CompositingMessage::Iso => CompositingSpec::Iso,
        },
        attenuation: m.attenuation,
        iso_threshold: m.iso_threshold,
        shading: m.shading,
        background: m.background,
        level: Some(m.level),
        channels: m.channels.as_ref().map(|chs| {
            chs.iter()
                .map(|c| ChannelSpec {
                    channel: c.channel,
                    color: Some(c.color.clone()),
                    range: Some(c.range),
                    on: c.on,
                })
                .collect()
        }),
        ..FrameSpec::default()
    }
}

/// The file the command line writes a scaled transfer function into.
pub const TF_FILE: &str = "brickcast-view.tf";
/// The image the command line writes.
pub const PNG_FILE: &str = "brickcast-view.png";

/// `brickcast render` of `frame` (numbers with the shortest digits that parse back to the same
/// f64, so the image is the same bit for bit). With `tf_file`, a shell here-document writes
/// the scaled transfer function first.
pub fn command_line(
    store: &str,
    frame: &FrameRequest,
    tf_arg: &str,
    tf_file: Option<&str>,
    channels: Option<&[ChannelMessage]>,
) -> String {
    let v = |x: &[f64]| {
        x.iter()
            .map(|n| format!("{n:?}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let c = &frame.camera;
    let mut line = String::new();
    let tf = match tf_file {
        Some(text) => {
            line += &format!("cat > {TF_FILE} <<'EOF'\n{text}EOF\n");
            TF_FILE.to_string()
        }
        None => shell_quote(tf_arg),
    };
    line += &format!(
        "brickcast render {} -o {PNG_FILE} --size {}x{} --view {} --up {} --zoom {:?} --step {:?} --tf {tf}",
        shell_quote(store),
        c.width,
        c.height,
        v(&c.view),
        v(&c.up),
        c.zoom,
        c.step,
    );
    if let Some(r) = frame.range {
        line += &format!(" --tf-range {:?},{:?}", r.lo, r.hi);
    }
    if let Some(f) = c.focus {
        line += &format!(" --focus {}", v(&f));
    }
    if let Projection::Perspective { fov_degrees } = c.projection {
        line += &format!(" --perspective {fov_degrees:?}");
    }
    if let Some(b) = c.crop {
        line += &format!(" --crop {}", v(&b));
    }
    match frame.compositing {
        Compositing::EmissionAbsorption => {}
        Compositing::Mip => line += " --compositing mip",
        Compositing::MinIp => line += " --compositing minip",
        Compositing::Average => line += " --compositing average",
        Compositing::AttenuatedMip => line += " --compositing attenuated-mip",
        Compositing::Additive => line += " --compositing additive",
        Compositing::Iso => line += " --compositing iso",
    }
    if let (Compositing::Iso, Some(t)) = (frame.compositing, frame.iso_threshold) {
        line += &format!(" --iso-threshold {t:?}");
    }
    if frame.compositing == Compositing::AttenuatedMip
        && frame.attenuation != brickcast_render::DEFAULT_ATTENUATION
    {
        line += &format!(" --attenuation {:?}", frame.attenuation);
    }
    // An isosurface is always shaded: `--shading` would add nothing.
    if frame.shading.is_some() && frame.compositing != Compositing::Iso {
        line += " --shading";
    }
    if let Some(b) = frame.background {
        line += &format!(" --background {}", v(&b));
    }
    for c in channels.unwrap_or_default() {
        line += &if c.on {
            format!(
                " --channel-tf {}:{}:{:?},{:?}",
                c.channel, c.color, c.range[0], c.range[1]
            )
        } else {
            format!(" --channel-tf {}:off", c.channel)
        };
    }
    if let LevelChoice::Fixed(l) = frame.level {
        if l > 0 {
            line += &format!(" --level {l}");
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::presets;

    fn message(json: &str) -> Result<RenderMessage, serde_json::Error> {
        serde_json::from_str(json)
    }

    const GOOD: &str = r#"{"type":"render","id":7,"store":0,"interactive":false,
        "camera":{"view":[0.1,0.2,0.30000000000000004],"up":[0,1,0],"width":64,"height":48,
        "zoom":1.5,"step":1,"focus":[1,2,3],"crop":[0,10,0,10,0,10]},
        "tf":{"preset":"bone","range":[0,4095],"opacity":1},"compositing":"ea","shading":false,
        "level":1}"#;

    fn facts() -> Vec<StoreFacts> {
        vec![StoreFacts {
            path: "/data/a b.bcs".into(),
            levels: 3,
            halo: 1,
            channels: 1,
        }]
    }

    #[test]
    fn a_request_becomes_its_frame_and_command_line() {
        let p = presets(&[]).unwrap();
        let c = check(&message(GOOD).unwrap(), &facts(), &p).unwrap();
        assert_eq!(c.frame.camera.view, [0.1, 0.2, 0.30000000000000004]);
        assert_eq!(c.frame.level, LevelChoice::Fixed(1));
        assert_eq!(
            c.command,
            "brickcast render '/data/a b.bcs' -o brickcast-view.png --size 64x48 \
             --view 0.1,0.2,0.30000000000000004 --up 0.0,1.0,0.0 --zoom 1.5 --step 1.0 --tf bone \
             --tf-range 0.0,4095.0 --focus 1.0,2.0,3.0 --crop 0.0,10.0,0.0,10.0,0.0,10.0 --level 1"
        );
        let scaled = GOOD.replace("\"opacity\":1", "\"opacity\":0.5");
        let c = check(&message(&scaled).unwrap(), &facts(), &p).unwrap();
        assert!(c
            .command
            .starts_with("cat > brickcast-view.tf <<'EOF'\n0.0 0.0 0.0 0.0 0.0\n"));
        assert!(
            c.command.contains("\nEOF\nbrickcast render"),
            "{}",
            c.command
        );
    }

    #[test]
    fn an_isosurface_request_names_its_threshold_and_needs_halo_two() {
        let p = presets(&[]).unwrap();
        let mut f = facts();
        let iso = GOOD.replace(
            "\"compositing\":\"ea\"",
            "\"compositing\":\"iso\",\"iso_threshold\":1150.5",
        );
        let e = check(&message(&iso).unwrap(), &f, &p).unwrap_err();
        assert!(e.contains("halo of at least 2"), "{e}");
        f[0].halo = 2;
        let c = check(&message(&iso).unwrap(), &f, &p).unwrap();
        assert_eq!(c.frame.compositing, Compositing::Iso);
        assert_eq!(c.frame.iso_threshold, Some(1150.5));
        assert!(
            c.command
                .ends_with("--compositing iso --iso-threshold 1150.5 --level 1"),
            "{}",
            c.command
        );
        // Without a threshold: the middle of the range, and none on the command line.
        let mid = GOOD.replace("\"compositing\":\"ea\"", "\"compositing\":\"iso\"");
        let c = check(&message(&mid).unwrap(), &f, &p).unwrap();
        assert_eq!(c.frame.iso_threshold, None);
        assert!(!c.command.contains("--iso-threshold"), "{}", c.command);
        let nan = iso.replace("1150.5", "1e999");
        assert!(message(&nan).is_err());
    }

    #[test]
    fn channel_rows_become_channel_tfs_and_hostile_ones_are_refused() {
        let p = presets(&[]).unwrap();
        let mut f = facts();
        let two = GOOD.replace(
            "\"level\":1}",
            "\"level\":1,\"channels\":[{\"channel\":0,\"color\":\"green\",\
             \"range\":[10,900],\"on\":true},{\"channel\":1,\"color\":\"magenta\",\
             \"range\":[5,50.5],\"on\":false}]}",
        );
        let e = check(&message(&two).unwrap(), &f, &p).unwrap_err();
        assert!(e.contains("several channels"), "{e}");
        f[0].channels = 2;
        let c = check(&message(&two).unwrap(), &f, &p).unwrap();
        assert!(
            c.command
                .ends_with("--channel-tf 0:green:10.0,900.0 --channel-tf 1:off --level 1"),
            "{}",
            c.command
        );
        for (from, to) in [
            ("\"channel\":1,", "\"channel\":2,"),
            ("\"channel\":1,", "\"channel\":0,"),
            ("\"magenta\"", "\"/etc/passwd\""),
            ("[5,50.5]", "[50,5]"),
        ] {
            let m = message(&two.replace(from, to)).unwrap();
            assert!(check(&m, &f, &p).is_err(), "{to}");
        }
    }

    #[test]
    fn hostile_values_are_refused_with_a_reason() {
        let p = presets(&[]).unwrap();
        let bad = [
            ("\"store\":0", "\"store\":5"),
            ("\"width\":64", "\"width\":100000"),
            ("\"width\":64", "\"width\":0"),
            ("\"zoom\":1.5", "\"zoom\":0"),
            ("\"step\":1", "\"step\":0.0001"),
            ("\"view\":[0.1,0.2,0.30000000000000004]", "\"view\":[0,0,0]"),
            ("\"focus\":[1,2,3]", "\"focus\":[1e300,2,3]"),
            ("\"crop\":[0,10,0,10,0,10]", "\"crop\":[10,0,0,10,0,10]"),
            ("\"preset\":\"bone\"", "\"preset\":\"../../etc/passwd\""),
            ("\"range\":[0,4095]", "\"range\":[5,5]"),
            ("\"opacity\":1", "\"opacity\":1e9"),
            ("\"shading\":false", "\"shading\":true"),
            ("\"level\":1", "\"level\":3"),
            // An isosurface is shaded: the halo-1 store cannot show one.
            ("\"compositing\":\"ea\"", "\"compositing\":\"iso\""),
        ];
        for (from, to) in bad {
            let m = message(&GOOD.replace(from, to)).unwrap();
            assert!(check(&m, &facts(), &p).is_err(), "{to}");
        }
        // Not the protocol at all: serde refuses.
        for text in [
            "",
            "null",
            "[]",
            "{}",
            "{\"type\":\"render\"}",
            &GOOD.replace("\"type\":\"render\"", "\"type\":\"shutdown\""),
            &GOOD.replace("\"level\":1", "\"level\":1,\"path\":\"/etc\""),
            &GOOD.replace("\"width\":64", "\"width\":-1"),
            &GOOD.replace("\"zoom\":1.5", "\"zoom\":1e999"),
        ] {
            assert!(message(text).is_err(), "{text}");
        }
    }
}
