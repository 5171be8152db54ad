//! OpenSim's `Millard2012EquilibriumMuscle` (Millard, Uchida, Seth & Delp 2013, J. Biomech. Eng.
//! 135(2):021005), the muscle of the study's Human0914 model, in its damped form.
//!
//! With activation a, normalized fibre length l̃ and velocity ṽ, the fibre force is
//! `F_M = F_max·(a·f_L(l̃)·f_V(ṽ) + f_PE(l̃) + β·ṽ)` (β the fibre damping, 0.1 in OpenSim's
//! default and in Human0914); the tendon force is `F_T = F_max·f_T(l_T/l_s)` with
//! `l_T = l_MTU − l_M·cos α`. The fibre velocity solves the equilibrium `F_M·cos α = F_T` by Newton
//! iteration (unique: the left side increases with ṽ), and is the derivative of the fibre-length
//! state. A fibre at its minimum length that would shorten is clamped (velocity and fibre force
//! zero). With a rigid tendon the fibre follows the path and F_T = F_M·cos α ≥ 0. The curves are
//! OpenSim's quintic-Bézier defaults ([`super::curves`]); OpenSim 4.x sets the active
//! force–length curve's minimum to 0 for the damped model, and so does this implementation.
//! Sources: `OpenSim/Actuators/Millard2012EquilibriumMuscle.cpp` \[OSC\], `model-spec.md` §8.

use std::collections::BTreeMap;
use std::sync::Arc;

use thiserror::Error;

use super::curves::{
    CurveError, FiberForceLengthParameters, MillardCurveParameters, MillardCurves,
    MillardFormulation, TendonForceLengthParameters,
};
use super::pennation::FixedWidthPennation;
use super::{Contraction, FiberVelocitySlopes, MuscleParameters, PathMotion};

/// SimTK::SignificantReal for double precision (ε^(7/8)), OpenSim's threshold for "zero".
const SIGNIFICANT_REAL: f64 = 1.4901161193847656e-14;
/// OpenSim's default fibre damping for Millard2012EquilibriumMuscle.
const DEFAULT_FIBER_DAMPING: f64 = 0.1;
/// OpenSim's default minimum activation.
const DEFAULT_MINIMUM_ACTIVATION: f64 = 0.01;
/// OpenSim's default maximum pennation angle, acos(0.1), rad.
const DEFAULT_MAXIMUM_PENNATION_RAD: f64 = 1.4706289056333368;
/// Relative tolerance of the fibre-velocity Newton solve (on F_max).
const VELOCITY_TOLERANCE: f64 = 1e-12;
/// OpenSim's equilibrium tolerance (computeInitialFiberEquilibrium): 1e-8·F_max.
const EQUILIBRIUM_TOLERANCE: f64 = 1e-8;
/// OpenSim's equilibrium iteration limit.
const EQUILIBRIUM_ITERATIONS: usize = 200;

/// Why a Millard muscle cannot be built or brought to equilibrium.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MillardError {
    /// A curve parameter is out of range.
    #[error(transparent)]
    Curve(#[from] CurveError),
    /// A property has an unusable value.
    #[error("property {name} = {value}: {expected}")]
    Property {
        /// OpenSim property name.
        name: String,
        /// The value found.
        value: f64,
        /// What is allowed.
        expected: String,
    },
    /// The equilibrium iteration did not converge.
    #[error(
        "fibre equilibrium did not converge (force error {error_n:.3e} N after {iterations} iterations)"
    )]
    NoEquilibrium {
        /// Remaining force error, N.
        error_n: f64,
        /// Iterations made.
        iterations: usize,
    },
}

/// A Newton step of the fibre-velocity solve at most this long (in v_max) is the last one.
const LINEARIZED_STEP: f64 = 1e-7;

/// Newton steps from the warm start before the bracketed solve takes over.
const WARM_NEWTON_STEPS: usize = 6;

/// A normalized fibre velocity with its force–velocity multiplier and slope.
#[derive(Debug, Clone, Copy)]
struct FiberVelocity {
    normalized: f64,
    multiplier: f64,
    multiplier_slope: f64,
}

