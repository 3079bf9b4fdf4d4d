//! Gradient shading: Blinn–Phong with a headlight (`docs/rendering.md`, § Shading).
//!
//! [`BlinnPhong`] holds the coefficients a user chooses; [`GradientShading`] is them prepared
//! for one volume's voxel spacing, which is what the scalar kernel evaluates per sample.

use crate::error::RenderError;

/// Blinn–Phong coefficients of gradient shading with a headlight: a sample's premultiplied
/// colour `α'·colour` becomes `α'·((ka + kd·c)·colour + ks·c^shininess)` with `c = |n·L|`;
/// its opacity is unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlinnPhong {
    /// Ambient coefficient (≥ 0).
    pub ka: f64,
    /// Diffuse coefficient (≥ 0).
    pub kd: f64,
    /// Specular coefficient (≥ 0); the highlight is white.
    pub ks: f64,
    /// Specular exponent (> 0).
    pub shininess: f64,
}

impl Default for BlinnPhong {
    fn default() -> Self {
        BlinnPhong {
            ka: 0.3,
            kd: 0.7,
            ks: 0.3,
            shininess: 32.0,
        }
    }
}

impl BlinnPhong {
    /// Checks the coefficients: finite and non-negative, shininess positive.
    pub fn validate(&self) -> Result<(), RenderError> {
        let BlinnPhong {
            ka,
            kd,
            ks,
            shininess,
        } = *self;
        let coeff_ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(coeff_ok(ka) && coeff_ok(kd) && coeff_ok(ks)) {
            return Err(RenderError::Shading(format!(
                "coefficients ka {ka}, kd {kd}, ks {ks} must be finite and non-negative"
            )));
        }
        if !(shininess.is_finite() && shininess > 0.0) {
            return Err(RenderError::Shading(format!(
                "shininess {shininess} must be positive"
            )));
        }
        Ok(())
    }
}

/// [`BlinnPhong`] prepared for the kernel and one volume's voxel spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientShading {
    pub ka: f32,
    pub kd: f32,
    pub ks: f32,
    pub shininess: f32,
    /// Per axis `1/(2·s)`: a central difference `V[i+1] − V[i−1]` of voxel values times this is
    /// the world-space gradient component.
    pub gradient_scale: [f32; 3],
    /// Voxel spacing: a ray's unit world direction is `normalize(d ⊙ spacing)` for its
    /// voxel-space step `d`.
    pub spacing: [f32; 3],
}

impl GradientShading {
    /// Checks the coefficients and prepares them for a volume with `spacing`.
    pub fn new(params: &BlinnPhong, spacing: [f64; 3]) -> Result<GradientShading, RenderError> {
        params.validate()?;
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(RenderError::Shading(format!(
                "voxel spacing {spacing:?} must be positive"
            )));
        }
        Ok(GradientShading {
            ka: params.ka as f32,
            kd: params.kd as f32,
            ks: params.ks as f32,
            shininess: params.shininess as f32,
            gradient_scale: spacing.map(|s| (0.5 / s) as f32),
            spacing: spacing.map(|s| s as f32),
        })
    }

    /// The ray's unit world direction (up to sign, the headlight's direction `L`) from its
    /// voxel-space step `d`: `normalize(d ⊙ spacing)` in f32, in this order of operations.
    #[inline]
    pub fn light_dir(&self, d: [f32; 3]) -> [f32; 3] {
        let w = [
            d[0] * self.spacing[0],
            d[1] * self.spacing[1],
            d[2] * self.spacing[2],
        ];
        let len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if len > 0.0 && len.is_finite() {
            [w[0] / len, w[1] / len, w[2] / len]
        } else {
            [0.0; 3]
        }
    }

    /// The colour factor `ka + kd·c` and the highlight `ks·c^shininess` of a sample with
    /// voxel-space gradient `g` (interpolated central differences, not yet scaled) seen along
    /// unit direction `l`: `c = min(1, |G·l| / sqrt(G·G))` with `G = g ⊙ gradient_scale`; when
    /// `G·G` is zero or not finite there is no normal and the sample gets `ka` alone.
    #[inline(always)]
    pub fn factors(&self, g: [f32; 3], l: [f32; 3]) -> [f32; 2] {
        let gs = self.gradient_scale;
        let (x, y, z) = (g[0] * gs[0], g[1] * gs[1], g[2] * gs[2]);
        let len2 = x * x + y * y + z * z;
        if !(len2 > 0.0 && len2 < f32::INFINITY) {
            return [self.ka, 0.0];
        }
        let c = ((x * l[0] + y * l[1] + z * l[2]).abs() / len2.sqrt()).min(1.0);
        [self.ka + self.kd * c, self.ks * c.powf(self.shininess)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shading() -> GradientShading {
        GradientShading::new(&BlinnPhong::default(), [1.0, 1.0, 2.0]).unwrap()
    }

    #[test]
    fn facing_the_light_gives_ka_plus_kd_plus_ks_and_grazing_gives_ka() {
        let l = shading();
        let [m, h] = l.factors([0.0, 0.0, -3.0], [0.0, 0.0, 1.0]);
        assert!((m - 1.0).abs() < 1e-6 && (h - 0.3).abs() < 1e-6, "{m} {h}");
        let [m, h] = l.factors([5.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!((m, h), (0.3, 0.0));
    }

    #[test]
    fn gradients_are_scaled_by_the_spacing() {
        // Equal voxel differences along x and z are a world gradient (1/2, 0, 1/4): at
        // cos = 1/√5 from z, not 1/√2.
        let [m, _] = shading().factors([1.0, 0.0, 1.0], [0.0, 0.0, 1.0]);
        let c = 1.0 / 5f32.sqrt();
        assert!((m - (0.3 + 0.7 * c)).abs() < 1e-6, "{m}");
    }

    #[test]
    fn no_normal_means_ambient_only() {
        let l = shading();
        for g in [
            [0.0; 3],
            [f32::NAN, 0.0, 1.0],
            [f32::INFINITY, 0.0, 0.0],
            [1e30, 1e30, 0.0],
        ] {
            assert_eq!(l.factors(g, [0.0, 0.0, 1.0]), [0.3, 0.0], "{g:?}");
        }
    }

    #[test]
    fn bad_coefficients_and_spacings_are_refused() {
        for s in [
            BlinnPhong {
                ka: -0.1,
                ..BlinnPhong::default()
            },
            BlinnPhong {
                kd: f64::NAN,
                ..BlinnPhong::default()
            },
            BlinnPhong {
                shininess: 0.0,
                ..BlinnPhong::default()
            },
        ] {
            assert!(GradientShading::new(&s, [1.0; 3]).is_err(), "{s:?}");
        }
        assert!(GradientShading::new(&BlinnPhong::default(), [1.0, 0.0, 1.0]).is_err());
    }
}
