//! Which kernel marches rays: the closed set of instruction sets, detected at run time.

/// Which kernel marches rays (images are bit-identical whichever runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Simd {
    /// The best this CPU supports.
    #[default]
    Auto,
    /// One ray at a time ([`crate::march`]); the reference for the others.
    Scalar,
    /// Packets of 8 rays (x86-64 AVX2), the eight corners fetched by four 32-bit gathers.
    Avx2,
    /// The same packets with each gather done as eight scalar loads (the same words, so the
    /// same images): faster on CPUs whose gathers are slow (AMD Zen).
    Avx2Loads,
    /// Packets of 16 rays (x86-64 AVX-512F).
    Avx512,
}

impl Simd {
    /// Every kernel, `Auto` excluded.
    pub const ALL: [Simd; 4] = [Simd::Scalar, Simd::Avx2, Simd::Avx2Loads, Simd::Avx512];

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Simd::Auto | Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 | Simd::Avx2Loads => std::arch::is_x86_feature_detected!("avx2"),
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

    /// The kernel that actually runs (resolve once per frame, not per brick: for `Auto` this
    /// reads CPUID, which virtual machines trap): `Auto` becomes the widest available one — for AVX2
    /// the way of fetching voxels this CPU does faster ([`Simd::avx2_for_this_cpu`]); an
    /// explicit choice this CPU cannot run falls back to `Scalar` (never to undefined
    /// behaviour).
    pub fn resolve(self) -> Simd {
        match self {
            Simd::Auto => [Simd::Avx512, Simd::avx2_for_this_cpu()]
                .into_iter()
                .find(|s| s.available())
                .unwrap_or(Simd::Scalar),
            s if s.available() => s,
            _ => Simd::Scalar,
        }
    }

    /// The AVX2 kernel `Auto` picks on this CPU: [`Simd::Avx2Loads`] on AMD cores (vendor
    /// `AuthenticAMD`, families 0x17 and 0x19: Zen 1 to 4), whose `vpgatherdd` is slower than
    /// the eight loads it replaces (measured on Zen 3: docs/performance.md § Gathers or
    /// loads), else [`Simd::Avx2`]. Either gives the same image.
    pub fn avx2_for_this_cpu() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            // CPUID leaf 0 (vendor) and leaf 1 (family) exist on every x86-64 CPU.
            let vendor = std::arch::x86_64::__cpuid(0);
            let amd = [vendor.ebx, vendor.edx, vendor.ecx]
                .iter()
                .flat_map(|w| w.to_le_bytes())
                .eq(*b"AuthenticAMD");
            let eax = std::arch::x86_64::__cpuid(1).eax;
            let family = ((eax >> 8) & 0xf)
                + if (eax >> 8) & 0xf == 0xf {
                    (eax >> 20) & 0xff
                } else {
                    0
                };
            if amd && (family == 0x17 || family == 0x19) {
                return Simd::Avx2Loads;
            }
        }
        Simd::Avx2
    }

    /// Rays per packet.
    pub fn lanes(self) -> usize {
        match self.resolve() {
            Simd::Avx512 => 16,
            Simd::Avx2 | Simd::Avx2Loads => 8,
            _ => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Simd::Auto => "auto",
            Simd::Scalar => "scalar",
            Simd::Avx2 => "avx2",
            Simd::Avx2Loads => "avx2-loads",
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
            "avx2-loads" => Ok(Simd::Avx2Loads),
            "avx512" => Ok(Simd::Avx512),
            o => Err(format!(
                "unknown kernel `{o}` (expected auto, scalar, avx2, avx2-loads or avx512)"
            )),
        }
    }
}