/// A Millard2012 equilibrium muscle.
#[derive(Debug, Clone)]
pub struct MillardMuscle {
    parameters: MuscleParameters,
    curves: Arc<MillardCurves>,
    pennation: FixedWidthPennation,
    fiber_damping: f64,
    minimum_activation: f64,
    minimum_fiber_length_m: f64,
    rigid_tendon: bool,
}

impl MillardMuscle {
    /// A muscle from its parameters and its OpenSim properties by name (`fiber_damping`,
    /// `minimum_activation`, `maximum_pennation_angle`, `ignore_tendon_compliance`, and the curve
    /// properties as `ActiveForceLengthCurve.min_norm_active_fiber_length` etc.); absent ones take
    /// OpenSim 4.6's defaults.
    pub fn new(
        parameters: MuscleParameters,
        properties: &BTreeMap<String, f64>,
    ) -> Result<Self, MillardError> {
        let get = |name: &str, default: f64| properties.get(name).copied().unwrap_or(default);
        let fiber_damping = get("fiber_damping", DEFAULT_FIBER_DAMPING);
        let minimum_activation = get("minimum_activation", DEFAULT_MINIMUM_ACTIVATION);
        let maximum_pennation = get("maximum_pennation_angle", DEFAULT_MAXIMUM_PENNATION_RAD);
        let check = |name: &str, value: f64, ok: bool, expected: &str| {
            if ok {
                Ok(())
            } else {
                Err(MillardError::Property {
                    name: name.into(),
                    value,
                    expected: expected.into(),
                })
            }
        };
        check(
            "fiber_damping",
            fiber_damping,
            fiber_damping.is_finite() && fiber_damping >= 0.0,
            "≥ 0",
        )?;
        check(
            "minimum_activation",
            minimum_activation,
            (0.0..1.0).contains(&minimum_activation),
            "in [0, 1)",
        )?;
        check(
            "maximum_pennation_angle",
            maximum_pennation,
            maximum_pennation > 0.0 && maximum_pennation <= std::f64::consts::FRAC_PI_2,
            "in (0, π/2]",
        )?;
        let rigid_tendon = get("ignore_tendon_compliance", 0.0) != 0.0;
        let curve_parameters = curve_parameters(properties)
            .adjusted_for(MillardFormulation::of_muscle(fiber_damping, rigid_tendon));
        let curves = MillardCurves::shared(&curve_parameters)?;
        let pennation = FixedWidthPennation::new(
            parameters.optimal_fiber_length_m,
            parameters.pennation_angle_at_optimal_rad,
            maximum_pennation,
        );
        let minimum_fiber_length_m = pennation
            .minimum_fiber_length_m()
            .max(
                curve_parameters
                    .active_force_length
                    .min_norm_active_fiber_length
                    * parameters.optimal_fiber_length_m,
            )
            .max(SIGNIFICANT_REAL);
        Ok(Self {
            parameters,
            curves,
            pennation,
            fiber_damping,
            minimum_activation,
            minimum_fiber_length_m,
            rigid_tendon,
        })
    }

    /// The muscle's parameters.
    pub fn parameters(&self) -> &MuscleParameters {
        &self.parameters
    }

    /// Whether the tendon is rigid (then the fibre length is not a state).
    pub fn rigid_tendon(&self) -> bool {
        self.rigid_tendon
    }

    /// Shortest fibre length, m: the larger of the pennation model's and the active
    /// force–length curve's minimum.
    pub fn minimum_fiber_length_m(&self) -> f64 {
        self.minimum_fiber_length_m
    }

    fn normalized_velocity_scale(&self) -> f64 {
        self.parameters.optimal_fiber_length_m * self.parameters.max_contraction_velocity_lopt_per_s
    }

    /// Fibre and tendon for activation `a` (clamped to [a_min, 1]), fibre-length state
    /// `fiber_length_m` (ignored with a rigid tendon) and the path motion.
    pub fn contraction(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
    ) -> Contraction {
        self.contraction_and_slope(activation, fiber_length_m, path)
            .0
    }

    /// [`Self::contraction`] and the partial derivatives of the fibre velocity, for linearly
    /// implicit integration.
    pub fn contraction_and_slope(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
    ) -> (Contraction, FiberVelocitySlopes) {
        self.contraction_from_guess(activation, fiber_length_m, path, 0.0)
    }

