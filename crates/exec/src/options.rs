//! Execution modes, and the options of a one-frame job (a session and its frame) as the
//! `render` command and the one-shot [`crate::render`] take them.

use crate::frame::FrameRequest;
use crate::session::SessionOptions;

/// The closed set of execution modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mode {
    /// Load every brick with large sequential reads, then render (the paper's baseline).
    Conventional,
    /// Data-driven: rays wait on the brick they need next and are advanced when it arrives,
    /// while the prefetcher reads ahead (paper §3.2, the default).
    #[default]
    Data,
    /// Program-driven: the renderer sweeps its rays, advancing those whose next brick is
    /// resident, and waits when a whole sweep makes no progress (paper §3.2, for comparison).
    Program,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Conventional => "conventional",
            Mode::Data => "data",
            Mode::Program => "program",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "conventional" => Ok(Mode::Conventional),
            "data" => Ok(Mode::Data),
            "program" => Ok(Mode::Program),
            o => Err(format!(
                "unknown mode `{o}` (expected data, program or conventional)"
            )),
        }
    }
}

/// A one-frame job: a session that renders one frame. What [`crate::render`] takes; a
/// long-lived [`crate::Renderer`] takes the two parts separately.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RenderOptions {
    pub frame: FrameRequest,
    pub session: SessionOptions,
}

/// The smallest halo a store needs for gradient shading: a sample's trilinear gradient reads
/// central differences at its eight corners, i.e. voxels −1..=2 around its base voxel.
pub const MIN_SHADING_HALO: u32 = 2;

/// Reader threads used when none are given: enough to keep a few reads in flight.
pub const DEFAULT_READERS: usize = 4;
