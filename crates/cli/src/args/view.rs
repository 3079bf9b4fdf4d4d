//! What a frame looks like: the view, transfer function, compositing, shading, camera and
//! level options that `render`, `orbit` and `demo` share.

use brickcast_render::Simd;
use clap::{Args, ValueEnum};

use super::channels::ChannelTfArg;
use super::values::*;

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
pub enum CompositingArg {
    /// Front-to-back emission–absorption.
    Ea,
    /// Maximum intensity projection.
    Mip,
    /// Minimum intensity projection.
    Minip,
    /// The mean of the normalised value along the ray.
    Average,
    /// napari's attenuated MIP (see --attenuation).
    AttenuatedMip,
    /// Colours accumulate as 1 − (1 − C)(1 − c), without early termination.
    Additive,
    /// The first crossing of --iso-threshold, opaque and shaded (a store needs a halo of 2).
    Iso,
}

#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// View direction, from the camera into the volume.
    #[arg(
        long,
        default_value = "0,0,1",
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub view: Vector,
    /// Up hint.
    #[arg(
        long,
        default_value = "0,1,0",
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub up: Vector,
    /// Image size.
    #[arg(
        long,
        default_value = "512x512",
        allow_hyphen_values = true,
        value_name = "WxH"
    )]
    pub size: Size,
    /// Sample distance as a multiple of the smallest voxel spacing.
    #[arg(long, default_value = "1", allow_hyphen_values = true, value_parser = step)]
    pub step: f64,
    /// Perspective camera with this field of view in degrees (default: orthographic).
    #[arg(
        long,
        value_name = "FOV_DEGREES",
        allow_hyphen_values = true,
        value_parser = field_of_view
    )]
    pub perspective: Option<f64>,
    /// Transfer function: linear, grey, hot, bone, viridis, coolwarm, or a file.
    #[arg(long, default_value = "linear", value_name = "NAME|FILE")]
    pub tf: String,
    /// Value range mapped to [0,1]: LO,HI; auto (the default, also with a transfer file's
    /// range line: chosen from the store's histogram, background and padding left out,
    /// docs/rendering.md § The default range); full ([min(0, vmin), vmax], the default before
    /// auto); or a CT window in HU: ct-bone, ct-soft-tissue, ct-lung, ct-vessels.
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI|auto|full")]
    pub tf_range: Option<brickcast_request::RangeSpec>,
    /// One channel of a store of several channels: C:COLOUR:LO,HI (COLOUR green, magenta,
    /// cyan, yellow, red, blue, white or a map; LO,HI its range; either may be left out),
    /// C:off, or a JSON file of channels; repeatable. Default: every channel, in green,
    /// magenta, cyan, yellow, … over its own range (docs/rendering.md § Channels).
    #[arg(
        long,
        value_name = "C:COLOUR:LO,HI|FILE.json",
        allow_hyphen_values = true
    )]
    pub channel_tf: Vec<ChannelTfArg>,
    /// Compositing.
    #[arg(long, value_enum, default_value_t = CompositingArg::Ea)]
    pub compositing: CompositingArg,
    /// Attenuation of --compositing attenuated-mip: the pixel is the largest
    /// s·exp(−A·(Σ s·step − 1)), the step in units of the smallest voxel spacing.
    #[arg(
        long,
        default_value = "0.05",
        value_name = "A",
        allow_hyphen_values = true,
        value_parser = attenuation
    )]
    pub attenuation: f64,
    /// Threshold of --compositing iso in data units: rays stop at the first crossing and
    /// show the surface there, Blinn–Phong shaded [default: the middle of the value range].
    #[arg(long, value_name = "V", allow_hyphen_values = true, value_parser = iso_threshold)]
    pub iso_threshold: Option<f64>,
    /// Ray-marching kernel: auto (the widest SIMD this CPU has), scalar, avx2 (8 rays per
    /// packet, voxels by gathers), avx2-loads (the same, voxels by scalar loads: auto's AVX2
    /// on AMD) or avx512 (16). Images are bit-identical whichever runs.
    #[arg(
        long,
        default_value = "auto",
        value_name = "auto|scalar|avx2|avx2-loads|avx512",
        value_parser = kernel
    )]
    pub kernel: Simd,
    /// Gradient shading: Blinn–Phong with a headlight (emission–absorption only; a store
    /// needs a halo of at least 2: `brickcast convert --halo 2`).
    #[arg(long)]
    pub shading: bool,
    /// Shading coefficients with --shading: ambient, diffuse, specular, shininess [default:
    /// 0.3,0.7,0.3,32].
    #[arg(long, value_name = "KA,KD,KS,SHININESS", allow_hyphen_values = true)]
    pub shading_params: Option<ShadingParams>,
    /// Magnification: 1 fits the whole volume to the image, 2 shows half as much.
    #[arg(long, default_value = "1", value_parser = zoom, allow_hyphen_values = true)]
    pub zoom: f64,
    /// The point the camera looks at, zooms into and turns about, in world units (default:
    /// the volume centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub focus: Option<Vector>,
    /// Turn the view about the camera's up vector by this many degrees (after --view/--up).
    #[arg(long, default_value = "0", value_name = "DEG", value_parser = angle, allow_hyphen_values = true)]
    pub azimuth: f64,
    /// Then tilt it about the camera's right vector by this many degrees.
    #[arg(long, default_value = "0", value_name = "DEG", value_parser = angle, allow_hyphen_values = true)]
    pub elevation: f64,
    /// Composite the image over this background colour, each component in [0,1] (emission–
    /// absorption, iso, and MIP/minip of several channels; the PNG is then opaque). Default:
    /// none (transparent black).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub background: Option<Rgb>,
    /// Take samples only inside this box of voxel coordinates (closed); bricks entirely
    /// outside it are never read.
    #[arg(long, value_name = "X0,X1,Y0,Y1,Z0,Z1", allow_hyphen_values = true)]
    pub crop: Option<Crop>,
    /// Render this level of a multiresolution store (0: full resolution; `brickcast info`
    /// lists them).
    #[arg(long, value_name = "L", value_parser = whole_u32, allow_hyphen_values = true, conflicts_with = "lod")]
    pub level: Option<u32>,
    /// Pick the level per frame: `auto` takes the finest level whose voxels are not smaller
    /// on screen than a pixel, `auto:BIAS` than BIAS pixels (2 is coarser, 0.5 finer).
    #[arg(long, value_name = "auto[:BIAS]")]
    pub lod: Option<Lod>,
}