    /// [`Self::contraction_and_slope`], with the fibre-velocity solve started from the
    /// normalized velocity `guess` (the previous evaluation's, when the state moved little):
    /// the result is the same to the solver's tolerance, 1e-12·F_max in force.
    pub fn contraction_from_guess(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
        guess: f64,
    ) -> (Contraction, FiberVelocitySlopes) {
        let p = &self.parameters;
        let (f_max, l_opt, l_s) = (
            p.max_isometric_force_n,
            p.optimal_fiber_length_m,
            p.tendon_slack_length_m,
        );
        let a = activation.clamp(self.minimum_activation, 1.0);
        let fiber_length = if self.rigid_tendon {
            self.pennation.fiber_length(path.length_m, l_s)
        } else {
            fiber_length_m
        }
        .max(self.minimum_fiber_length_m);
        let pennation = self.pennation.geometry(fiber_length);
        let (alpha, sin_alpha, cos_alpha) = (pennation.angle_rad, pennation.sin, pennation.cos);
        let tendon_length = path.length_m - fiber_length * cos_alpha;
        let norm_length = fiber_length / l_opt;
        let (f_l, f_l_slope) = self.curves.active_force_length.value_and_slope(norm_length);
        let (f_pe, f_pe_slope) = self.curves.fiber_force_length.value_and_slope(norm_length);
        let velocity_scale = self.normalized_velocity_scale();
        let (velocity, tendon_norm_force, tendon_norm_stiffness) =
            self.fiber_velocity(a * f_l, f_pe, tendon_length, cos_alpha, path, guess);
        let mut norm_velocity = velocity.normalized;
        let clamped = fiber_length <= self.minimum_fiber_length_m && norm_velocity <= 0.0;
        let mut out = Contraction {
            fiber_length_m: fiber_length,
            pennation_angle_rad: alpha,
            tendon_length_m: tendon_length,
            normalized_fiber_length: norm_length,
            force_length_multiplier: f_l,
            clamped,
            ..Contraction::default()
        };
        let mut slopes = FiberVelocitySlopes::default();
        if clamped {
            norm_velocity = 0.0;
            out.force_velocity_multiplier = 1.0;
        } else {
            let (f_v, f_v_slope) = (velocity.multiplier, velocity.multiplier_slope);
            let active = f_max * a * f_l * f_v;
            let mut passive = f_max * (f_pe + self.fiber_damping * norm_velocity);
            let mut fiber = active + passive;
            if self.rigid_tendon && fiber < 0.0 {
                fiber = 0.0;
                passive = -active;
            }
            out.force_velocity_multiplier = f_v;
            out.active_fiber_force_n = active;
            out.passive_fiber_force_n = passive;
            out.fiber_force_n = fiber;
            if !self.rigid_tendon {
                // err(l, L, ṽ) = F_M·cos α − F_T(L − l·cos α); dṽ/dx = −(∂err/∂x)/(∂err/∂ṽ).
                let d_alpha = self
                    .pennation
                    .angle_slope(fiber_length, cos_alpha, sin_alpha);
                let d_fiber = f_max * (a * f_l_slope * f_v + f_pe_slope) / l_opt;
                let d_along = d_fiber * cos_alpha - fiber * sin_alpha * d_alpha;
                let d_tendon_length = -(cos_alpha - fiber_length * sin_alpha * d_alpha);
                let tendon_stiffness = f_max * tendon_norm_stiffness / l_s;
                let d_tendon = tendon_stiffness * d_tendon_length;
                let d_velocity = f_max * (a * f_l * f_v_slope + self.fiber_damping) * cos_alpha;
                if d_velocity > SIGNIFICANT_REAL {
                    slopes = FiberVelocitySlopes {
                        per_fiber_length: -(d_along - d_tendon) / d_velocity * velocity_scale,
                        per_path_length: tendon_stiffness / d_velocity * velocity_scale,
                    };
                }
            }
        }
        out.normalized_fiber_velocity = norm_velocity;
        out.fiber_velocity_m_per_s = norm_velocity * velocity_scale;
        out.tendon_force_n = if self.rigid_tendon {
            out.fiber_force_n * cos_alpha
        } else {
            f_max * tendon_norm_force
        };
        (out, slopes)
    }

