//! [`Mode`]: the closed set of execution modes.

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
