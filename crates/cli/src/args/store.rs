//! The arguments of the commands that write or describe stores: `convert`, `export`, `info`,
//! `generate`; the raw-volume input options they share with `render`.

use std::path::PathBuf;

use brickcast_store::input::ByteOrder;
use brickcast_store::{Levels, VoxelType};
use clap::Args;

use super::values::*;

#[derive(Args, Debug, Clone)]
pub struct RawArgs {
    /// Dimensions of a headerless raw input.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub dims: Option<Dims>,
    /// Voxel type of a headerless raw input. With a header format, `f32` accepts rounding to
    /// f32 where the conversion rule would refuse (f64 values, integers beyond 2^24; see
    /// docs/inputs.md); other types are ignored there (the header gives the type).
    #[arg(long, value_name = "u8|u16|i16|f32")]
    pub dtype: Option<VoxelType>,
    /// Voxel spacing of a headerless raw input, a plain Zarr array or a TIFF without spacing
    /// metadata (default 1,1,1); overrides an OME-Zarr image's scale.
    #[arg(long, value_name = "SX,SY,SZ", allow_hyphen_values = true)]
    pub spacing: Option<Spacing>,
    /// Byte order of a headerless raw input.
    #[arg(long, value_name = "little|big", default_value = "little")]
    pub byte_order: ByteOrder,
    /// Multiscale level of an OME-Zarr input (0, the finest, by default).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = whole_u32)]
    pub zarr_level: u32,
    /// Channel of an input with a channel axis (OME-Zarr, OME-TIFF, ImageJ TIFF; default 0).
    #[arg(long, value_name = "C")]
    pub channel: Option<u64>,
    /// Several channels at once: `all` channels of an input with a channel axis, or these,
    /// e.g. 0,2. `convert`: into one store (OME-Zarr, OME-TIFF, ImageJ hyperstack; with
    /// several inputs, which of them by position are the channels); `render`/`orbit`: an
    /// OME-Zarr image read in place as one image of several channels (docs/format.md
    /// § Channels).
    #[arg(long, value_name = "all|C,C,...")]
    pub channels: Option<super::channels::ChannelsArg>,
    /// Time point of an input with a time axis (4-D NIfTI, NRRD and MetaImage, OME-Zarr,
    /// OME-TIFF, ImageJ TIFF; default 0).
    #[arg(long, value_name = "T")]
    pub time: Option<u64>,
    /// DICOM series to read when the directory holds several (its SeriesInstanceUID).
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
}

/// Which part of an OME-Zarr image read in place (`info`, `serve`, `index`; `render` and
/// `orbit` take the same flags from [`RawArgs`]).
#[derive(Args, Debug, Clone, Default)]
pub struct ImageArgs {
    /// Multiscale dataset of an OME-Zarr image that is level 0 (the finest, 0, by default).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = whole_u32)]
    pub zarr_level: u32,
    /// Channel of an OME-Zarr image with a channel axis (default 0).
    #[arg(long, value_name = "C")]
    pub channel: Option<u64>,
    /// Time point of an OME-Zarr image with a time axis (default 0).
    #[arg(long, value_name = "T")]
    pub time: Option<u64>,
}

#[derive(Args, Debug)]
pub struct IndexArgs {
    /// The image: an OME-Zarr (or Zarr) directory or its URL.
    pub image: PathBuf,
    /// Where to write the index (default: beside the image as IMAGE.bcindex, or in
    /// ~/.cache/brickcast/index for URLs and images whose directory cannot be written).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Brick size K the index is for (renders use the index only with the same).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
    /// Decoded chunks kept while indexing, e.g. 2GiB (a z-slab of chunks is enough for each
    /// chunk to be decoded once).
    #[arg(
        long,
        default_value = "2GiB",
        value_name = "SIZE",
        allow_hyphen_values = true
    )]
    pub memory: Bytes,
    #[command(flatten)]
    pub image_args: ImageArgs,
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input volume: .raw (with --dims and --dtype), .nrrd/.nhdr, .nii/.nii.gz (NIfTI-1 and
    /// -2), .hdr/.img (NIfTI pair, Analyze 7.5), .mhd/.mha,
    /// .tif/.tiff (multi-page, BigTIFF, OME-TIFF), a directory or glob of TIFF slices, an
    /// OME-Zarr or Zarr directory, or a directory holding a DICOM series.
    pub input: PathBuf,
    /// More inputs, one channel each: the inputs make one store of several channels (they
    /// must agree on dims, voxel type and spacing; docs/format.md § Channels).
    #[arg(value_name = "MORE_INPUTS")]
    pub more_inputs: Vec<PathBuf>,
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Brick size K (core voxels per axis, 4..=256).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
    /// Halo width in voxels (1..=4).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_HALO, value_parser = whole_u32, allow_hyphen_values = true)]
    pub halo: u32,
    /// Coarser levels to add (each halves the resolution): a number (0: none) or `auto`
    /// (until a level fits in one brick).
    #[arg(long, default_value = "auto", value_name = "N|auto", value_parser = levels, allow_hyphen_values = true)]
    pub levels: Levels,
    /// How to store the bricks: `none` (as is), `lz4`, `zstd` or `zstd:LEVEL` (1..=22,
    /// default 3). Bricks a codec does not shrink are stored as is.
    #[arg(long, default_value = "none", value_name = "none|lz4|zstd[:LEVEL]", value_parser = compression)]
    pub compression: brickcast_store::Compression,
    #[command(flatten)]
    pub raw: RawArgs,
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The store to export.
    pub store: PathBuf,
    /// Output directory (`out.zarr`); must not exist.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Chunk compression: `zstd` (level 3), `zstd:LEVEL` (1..=22) or `none`.
    #[arg(long, default_value = "zstd", value_name = "none|zstd[:LEVEL]")]
    pub compression: brickcast_formats::export::ExportCodec,
    /// Chunk edge in voxels (default: the smallest multiple of the brick size that is at
    /// least 64).
    #[arg(long, value_name = "N", value_parser = whole_u32)]
    pub chunk: Option<u32>,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A store file or URL, or an OME-Zarr image (directory or URL) read in place.
    pub store: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub image: ImageArgs,
}

#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Volume size.
    #[arg(
        long,
        default_value = "256,256,256",
        value_name = "X,Y,Z",
        allow_hyphen_values = true
    )]
    pub dims: Dims,
    /// Voxel type.
    #[arg(long, default_value = "u8", value_name = "u8|u16|i16|f32")]
    pub dtype: VoxelType,
    /// Brick size K.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
    /// Noise seed.
    #[arg(long, default_value_t = 1, value_parser = whole_u64, allow_hyphen_values = true)]
    pub seed: u64,
    /// Coarser levels to add (each halves the resolution): a number (0: none) or `auto`
    /// (until a level fits in one brick).
    #[arg(long, default_value = "auto", value_name = "N|auto", value_parser = levels, allow_hyphen_values = true)]
    pub levels: Levels,
    /// How to store the bricks (as `convert --compression`).
    #[arg(long, default_value = "none", value_name = "none|lz4|zstd[:LEVEL]", value_parser = compression)]
    pub compression: brickcast_store::Compression,
}
