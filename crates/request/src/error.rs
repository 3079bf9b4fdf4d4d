//! Errors of the request layer: which parameter is wrong and why, or why the input would not
//! open.

use std::fmt;

/// A parameter of a [`crate::FrameSpec`] or [`crate::SessionSpec`]. Its [`Param::name`] is the
/// Python keyword and the viewer's field; [`Param::flag`] the CLI's option.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    View,
    Up,
    Size,
    Step,
    Zoom,
    Focus,
    Azimuth,
    Elevation,
    Crop,
    Perspective,
    Tf,
    TfRange,
    Opacity,
    Compositing,
    Attenuation,
    IsoThreshold,
    Shading,
    ShadingParams,
    Background,
    Level,
    Lod,
    Mode,
    Prefetch,
    Group,
    Kernel,
    Memory,
    Threads,
    Readers,
}

impl Param {
    /// The parameter's name: a Python keyword, a viewer message field (`tf_range`).
    pub fn name(self) -> &'static str {
        match self {
            Param::View => "view",
            Param::Up => "up",
            Param::Size => "size",
            Param::Step => "step",
            Param::Zoom => "zoom",
            Param::Focus => "focus",
            Param::Azimuth => "azimuth",
            Param::Elevation => "elevation",
            Param::Crop => "crop",
            Param::Perspective => "perspective",
            Param::Tf => "tf",
            Param::TfRange => "tf_range",
            Param::Opacity => "opacity",
            Param::Compositing => "compositing",
            Param::Attenuation => "attenuation",
            Param::IsoThreshold => "iso_threshold",
            Param::Shading => "shading",
            Param::ShadingParams => "shading_params",
            Param::Background => "background",
            Param::Level => "level",
            Param::Lod => "lod",
            Param::Mode => "mode",
            Param::Prefetch => "prefetch",
            Param::Group => "group",
            Param::Kernel => "kernel",
            Param::Memory => "memory",
            Param::Threads => "threads",
            Param::Readers => "readers",
        }
    }

    /// The command line's option for it (`--tf-range`).
    pub fn flag(self) -> String {
        format!("--{}", self.name().replace('_', "-"))
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a request cannot be built, or its input opened.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// A parameter's value is not allowed. `what` says why, in words every front end shares.
    #[error("{param} {value}: {what}")]
    Invalid {
        param: Param,
        /// The value as the user gave it (shortened when long).
        value: String,
        what: String,
    },
    /// Two parameters exclude each other, or one needs another.
    #[error("{0}")]
    Conflict(String),
    /// The input could not be opened or bricked.
    #[error(transparent)]
    Exec(#[from] brickcast_exec::ExecError),
}

impl RequestError {
    pub(crate) fn invalid(param: Param, value: impl fmt::Display, what: impl Into<String>) -> Self {
        let mut value = value.to_string();
        if value.chars().count() > 60 {
            value = value.chars().take(57).collect::<String>() + "...";
        }
        RequestError::Invalid {
            param,
            value,
            what: what.into(),
        }
    }

    /// The message with each parameter spelled by `spell` (the CLI passes [`Param::flag`]).
    pub fn spelled(&self, spell: impl Fn(Param) -> String) -> String {
        match self {
            RequestError::Invalid { param, value, what } => {
                format!("{} {value}: {what}", spell(*param))
            }
            RequestError::Conflict(m) => {
                // Conflicts name their parameters in backquotes: `shading_params`.
                let mut out = m.clone();
                for p in ALL {
                    out = out.replace(&format!("`{}`", p.name()), &spell(p));
                }
                out
            }
            RequestError::Exec(e) => e.to_string(),
        }
    }
}

/// Every parameter, for [`RequestError::spelled`].
const ALL: [Param; 28] = [
    Param::View,
    Param::Up,
    Param::Size,
    Param::Step,
    Param::Zoom,
    Param::Focus,
    Param::Azimuth,
    Param::Elevation,
    Param::Crop,
    Param::Perspective,
    Param::Tf,
    Param::TfRange,
    Param::Opacity,
    Param::Compositing,
    Param::Attenuation,
    Param::IsoThreshold,
    Param::Shading,
    Param::ShadingParams,
    Param::Background,
    Param::Level,
    Param::Lod,
    Param::Mode,
    Param::Prefetch,
    Param::Group,
    Param::Kernel,
    Param::Memory,
    Param::Threads,
    Param::Readers,
];
