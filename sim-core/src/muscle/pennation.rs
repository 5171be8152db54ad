//! OpenSim's fixed-width (parallelogram) pennation model.
//!
//! The fibre's height `h = l_opt·sin α_opt` stays constant, so `sin α = h/l_M`; the fibre length
//! along the tendon is `l_M cos α` and the tendon is what remains of the path. Source:
//! `OpenSim/Actuators/MuscleFixedWidthPennationModel.cpp` \[OSC\].

/// Pennation angle of a fibre with its sine and cosine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PennationGeometry {
    /// α, rad.
    pub angle_rad: f64,
    /// sin α.
    pub sin: f64,
    /// cos α.
    pub cos: f64,
}

/// The pennation geometry of one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedWidthPennation {
    /// Parallelogram height h = l_opt·sin α_opt, m.
    pub height_m: f64,
    /// Largest pennation angle allowed, rad (OpenSim default acos(0.1)).
    pub maximum_angle_rad: f64,
    /// Its sine and cosine.
    maximum_sin_cos: (f64, f64),
}

impl FixedWidthPennation {
    /// Geometry for optimal fibre length `l_opt` (m), pennation at optimum `alpha_opt` and a
    /// maximum angle (rad).
    pub fn new(
        optimal_fiber_length_m: f64,
        pennation_at_optimal_rad: f64,
        maximum_angle_rad: f64,
    ) -> Self {
        Self {
            height_m: optimal_fiber_length_m * pennation_at_optimal_rad.sin(),
            maximum_angle_rad,
            maximum_sin_cos: maximum_angle_rad.sin_cos(),
        }
    }

    /// Shortest fibre the geometry allows (at the maximum angle), m.
    pub fn minimum_fiber_length_m(&self) -> f64 {
        if self.maximum_angle_rad >= std::f64::consts::FRAC_PI_2 {
            self.height_m
        } else {
            self.height_m / self.maximum_angle_rad.sin()
        }
    }

    /// Pennation angle α for fibre length `l` (m), rad.
    #[inline]
    pub fn angle(&self, fiber_length_m: f64) -> f64 {
        self.geometry(fiber_length_m).angle_rad
    }

    /// α, sin α and cos α for fibre length `l` (m): sin α = h/l, cos α = √(1 − sin²α), without
    /// evaluating a cosine.
    #[inline]
    pub fn geometry(&self, fiber_length_m: f64) -> PennationGeometry {
        if self.height_m <= 0.0 {
            return PennationGeometry {
                angle_rad: 0.0,
                sin: 0.0,
                cos: 1.0,
            };
        }
        let ratio = self.height_m / fiber_length_m;
        let (sin_max, cos_max) = self.maximum_sin_cos;
        if ratio >= sin_max {
            PennationGeometry {
                angle_rad: self.maximum_angle_rad,
                sin: sin_max,
                cos: cos_max,
            }
        } else {
            PennationGeometry {
                angle_rad: ratio.asin(),
                sin: ratio,
                cos: (1.0 - ratio * ratio).sqrt(),
            }
        }
    }

    /// Fibre length for path length `mtu` and tendon length `tendon` (m): √(h² + (mtu − tendon)²).
    #[inline]
    pub fn fiber_length(&self, mtu_length_m: f64, tendon_length_m: f64) -> f64 {
        self.height_m.hypot(mtu_length_m - tendon_length_m)
    }

    /// ∂α/∂l_M = −tan α / l_M, rad/m.
    #[inline]
    pub fn angle_slope(&self, fiber_length_m: f64, cos_angle: f64, sin_angle: f64) -> f64 {
        -(sin_angle / cos_angle) / fiber_length_m
    }
}