    /// The fibre velocity, with the tendon's normalized force and stiffness (0 with a rigid
    /// tendon): a rigid tendon's fibre follows the path (at rest while the tendon is slack);
    /// an elastic tendon's fibre moves at the velocity that balances fibre and tendon force
    /// along the tendon, given the activated force–length multiplier a·f_L, the passive
    /// multiplier f_PE, the tendon length (m) and cos α.
    fn fiber_velocity(
        &self,
        activated_force_length: f64,
        f_pe: f64,
        tendon_length: f64,
        cos_alpha: f64,
        path: PathMotion,
        guess: f64,
    ) -> (FiberVelocity, f64, f64) {
        let l_s = self.parameters.tendon_slack_length_m;
        if self.rigid_tendon {
            let v = if tendon_length < l_s - SIGNIFICANT_REAL {
                0.0
            } else {
                path.lengthening_speed_m_per_s * cos_alpha / self.normalized_velocity_scale()
            };
            (self.force_velocity_at(v), 0.0, 0.0)
        } else {
            let (f_t, f_t_slope) = self
                .curves
                .tendon_force_length
                .value_and_slope(tendon_length / l_s);
            (
                self.equilibrium_velocity(
                    activated_force_length,
                    f_t / cos_alpha.max(SIGNIFICANT_REAL) - f_pe,
                    guess,
                ),
                f_t,
                f_t_slope,
            )
        }
    }

    fn force_velocity_at(&self, normalized: f64) -> FiberVelocity {
        let (multiplier, multiplier_slope) = self.curves.force_velocity.value_and_slope(normalized);
        FiberVelocity {
            normalized,
            multiplier,
            multiplier_slope,
        }
    }

    /// ṽ solving `g·f_V(ṽ) + β·ṽ = target` with g = a·f_L and target = f_T/cos α − f_PE (forces
    /// in F_max): Newton's method from `guess`, which converges in one or two steps from the
    /// previous state's velocity; if it has not converged after a few steps, Newton's method
    /// with a bisection safeguard on a bracket (the left side increases strictly, β > 0).
    fn equilibrium_velocity(&self, g: f64, target: f64, guess: f64) -> FiberVelocity {
        let beta = self.fiber_damping;
        let residual = |fv: &FiberVelocity| g * fv.multiplier + beta * fv.normalized - target;
        let slope = |fv: &FiberVelocity| g * fv.multiplier_slope + beta;
        let mut fv = self.force_velocity_at(if guess.is_finite() { guess } else { 0.0 });
        for _ in 0..WARM_NEWTON_STEPS {
            let r = residual(&fv);
            if r.abs() <= VELOCITY_TOLERANCE {
                return fv;
            }
            let step = -r / slope(&fv);
            if step.abs() <= LINEARIZED_STEP {
                // Newton converges quadratically: after this step the residual is of order
                // f_V''·step² ≤ 1e-13, below the tolerance, so f_V is extrapolated, not
                // evaluated again.
                return FiberVelocity {
                    normalized: fv.normalized + step,
                    multiplier: fv.multiplier + fv.multiplier_slope * step,
                    multiplier_slope: fv.multiplier_slope,
                };
            }
            fv = self.force_velocity_at(fv.normalized + step);
        }
        let (mut lo, mut hi) = (-1.0, 1.0);
        while residual(&self.force_velocity_at(lo)) > 0.0 {
            lo *= 2.0;
        }
        while residual(&self.force_velocity_at(hi)) < 0.0 {
            hi *= 2.0;
        }
        fv = self.force_velocity_at(fv.normalized.clamp(lo, hi));
        for _ in 0..60 {
            let r = residual(&fv);
            if r.abs() <= VELOCITY_TOLERANCE {
                break;
            }
            if r > 0.0 {
                hi = fv.normalized
            } else {
                lo = fv.normalized
            }
            let newton = fv.normalized - r / slope(&fv);
            let v = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            fv = self.force_velocity_at(v);
        }
        fv
    }

