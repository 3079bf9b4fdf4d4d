//! Which kernel marches rays: the closed set of instruction sets, detected at run time.

/// Which kernel marches rays (images are bit-identical whichever runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Simd {
    /// The best this CPU supports.
    #[default]
    Auto,
    /// One ray at a time ([`crate::march`]); the reference for the others.
    Scalar,
    /// Packets of 8 rays (x86-64 AVX2).
    Avx2,
    /// Packets of 16 rays (x86-64 AVX-512F).
    Avx512,
}

impl Simd {
    /// Every kernel, `Auto` excluded.
    pub const ALL: [Simd; 3] = [Simd::Scalar, Simd::Avx2, Simd::Avx512];

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Simd::Auto | Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The kernels this CPU can run (`Auto` excluded), narrowest first.
    pub fn available_kernels() -> Vec<Simd> {
        Simd::ALL.into_iter().filter(|s| s.available()).collect()
    }

    /// The kernel that actually runs: `Auto` becomes the widest available one; an explicit
    /// choice this CPU cannot run falls back to `Scalar` (never to undefined behaviour).
    pub fn resolve(self) -> Simd {
        match self {
            Simd::Auto => [Simd::Avx512, Simd::Avx2]
                .into_iter()
                .find(|s| s.available())
                .unwrap_or(Simd::Scalar),
            s if s.available() => s,
            _ => Simd::Scalar,
        }
    }

    /// Rays per packet.
    pub fn lanes(self) -> usize {
        match self.resolve() {
            Simd::Avx512 => 16,
            Simd::Avx2 => 8,
            _ => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Simd::Auto => "auto",
            Simd::Scalar => "scalar",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }
}

impl std::str::FromStr for Simd {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Simd::Auto),
            "scalar" => Ok(Simd::Scalar),
            "avx2" => Ok(Simd::Avx2),
            "avx512" => Ok(Simd::Avx512),
            o => Err(format!(
                "unknown kernel `{o}` (expected auto, scalar, avx2 or avx512)"
            )),
        }
    }
}