    /// The fibre length at static equilibrium (fibre and tendon velocity zero) for activation `a`
    /// and path length, as OpenSim 4.6's `equilibrateMuscles` computes it
    /// (`computeFiberEquilibrium(s, false)` → `estimateMuscleFiberState` with a static solution):
    /// Newton on the force balance with step halving, from a tendon at 1.01·l_s, tolerance
    /// 1e-8·F_max, fibre length kept at or above its minimum; the minimum fibre length when the
    /// fibre ends against that bound. With a rigid tendon, the fibre length the path implies. The
    /// path's lengthening speed is not used. Where two balances exist (a slack tendon balances a
    /// fibre at its minimum too) this finds the one OpenSim finds.
    pub fn equilibrium_fiber_length(
        &self,
        activation: f64,
        path: PathMotion,
    ) -> Result<f64, MillardError> {
        let p = &self.parameters;
        let (f_max, l_opt, l_s) = (
            p.max_isometric_force_n,
            p.optimal_fiber_length_m,
            p.tendon_slack_length_m,
        );
        if self.rigid_tendon {
            return Ok(self
                .pennation
                .fiber_length(path.length_m, l_s)
                .max(self.minimum_fiber_length_m));
        }
        let a = activation.clamp(self.minimum_activation, 1.0);
        let minimum = self.minimum_fiber_length_m;
        let tolerance = (EQUILIBRIUM_TOLERANCE * f_max).max(10.0 * SIGNIFICANT_REAL);
        // Force error F_M·cos α − F_T and its derivative along l_M, at zero fibre velocity.
        let balance = |lce: f64| {
            let pennation = self.pennation.geometry(lce);
            let (sin_alpha, cos_alpha) = (pennation.sin, pennation.cos);
            let tendon_length = path.length_m - lce * cos_alpha;
            let norm_length = lce / l_opt;
            let (f_l, f_l_slope) = self.curves.active_force_length.value_and_slope(norm_length);
            let (f_pe, f_pe_slope) = self.curves.fiber_force_length.value_and_slope(norm_length);
            let (f_t, f_t_slope) = self
                .curves
                .tendon_force_length
                .value_and_slope(tendon_length / l_s);
            let fiber = f_max * (a * f_l + f_pe);
            let error = fiber * cos_alpha - f_max * f_t;
            let d_alpha = self.pennation.angle_slope(lce, cos_alpha, sin_alpha);
            let d_fiber = f_max * (a * f_l_slope + f_pe_slope) / l_opt;
            let d_along = d_fiber * cos_alpha - fiber * sin_alpha * d_alpha;
            let along_per_length = cos_alpha - lce * sin_alpha * d_alpha;
            (error, d_along + f_t_slope * f_max / l_s * along_per_length)
        };
        let mut lce = self
            .pennation
            .fiber_length(path.length_m, 1.01 * l_s)
            .max(minimum);
        let (mut error, mut slope) = balance(lce);
        let (mut previous_error, mut previous_lce) = (error, lce);
        let mut iterations = 0;
        while error.abs() > tolerance && iterations < EQUILIBRIUM_ITERATIONS {
            let mut h = 1.0;
            while error.abs() >= previous_error.abs() {
                let delta = -h * previous_error / slope;
                if delta.abs() > SIGNIFICANT_REAL {
                    lce = previous_lce + delta;
                } else {
                    // Stagnated: step back the other way by √ε and stop halving.
                    lce = previous_lce
                        - delta.signum()
                            * f64::EPSILON.sqrt()
                            * if delta == 0.0 { 0.0 } else { 1.0 };
                    h = 0.0;
                }
                lce = lce.max(minimum);
                error = balance(lce).0;
                if h <= f64::EPSILON.sqrt() {
                    break;
                }
                h *= 0.5;
            }
            previous_error = error;
            previous_lce = lce;
            slope = balance(lce).1;
            iterations += 1;
        }
        if error.abs() < tolerance || lce <= minimum {
            Ok(lce
                .max(minimum)
                .min(if lce <= minimum { minimum } else { lce }))
        } else {
            Err(MillardError::NoEquilibrium {
                error_n: error,
                iterations,
            })
        }
    }
}

/// The curve parameters of a muscle: OpenSim 4.6's defaults, overridden by the curve properties
/// a model file gives (`ActiveForceLengthCurve.<property>` etc., as the importer names them).
/// As in OpenSim, the passive and tendon curves derive their optional properties from the strain
/// unless the file sets them.
fn curve_parameters(properties: &BTreeMap<String, f64>) -> MillardCurveParameters {
    let get = |curve: &str, property: &str| properties.get(&format!("{curve}.{property}")).copied();
    let mut p = MillardCurveParameters::default();
    let afl = &mut p.active_force_length;
    for (property, field) in [
        (
            "min_norm_active_fiber_length",
            &mut afl.min_norm_active_fiber_length,
        ),
        (
            "transition_norm_fiber_length",
            &mut afl.transition_norm_fiber_length,
        ),
        (
            "max_norm_active_fiber_length",
            &mut afl.max_norm_active_fiber_length,
        ),
        ("shallow_ascending_slope", &mut afl.shallow_ascending_slope),
        ("minimum_value", &mut afl.minimum_value),
    ] {
        if let Some(value) = get("ActiveForceLengthCurve", property) {
            *field = value;
        }
    }
    let fv = &mut p.force_velocity;
    for (property, field) in [
        ("concentric_slope_at_vmax", &mut fv.concentric_slope_at_vmax),
        (
            "concentric_slope_near_vmax",
            &mut fv.concentric_slope_near_vmax,
        ),
        ("isometric_slope", &mut fv.isometric_slope),
        ("eccentric_slope_at_vmax", &mut fv.eccentric_slope_at_vmax),
        (
            "eccentric_slope_near_vmax",
            &mut fv.eccentric_slope_near_vmax,
        ),
        (
            "max_eccentric_velocity_force_multiplier",
            &mut fv.max_eccentric_velocity_force_multiplier,
        ),
        ("concentric_curviness", &mut fv.concentric_curviness),
        ("eccentric_curviness", &mut fv.eccentric_curviness),
    ] {
        if let Some(value) = get("ForceVelocityCurve", property) {
            *field = value;
        }
    }
    p.fiber_force_length = fiber_force_length_parameters(properties);
    p.tendon_force_length = tendon_force_length_parameters(properties);
    p
}

/// The passive fibre force–length curve's parameters: derived from the strains the file gives
/// (OpenSim's defaults otherwise), then overridden by its other properties.
fn fiber_force_length_parameters(properties: &BTreeMap<String, f64>) -> FiberForceLengthParameters {
    let get = |property: &str| {
        properties
            .get(&format!("FiberForceLengthCurve.{property}"))
            .copied()
    };
    let fpe_default = FiberForceLengthParameters::default();
    let mut fpe = FiberForceLengthParameters::from_strains(
        get("strain_at_zero_force").unwrap_or(fpe_default.strain_at_zero_force),
        get("strain_at_one_norm_force").unwrap_or(fpe_default.strain_at_one_norm_force),
    );
    for (property, field) in [
        ("stiffness_at_low_force", &mut fpe.stiffness_at_low_force),
        (
            "stiffness_at_one_norm_force",
            &mut fpe.stiffness_at_one_norm_force,
        ),
        ("curviness", &mut fpe.curviness),
    ] {
        if let Some(value) = get(property) {
            *field = value;
        }
    }
    fpe
}

/// The tendon force–length curve's parameters: derived from the strain at one normalized force
/// the file gives (OpenSim's default otherwise), then overridden by its other properties.
fn tendon_force_length_parameters(
    properties: &BTreeMap<String, f64>,
) -> TendonForceLengthParameters {
    let get = |property: &str| {
        properties
            .get(&format!("TendonForceLengthCurve.{property}"))
            .copied()
    };
    let tendon_default = TendonForceLengthParameters::default();
    let mut tendon = TendonForceLengthParameters::from_strain(
        get("strain_at_one_norm_force").unwrap_or(tendon_default.strain_at_one_norm_force),
    );
    for (property, field) in [
        (
            "stiffness_at_one_norm_force",
            &mut tendon.stiffness_at_one_norm_force,
        ),
        ("norm_force_at_toe_end", &mut tendon.norm_force_at_toe_end),
        ("curviness", &mut tendon.curviness),
    ] {
        if let Some(value) = get(property) {
            *field = value;
        }
    }
    tendon
}
