//! OpenSim 4.6's `Thelen2003Muscle`: a Hill-type muscle with a compliant tendon whose state is
//! the fibre length.
//!
//! Source: opensim-org/opensim-core, `OpenSim/Actuators/Thelen2003Muscle.cpp`,
//! `MuscleFixedWidthPennationModel.cpp` and `MuscleFirstOrderActivationDynamicModel.cpp` \[OSC\]
//! (Apache-2.0), after D. G. Thelen, "Adjustment of muscle mechanics model parameters to
//! simulate dynamic contractions in older adults", J. Biomech. Eng. 125:70–77, 2003, with
//! Millard's changes in OpenSim. Notation: l̃ = l_M/l_opt, ε = l_T/l_s − 1, everything else SI.
//!
//! **Curves** (all normalized by F_max):
//! - active force–length f_L = exp(−(l̃ − 1)²/γ), γ = `KshapeActive`;
//! - passive force–length f_PE = (e^{k_PE(l̃ − 1)/ε₀} − 1)/(e^{k_PE} − 1) for l̃ > 1, else 0
//!   (k_PE = `KshapePassive`, ε₀ = `FmaxMuscleStrain`);
//! - tendon f_T = F_toe/(e^{k_toe} − 1)·(e^{k_toe·ε/ε_toe} − 1) for 0 < ε ≤ ε_toe, and
//!   k_lin·(ε − ε_toe) + F_toe above, with k_toe = 3, F_toe = 0.33 and the exact values
//!   ε_toe = 99ε_T·e³/(166e³ − 67) and k_lin = 0.67/(ε_T − ε_toe) that OpenSim derives from
//!   ε_T = `FmaxTendonStrain` (Thelen's paper rounds ε_toe to 0.609ε_T); 0 for ε ≤ 0;
//! - force–velocity, inverted: with F = a·f_L·f_V, Thelen's eqs. 6–7 give
//!   ṽ = (0.25 + 0.75a)(F − a·f_L)/b, b = a·f_L + F/A_f when shortening (F ≤ a·f_L) and
//!   b = (2 + 2/A_f)(a·f_L·F_len − F)/(F_len − 1) when lengthening (A_f = `Af`,
//!   F_len = `Flen`); outside 0 < F < θ·a·f_L·F_len (θ = `fv_linear_extrap_threshold`) the
//!   relation continues as its tangent at F = 0 or at F = θ·a·f_L·F_len.
//!
//! **Pennation** (fixed-width parallelogram): the height h = l_opt·sin α_opt stays constant, so
//! α = asin(h/l_M), limited to α_max = `maximum_pennation_angle`; the fibre length is clamped to
//! l_min = h/sin α_max (OpenSim 4.6: 0 for an unpennated muscle, whose fibre may then reach zero
//! length; 1 % of l_opt only when α_max = 0).
//!
//! **Fibre velocity.** The model is an equilibrium model solved for the velocity: the tendon
//! length l_T = L − l_M·cos α gives the tendon force, the fibre carries f_T/cos α, so
//! a·f_L·f_V = f_T/cos α − f_PE and the inverted force–velocity relation gives dl_M/dt =
//! ṽ·v_max·l_opt. A fibre at (or below) l_min that would shorten is held: its velocity is 0,
//! f_V = 1 and OpenSim reports zero active and total fibre force (`isFiberStateClamped`).
//!
//! **Departure from OpenSim 4.6, at unphysical lengths only.** OpenSim divides by a·f_L
//! without a guard (the checks of its 3.x code are commented out in 4.6); where f_L underflows to
//! 0 (|l̃ − 1| > 18.3 for γ = 0.45; measured: l̃ = 25 gives NaN velocity and fibre forces) it
//! returns NaN. Here f_L is floored at [`f64::MIN_POSITIVE`] in the velocity and fibre forces.
//! That changes results only where f_L < 2.2e-308 (|l̃ − 1| > 17.8), where OpenSim's velocity
//! already overflows or is NaN, and gives infinite (not NaN) velocity, active and total fibre
//! force there; the reported multiplier f_L stays OpenSim's.

use std::collections::BTreeMap;

use thiserror::Error;

use super::{Contraction, MuscleParameters, PathMotion};

/// SimTK's `Eps`: the machine epsilon of f64.
const EPS: f64 = f64::EPSILON;
/// SimTK's `SqrtEps` = √Eps = 2⁻²⁶.
const SQRT_EPS: f64 = 1.490_116_119_384_765_6e-8;
/// SimTK's `SignificantReal` = Eps^0.875 (`SimTKcommon/Scalar/include/SimTKcommon/internal/
/// NTraits.h`, `getSignificant`).
const SIGNIFICANT_REAL: f64 = 2.009_718_347_115_232_2e-14;

/// Thelen's toe-region shape factor k_toe (`Thelen2003Muscle::calcfse`).
const TOE_SHAPE: f64 = 3.0;
/// Normalized tendon force at the end of the toe region F_toe (`Thelen2003Muscle::calcfse`).
const TOE_FORCE: f64 = 33.0 / 100.0;

/// Newton iterations of the equilibrium solve (`computeInitialFiberEquilibrium`, `maxIter`).
const EQUILIBRIUM_ITERATIONS: usize = 20;
/// Newton iterations of the force–velocity inverse in the equilibrium solve (`initMuscleState`
/// calls `calcfvInv` with 100).
const FV_INVERSE_ITERATIONS: usize = 100;
/// Equilibrium tolerance relative to F_max (`computeInitialFiberEquilibrium`: 1e-8·F_max N, at
/// least 10·SignificantReal).
const EQUILIBRIUM_TOLERANCE_PER_FMAX: f64 = 1e-8;
/// Initial tendon length of the equilibrium solve, tendon slack lengths (`initMuscleState`).
const EQUILIBRIUM_INITIAL_TENDON_LENGTH: f64 = 1.01;

/// OpenSim 4.6 default of `FmaxTendonStrain`, tendon strain at F_max
/// (`Thelen2003Muscle::constructProperties`; 0.033 in OpenSim 3.x).
pub const DEFAULT_FMAX_TENDON_STRAIN: f64 = 0.04;
/// OpenSim 4.6 default of `FmaxMuscleStrain`, passive fibre strain at F_max
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_FMAX_MUSCLE_STRAIN: f64 = 0.6;
/// OpenSim 4.6 default of `KshapeActive`, the active force–length shape factor γ
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_KSHAPE_ACTIVE: f64 = 0.45;
/// OpenSim 4.6 default of `KshapePassive`, the passive force–length exponential shape factor
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_KSHAPE_PASSIVE: f64 = 5.0;
/// OpenSim 4.6 default of `Af`, the force–velocity shape factor
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_AF: f64 = 0.25;
/// OpenSim 4.6 default of `Flen`, the maximum normalized lengthening force
/// (`Thelen2003Muscle::constructProperties`; 1.8 in OpenSim 3.x).
pub const DEFAULT_FLEN: f64 = 1.4;
/// OpenSim 4.6 default of `fv_linear_extrap_threshold`, the fraction of a·f_L·F_len beyond
/// which the force–velocity relation is extrapolated linearly
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_FV_LINEAR_EXTRAP_THRESHOLD: f64 = 0.95;
/// OpenSim 4.6 default of `minimum_activation` (`Thelen2003Muscle::constructProperties`; also
/// the least value it accepts).
pub const DEFAULT_MINIMUM_ACTIVATION: f64 = 0.01;
/// OpenSim 4.6 default of `maximum_pennation_angle`, acos(0.1) ≈ 84.3°, rad
/// (`Thelen2003Muscle::constructProperties`).
pub const DEFAULT_MAXIMUM_PENNATION_ANGLE_RAD: f64 = 1.470_628_905_633_336_8;

/// Why a Thelen muscle cannot be built or brought to equilibrium.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ThelenError {
    /// A parameter or property is out of the range OpenSim accepts (or not finite).
    #[error("{name} = {value} is invalid: {requirement}")]
    InvalidProperty {
        /// OpenSim property name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What OpenSim requires of it.
        requirement: &'static str,
    },
    /// A flag OpenSim 4.6 refuses for this muscle (`ActivationFiberLengthMuscle` throws "flag is
    /// not currently implemented").
    #[error("{0} is set, which OpenSim 4.6 does not implement for Thelen2003Muscle")]
    Unsupported(&'static str),
    /// Activation or path motion is not a finite number.
    #[error(
        "equilibrium needs finite inputs: activation {activation}, path length {length_m} m, \
         lengthening speed {speed_m_per_s} m/s"
    )]
    NonFiniteInput {
        /// Activation given.
        activation: f64,
        /// Path length, m.
        length_m: f64,
        /// Path lengthening speed, m/s.
        speed_m_per_s: f64,
    },
    /// The Newton iteration on the fibre length did not reach the tolerance.
    #[error(
        "no equilibrium fibre length after {iterations} Newton iterations: force error \
         {error_n} N exceeds {tolerance_n} N (activation {activation}, last fibre length \
         {fiber_length_m} m)"
    )]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Fibre force along the tendon minus tendon force at the last iterate, N.
        error_n: f64,
        /// Tolerance, N.
        tolerance_n: f64,
        /// Clamped activation used.
        activation: f64,
        /// Last fibre length, m.
        fiber_length_m: f64,
    },
    /// OpenSim's inverse of the force–velocity relation (`calcfvInv`) did not converge while
    /// sharing the path speed between fibre and tendon.
    #[error(
        "the force-velocity inverse did not converge for activation {activation}, f_L \
         {force_length_multiplier} and normalized fibre velocity {normalized_velocity}"
    )]
    ForceVelocityInverse {
        /// Clamped activation.
        activation: f64,
        /// Active force–length multiplier.
        force_length_multiplier: f64,
        /// Normalized fibre velocity sought.
        normalized_velocity: f64,
    },
}

/// OpenSim 4.6's `Thelen2003Muscle` for one muscle: parameters, properties and the quantities
/// OpenSim derives from them once.
#[derive(Debug, Clone, PartialEq)]
pub struct ThelenMuscle {
    parameters: MuscleParameters,
    /// Active force–length shape factor γ.
    kshape_active: f64,
    /// Passive force–length shape factor k_PE.
    kshape_passive: f64,
    /// Passive fibre strain at F_max ε₀.
    fmax_muscle_strain: f64,
    /// e^{k_PE} − 1.
    passive_denominator: f64,
    /// Tendon strain at the end of the toe region ε_toe.
    toe_strain: f64,
    /// F_toe/(e^{k_toe} − 1).
    toe_scale: f64,
    /// Normalized tendon stiffness above the toe k_lin.
    linear_stiffness: f64,
    /// Force–velocity shape factor A_f.
    af: f64,
    /// Maximum normalized lengthening force F_len.
    flen: f64,
    /// Linear extrapolation threshold θ.
    fv_threshold: f64,
    /// Lower bound of activation.
    minimum_activation: f64,
    /// Maximum pennation angle α_max, rad.
    maximum_pennation_rad: f64,
    /// sin α_max.
    maximum_sin_pennation: f64,
    /// Parallelogram height h = l_opt·sin α_opt, m.
    parallelogram_height_m: f64,
    /// Minimum fibre length l_min, m.
    minimum_fiber_length_m: f64,
    /// l_min·cos α_max, m.
    minimum_fiber_length_along_tendon_m: f64,
}

/// The `Thelen2003Muscle` properties that shape its curves, by OpenSim name, with OpenSim 4.6's
/// defaults for absent ones.
#[derive(Debug, Clone, Copy)]
struct ThelenProperties {
    /// `FmaxTendonStrain` ε₀ᵀ.
    fmax_tendon_strain: f64,
    /// `FmaxMuscleStrain` ε₀ᴹ.
    fmax_muscle_strain: f64,
    /// `KshapeActive` γ.
    kshape_active: f64,
    /// `KshapePassive` k_PE.
    kshape_passive: f64,
    /// `Af`.
    af: f64,
    /// `Flen`.
    flen: f64,
    /// `fv_linear_extrap_threshold` θ.
    fv_threshold: f64,
    /// `maximum_pennation_angle` α_max, rad.
    maximum_pennation_rad: f64,
    /// `minimum_activation`.
    minimum_activation: f64,
}

impl ThelenProperties {
    /// Reads the properties by OpenSim name; refuses the flags OpenSim 4.6 does not implement.
    fn read(properties: &BTreeMap<String, f64>) -> Result<Self, ThelenError> {
        for flag in ["ignore_tendon_compliance", "ignore_activation_dynamics"] {
            if properties.get(flag).is_some_and(|&v| v != 0.0) {
                return Err(ThelenError::Unsupported(flag));
            }
        }
        let property = |name: &str, default: f64| properties.get(name).copied().unwrap_or(default);
        Ok(Self {
            fmax_tendon_strain: property("FmaxTendonStrain", DEFAULT_FMAX_TENDON_STRAIN),
            fmax_muscle_strain: property("FmaxMuscleStrain", DEFAULT_FMAX_MUSCLE_STRAIN),
            kshape_active: property("KshapeActive", DEFAULT_KSHAPE_ACTIVE),
            kshape_passive: property("KshapePassive", DEFAULT_KSHAPE_PASSIVE),
            af: property("Af", DEFAULT_AF),
            flen: property("Flen", DEFAULT_FLEN),
            fv_threshold: property(
                "fv_linear_extrap_threshold",
                DEFAULT_FV_LINEAR_EXTRAP_THRESHOLD,
            ),
            maximum_pennation_rad: property(
                "maximum_pennation_angle",
                DEFAULT_MAXIMUM_PENNATION_ANGLE_RAD,
            ),
            minimum_activation: property("minimum_activation", DEFAULT_MINIMUM_ACTIVATION),
        })
    }

    /// OpenSim's checks of the properties (`extendFinalizeFromProperties` of the muscle and its
    /// pennation model), each value also finite.
    fn check(&self) -> Result<(), ThelenError> {
        let half_pi = std::f64::consts::FRAC_PI_2;
        let positive = "must be greater than zero";
        let Self {
            fmax_tendon_strain,
            fmax_muscle_strain,
            kshape_active,
            kshape_passive,
            af,
            flen,
            fv_threshold,
            maximum_pennation_rad,
            minimum_activation,
        } = *self;
        require(&[
            (
                "FmaxTendonStrain",
                fmax_tendon_strain,
                fmax_tendon_strain > 0.0,
                positive,
            ),
            (
                "FmaxMuscleStrain",
                fmax_muscle_strain,
                fmax_muscle_strain > 0.0,
                positive,
            ),
            ("KshapeActive", kshape_active, kshape_active > 0.0, positive),
            (
                "KshapePassive",
                kshape_passive,
                kshape_passive > 0.0,
                positive,
            ),
            ("Af", af, af > 0.0, positive),
            ("Flen", flen, flen > 1.0, "must be greater than 1"),
            (
                "fv_linear_extrap_threshold",
                fv_threshold,
                fv_threshold > 1.0 / flen,
                "must be greater than 1/Flen",
            ),
            (
                "minimum_activation",
                minimum_activation,
                (0.01..1.0 - SIGNIFICANT_REAL).contains(&minimum_activation),
                "must be in [0.01, 1)",
            ),
            (
                "maximum_pennation_angle",
                maximum_pennation_rad,
                (0.0..=half_pi).contains(&maximum_pennation_rad),
                "must be in [0, pi/2]",
            ),
        ])
    }
}

/// OpenSim's checks of the `Muscle` parameters: F_max, l_opt, l_s and v_max > 0, α_opt in
/// [0, π/2) rad, each also finite.
fn check_parameters(p: &MuscleParameters) -> Result<(), ThelenError> {
    let alpha_opt = p.pennation_angle_at_optimal_rad;
    let positive = "must be greater than zero";
    require(&[
        (
            "max_isometric_force",
            p.max_isometric_force_n,
            p.max_isometric_force_n > 0.0,
            positive,
        ),
        (
            "optimal_fiber_length",
            p.optimal_fiber_length_m,
            p.optimal_fiber_length_m > 0.0,
            positive,
        ),
        (
            "tendon_slack_length",
            p.tendon_slack_length_m,
            p.tendon_slack_length_m > 0.0,
            positive,
        ),
        (
            "max_contraction_velocity",
            p.max_contraction_velocity_lopt_per_s,
            p.max_contraction_velocity_lopt_per_s > 0.0,
            positive,
        ),
        (
            "pennation_angle_at_optimal",
            alpha_opt,
            (0.0..=std::f64::consts::FRAC_PI_2 - SIGNIFICANT_REAL).contains(&alpha_opt),
            "must be in [0, pi/2)",
        ),
    ])
}

/// The first of `checks` (OpenSim name, value, whether OpenSim accepts it, what it requires)
/// that fails, or whose value is not finite, as an error.
fn require(checks: &[(&'static str, f64, bool, &'static str)]) -> Result<(), ThelenError> {
    for &(name, value, ok, requirement) in checks {
        if !(ok && value.is_finite()) {
            return Err(ThelenError::InvalidProperty {
                name,
                value,
                requirement,
            });
        }
    }
    Ok(())
}

/// The fibre–tendon quantities of one iterate of OpenSim's `initMuscleState`.
#[derive(Debug, Clone, Copy, Default)]
struct Iterate {
    lce: f64,
    phi: f64,
    cosphi: f64,
    tl: f64,
    lce_n: f64,
    tl_n: f64,
    fse: f64,
    fal: f64,
    fpe: f64,
    fv: f64,
    fm: f64,
    ferr: f64,
    dfmat_dlce: f64,
    dfmat_dlceat: f64,
    dft_dtl: f64,
    dft_dlce: f64,
}

/// SimTK's `sign`: −1, 0 or 1 (0 for NaN).
fn simtk_sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl ThelenMuscle {
    /// Builds the muscle from its `Muscle` parameters and its `Thelen2003Muscle` properties by
    /// OpenSim name, as read from a model file: `FmaxTendonStrain`, `FmaxMuscleStrain`,
    /// `KshapeActive`, `KshapePassive`, `Af`, `Flen`, `fv_linear_extrap_threshold`,
    /// `maximum_pennation_angle` (rad) and `minimum_activation`; absent ones take OpenSim 4.6's
    /// defaults (the `DEFAULT_*` constants of this module). Other names (activation time
    /// constants, `default_activation`, …) do not concern the contraction and are ignored, but
    /// `ignore_tendon_compliance` or `ignore_activation_dynamics` set to a non-zero value is
    /// refused, as OpenSim 4.6 refuses it.
    ///
    /// Checks are OpenSim's (`extendFinalizeFromProperties` of the muscle and its pennation
    /// model): every property positive, `Flen` > 1, the threshold > 1/`Flen`, minimum activation
    /// in [0.01, 1), α_opt in [0, π/2), α_max in [0, π/2]; in addition every value must be
    /// finite and F_max, l_opt, l_s and v_max positive.
    pub fn new(
        parameters: MuscleParameters,
        properties: &BTreeMap<String, f64>,
    ) -> Result<Self, ThelenError> {
        let properties = ThelenProperties::read(properties)?;
        check_parameters(&parameters)?;
        properties.check()?;
        let ThelenProperties {
            fmax_tendon_strain,
            fmax_muscle_strain,
            kshape_active,
            kshape_passive,
            af,
            flen,
            fv_threshold,
            maximum_pennation_rad,
            minimum_activation,
        } = properties;
        let p = parameters;
        let alpha_opt = p.pennation_angle_at_optimal_rad;
        // Thelen2003Muscle::calcfse, as OpenSim writes it (the exact forms of Thelen's rounded
        // 0.609·e0 and 1.712/e0).
        let e3 = TOE_SHAPE.exp();
        let toe_strain = (99.0 * fmax_tendon_strain * e3) / (166.0 * e3 - 67.0);
        let linear_stiffness = (67.0 / 100.0) / (fmax_tendon_strain - toe_strain);

        // MuscleFixedWidthPennationModel::extendFinalizeFromProperties.
        let parallelogram_height_m = p.optimal_fiber_length_m * alpha_opt.sin();
        let maximum_sin_pennation = maximum_pennation_rad.sin();
        let minimum_fiber_length_m = if maximum_pennation_rad > SIGNIFICANT_REAL {
            parallelogram_height_m / maximum_sin_pennation
        } else {
            p.optimal_fiber_length_m * 0.01
        };
        Ok(Self {
            parameters,
            kshape_active,
            kshape_passive,
            fmax_muscle_strain,
            passive_denominator: kshape_passive.exp() - 1.0,
            toe_strain,
            toe_scale: TOE_FORCE / (e3 - 1.0),
            linear_stiffness,
            af,
            flen,
            fv_threshold,
            minimum_activation,
            maximum_pennation_rad,
            maximum_sin_pennation,
            parallelogram_height_m,
            minimum_fiber_length_m,
            minimum_fiber_length_along_tendon_m: minimum_fiber_length_m
                * maximum_pennation_rad.cos(),
        })
    }

    /// The muscle's parameters.
    pub fn parameters(&self) -> &MuscleParameters {
        &self.parameters
    }

    /// The minimum fibre length l_min = l_opt·sin α_opt / sin α_max (0 for an unpennated
    /// muscle), m (OpenSim `getMinimumFiberLength`).
    pub fn minimum_fiber_length_m(&self) -> f64 {
        self.minimum_fiber_length_m
    }

    /// Activation clamped to [minimum activation, 1] (`clampActivation`; NaN stays NaN).
    fn clamp_activation(&self, activation: f64) -> f64 {
        activation.clamp(self.minimum_activation, 1.0)
    }

    /// Pennation angle of a fibre of length `lce` (`MuscleFixedWidthPennationModel::
    /// calcPennationAngle`), rad.
    fn pennation(&self, lce: f64) -> f64 {
        if self.parameters.pennation_angle_at_optimal_rad > EPS {
            if lce > self.minimum_fiber_length_m {
                let sin_phi = self.parallelogram_height_m / lce;
                if sin_phi < self.maximum_sin_pennation {
                    sin_phi.asin()
                } else {
                    self.maximum_pennation_rad
                }
            } else {
                self.maximum_pennation_rad
            }
        } else {
            0.0
        }
    }

    /// Active force–length multiplier f_L (`calcfal`).
    fn fal(&self, lce_n: f64) -> f64 {
        let x = (lce_n - 1.0) * (lce_n - 1.0);
        (-x / self.kshape_active).exp()
    }

    /// df_L/dl̃ (`calcDfalDlceN`).
    fn dfal(&self, lce_n: f64) -> f64 {
        let t1 = lce_n - 1.0;
        let t2 = 1.0 / self.kshape_active;
        -2.0 * t1 * t2 * (-(t1 * t1) * t2).exp()
    }

    /// Passive force–length multiplier f_PE (`calcfpe`).
    fn fpe(&self, lce_n: f64) -> f64 {
        if lce_n > 1.0 {
            ((self.kshape_passive * (lce_n - 1.0) / self.fmax_muscle_strain).exp() - 1.0)
                / self.passive_denominator
        } else {
            0.0
        }
    }

    /// df_PE/dl̃ (`calcDfpeDlceN`).
    fn dfpe(&self, lce_n: f64) -> f64 {
        if lce_n > 1.0 {
            let t1 = 1.0 / self.fmax_muscle_strain;
            let t6 = (self.kshape_passive * (lce_n - 1.0) * t1).exp();
            self.kshape_passive * t1 * t6 / self.passive_denominator
        } else {
            0.0
        }
    }

    /// Normalized tendon force f_T for the normalized tendon length l_T/l_s (`calcfse`).
    fn fse(&self, tl_n: f64) -> f64 {
        let x = tl_n - 1.0;
        if x > self.toe_strain {
            self.linear_stiffness * (x - self.toe_strain) + TOE_FORCE
        } else if x > 0.0 {
            self.toe_scale * ((TOE_SHAPE * x / self.toe_strain).exp() - 1.0)
        } else {
            0.0
        }
    }

    /// df_T/d(l_T/l_s) (`calcDfseDtlN`).
    fn dfse(&self, tl_n: f64) -> f64 {
        let x = tl_n - 1.0;
        if x > self.toe_strain {
            self.linear_stiffness
        } else if x > 0.0 {
            self.toe_scale * (TOE_SHAPE / self.toe_strain) * (TOE_SHAPE * x / self.toe_strain).exp()
        } else {
            0.0
        }
    }

    /// Thelen's inverted force–velocity relation with OpenSim's linear extrapolation
    /// (`calcdlceN` and `calcDdlceDaFalFv`): the normalized fibre velocity for activation `a`,
    /// f_L `fal` and active force `fm` = a·f_L·f_V, and its derivative with respect to `fm`.
    fn normalized_velocity(&self, a: f64, fal: f64, fm: f64) -> (f64, f64) {
        let afl = a * fal;
        let c = 0.25 + 0.75 * a;
        let asymptote = afl * self.flen;
        let concentric = |f: f64| (afl + f / self.af, 1.0 / self.af);
        let eccentric = |f: f64| {
            let k = 2.0 + 2.0 / self.af;
            (
                (k * (afl * self.flen - f)) / (self.flen - 1.0),
                -k / (self.flen - 1.0),
            )
        };
        if fm > 0.0 && fm < asymptote * self.fv_threshold {
            let (b, db) = if fm <= afl {
                concentric(fm)
            } else {
                eccentric(fm)
            };
            let slope = c / b - (c * (fm - afl) / (b * b)) * db;
            (c * (fm - afl) / b, slope)
        } else {
            let fm0 = if fm <= 0.0 {
                0.0
            } else {
                self.fv_threshold * asymptote
            };
            let (b, db) = if fm <= 0.0 {
                concentric(fm0)
            } else {
                eccentric(fm0)
            };
            let v0 = c * (fm0 - afl) / b;
            let slope = c / b - (c * (fm0 - afl) / (b * b)) * db;
            (v0 + slope * (fm - fm0), slope)
        }
    }

    /// Fibre and tendon for activation `activation` (clamped to [minimum activation, 1] as
    /// OpenSim clamps it), fibre-length state `fiber_length_m` (m; clamped to the minimum fibre
    /// length) and the path's length and lengthening speed (`calcMuscleLengthInfo`,
    /// `calcFiberVelocityInfo`, `calcMuscleDynamicsInfo`). The fibre velocity is the derivative
    /// of the fibre-length state. Never panics; see the module documentation for the one
    /// departure from OpenSim at unphysical lengths.
    pub fn contraction(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
    ) -> Contraction {
        let p = &self.parameters;
        let fiso = p.max_isometric_force_n;
        let a = self.clamp_activation(activation);
        // max() keeps OpenSim's order: a NaN state reads as the minimum length.
        let lce = self.minimum_fiber_length_m.max(fiber_length_m);
        let lce_n = lce / p.optimal_fiber_length_m;
        let phi = self.pennation(lce);
        let cosphi = phi.cos();
        let tl = path.length_m - lce * cosphi;
        let fse = self.fse(tl / p.tendon_slack_length_m);
        let fal = self.fal(lce_n);
        let fpe = self.fpe(lce_n);

        // Fibre force along the fibre equals the tendon force over cos α (cos α ≥ cos α_max).
        let afalfv = fse / cosphi - fpe;
        let fal_divisor = fal.max(f64::MIN_POSITIVE);
        let mut fv = afalfv / (a * fal_divisor);
        let (mut dlce_n, _) = self.normalized_velocity(a, fal_divisor, afalfv);
        let mut dlce = dlce_n * p.max_contraction_velocity_lopt_per_s * p.optimal_fiber_length_m;

        let clamped = fiber_length_m <= self.minimum_fiber_length_m && dlce_n <= 0.0;
        let (active, fiber) = if clamped {
            dlce = 0.0;
            dlce_n = 0.0;
            fv = 1.0;
            (0.0, 0.0)
        } else {
            (
                a * fal_divisor * fv * fiso,
                (a * fal_divisor * fv + fpe) * fiso,
            )
        };
        Contraction {
            fiber_length_m: lce,
            fiber_velocity_m_per_s: dlce,
            pennation_angle_rad: phi,
            tendon_length_m: tl,
            tendon_force_n: fse * fiso,
            fiber_force_n: fiber,
            active_fiber_force_n: active,
            passive_fiber_force_n: fpe * fiso,
            normalized_fiber_length: lce_n,
            normalized_fiber_velocity: dlce_n,
            force_length_multiplier: fal,
            force_velocity_multiplier: fv,
            clamped,
        }
    }

    /// The fibre length at which fibre and tendon forces balance for `activation` (clamped) and
    /// the path motion, m: OpenSim 4.6's `computeInitialFiberEquilibrium` (`initMuscleState`).
    ///
    /// Newton's method on l_M with step halving (20 iterations at most) until
    /// |F_M·cos α − F_T| < max(1e-8·F_max, 10·SignificantReal) N; the path speed is shared
    /// between tendon and fibre in proportion to their stiffnesses and the force–velocity
    /// multiplier follows from it. As in OpenSim, the error is evaluated with the velocity
    /// estimate of the previous iterate; an iteration that ends at the minimum fibre length
    /// returns that length (OpenSim logs a warning). Errors where OpenSim throws
    /// `MuscleCannotEquilibrate`, and for non-finite inputs.
    pub fn equilibrium_fiber_length(
        &self,
        activation: f64,
        path: PathMotion,
    ) -> Result<f64, ThelenError> {
        if !(activation.is_finite()
            && path.length_m.is_finite()
            && path.lengthening_speed_m_per_s.is_finite())
        {
            return Err(ThelenError::NonFiniteInput {
                activation,
                length_m: path.length_m,
                speed_m_per_s: path.lengthening_speed_m_per_s,
            });
        }
        let ma = self.clamp_activation(activation);
        let tol = (EQUILIBRIUM_TOLERANCE_PER_FMAX * self.parameters.max_isometric_force_n)
            .max(SIGNIFICANT_REAL * 10.0);
        let tl0 = self.parameters.tendon_slack_length_m * EQUILIBRIUM_INITIAL_TENDON_LENGTH;

        let mut it = Iterate::default();
        self.equilibrium_position(&mut it, path, self.fiber_length_from(path.length_m, tl0));
        it.fv = 1.0;
        self.equilibrium_partials(&mut it, ma);
        self.equilibrium_velocity(&mut it, ma, path, tol)?;
        self.equilibrium_force_error(&mut it, ma);
        self.equilibrium_partials(&mut it, ma);

        let mut ferr_prev = it.ferr;
        let mut lce_prev = it.lce;
        let mut iterations = 0;
        while it.ferr.abs() > tol && iterations < EQUILIBRIUM_ITERATIONS {
            let dferr_dlce = it.dfmat_dlce - it.dft_dlce;
            let mut h = 1.0;
            while it.ferr.abs() >= ferr_prev.abs() {
                let delta = -h * ferr_prev / dferr_dlce;
                let mut lce = if delta.abs() > SIGNIFICANT_REAL {
                    lce_prev + delta
                } else {
                    // Stagnation: approach from the other side and leave the line search.
                    h = 0.0;
                    lce_prev - simtk_sign(delta) * SQRT_EPS
                };
                if lce < self.minimum_fiber_length_m {
                    lce = self.minimum_fiber_length_m;
                }
                self.equilibrium_position(&mut it, path, lce);
                self.equilibrium_force_error(&mut it, ma);
                if h <= SQRT_EPS {
                    break;
                }
                h *= 0.5;
            }
            ferr_prev = it.ferr;
            lce_prev = it.lce;
            self.equilibrium_partials(&mut it, ma);
            self.equilibrium_velocity(&mut it, ma, path, tol)?;
            iterations += 1;
        }

        if it.ferr.abs() < tol {
            Ok(it.lce)
        } else if it.lce <= self.minimum_fiber_length_m {
            Ok(self.minimum_fiber_length_m)
        } else {
            Err(ThelenError::NotConverged {
                iterations,
                error_n: it.ferr,
                tolerance_n: tol,
                activation: ma,
                fiber_length_m: it.lce,
            })
        }
    }

    /// The fibre length for a muscle length and a tendon length
    /// (`MuscleFixedWidthPennationModel::calcFiberLength`), m.
    fn fiber_length_from(&self, muscle_length_m: f64, tendon_length_m: f64) -> f64 {
        let along_tendon = muscle_length_m - tendon_length_m;
        if along_tendon >= self.minimum_fiber_length_along_tendon_m {
            (self.parallelogram_height_m * self.parallelogram_height_m
                + along_tendon * along_tendon)
                .sqrt()
        } else {
            self.minimum_fiber_length_m
        }
    }

    /// `positionFunc` and `multipliersFunc` of `initMuscleState`: lengths, angle and curves.
    fn equilibrium_position(&self, it: &mut Iterate, path: PathMotion, lce: f64) {
        let p = &self.parameters;
        it.lce = lce;
        it.phi = self.pennation(lce);
        it.cosphi = it.phi.cos();
        it.tl = path.length_m - lce * it.cosphi;
        it.lce_n = lce / p.optimal_fiber_length_m;
        it.tl_n = it.tl / p.tendon_slack_length_m;
        it.fse = self.fse(it.tl_n);
        it.fal = self.fal(it.lce_n);
        it.fpe = self.fpe(it.lce_n);
    }

    /// `ferrFunc`: fibre force along the tendon minus tendon force, N.
    fn equilibrium_force_error(&self, it: &mut Iterate, ma: f64) {
        let fiso = self.parameters.max_isometric_force_n;
        it.fm = (ma * it.fal * it.fv + it.fpe) * fiso;
        it.ferr = it.fm * it.cosphi - it.fse * fiso;
    }

    /// `partialsFunc`: stiffnesses of fibre and tendon with respect to l_M (`calcDFmDlce`,
    /// `calcDFmATDlce`, `calcDFseDtl`, `calcDFseDlce`), N/m.
    fn equilibrium_partials(&self, it: &mut Iterate, ma: f64) {
        let p = &self.parameters;
        let (fiso, ofl, tsl) = (
            p.max_isometric_force_n,
            p.optimal_fiber_length_m,
            p.tendon_slack_length_m,
        );
        let vol = self.parallelogram_height_m;
        let lce = it.lce;

        let lce_n = lce / ofl;
        let dfm_dlce = ((ma * it.fv) * self.dfal(lce_n) + self.dfpe(lce_n)) * fiso * (1.0 / ofl);
        let h2 = vol * vol;
        let l2 = lce * lce;
        let dcosphi_dlce = h2 / (l2 * lce * (1.0 - h2 / l2).powf(0.5));
        it.dfmat_dlce = dfm_dlce * it.cosphi + it.fm * dcosphi_dlce;
        it.dfmat_dlceat = it.dfmat_dlce * it.cosphi;

        let stiffness = fiso / tsl;
        it.dft_dtl = self.dfse(it.tl / tsl) * stiffness;
        let ratio = vol / lce;
        let dphi_dlce = -vol / (lce * lce * (1.0 - ratio * ratio).powf(0.5));
        let dtl_dlce = -it.phi.cos() + lce * it.phi.sin() * dphi_dlce;
        it.dft_dlce = self.dfse(it.tl / tsl) * dtl_dlce * stiffness;
    }

    /// `velocityFunc`: shares the path speed between tendon and fibre by their stiffnesses in
    /// series and updates f_V by `calcfvInv`.
    fn equilibrium_velocity(
        &self,
        it: &mut Iterate,
        ma: f64,
        path: PathMotion,
        tol: f64,
    ) -> Result<(), ThelenError> {
        let p = &self.parameters;
        let dml = path.lengthening_speed_m_per_s;
        let sum = it.dfmat_dlceat + it.dft_dtl;
        let dtl = if sum.abs() > SIGNIFICANT_REAL && it.tl > p.tendon_slack_length_m {
            (it.dfmat_dlceat / sum) * dml
        } else {
            dml
        };
        let dlce = (dml - dtl) * it.cosphi;
        let dlce_n = dlce / (p.max_contraction_velocity_lopt_per_s * p.optimal_fiber_length_m);
        it.fv = self.force_velocity_inverse(ma, it.fal, dlce_n, tol)?;
        Ok(())
    }

    /// `calcfvInv`: the force–velocity multiplier for a normalized fibre velocity, by Newton's
    /// method on a·f_L·f_V. OpenSim passes the equilibrium force tolerance (in N) as the
    /// tolerance on the normalized velocity; kept as it is.
    fn force_velocity_inverse(
        &self,
        a: f64,
        fal: f64,
        dlce_n: f64,
        tol: f64,
    ) -> Result<f64, ThelenError> {
        let mut ferr: f64 = 1.0;
        let mut a_fal_fv = a * fal;
        let mut iterations = 0;
        while ferr.abs() >= tol && iterations < FV_INVERSE_ITERATIONS {
            let (v, slope) = self.normalized_velocity(a, fal, a_fal_fv);
            ferr = v - dlce_n;
            if slope.abs() > SIGNIFICANT_REAL {
                a_fal_fv += -ferr / slope;
            }
            iterations += 1;
        }
        if ferr.abs() < tol {
            let fv = a_fal_fv / (a * fal);
            // C++ max(0.0, fv): NaN gives 0.
            Ok(if 0.0 < fv { fv } else { 0.0 })
        } else {
            Err(ThelenError::ForceVelocityInverse {
                activation: a,
                force_length_multiplier: fal,
                normalized_velocity: dlce_n,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// gait9dof18musc.osim's `soleus_r` (osim-rl 3.0.11): pennated, FmaxTendonStrain 0.1.
    fn soleus() -> ThelenMuscle {
        let parameters = MuscleParameters {
            max_isometric_force_n: 7924.996721,
            optimal_fiber_length_m: 0.044,
            tendon_slack_length_m: 0.244,
            pennation_angle_at_optimal_rad: 0.43633231,
            max_contraction_velocity_lopt_per_s: 15.0,
        };
        let properties = BTreeMap::from([("FmaxTendonStrain".to_string(), 0.1)]);
        ThelenMuscle::new(parameters, &properties).unwrap()
    }

    /// gait9dof18musc.osim's `glut_max_r`: unpennated, so its minimum fibre length is 0.
    fn glut_max() -> ThelenMuscle {
        let parameters = MuscleParameters {
            max_isometric_force_n: 3337.583607,
            optimal_fiber_length_m: 0.157,
            tendon_slack_length_m: 0.048,
            pennation_angle_at_optimal_rad: 0.0,
            max_contraction_velocity_lopt_per_s: 15.0,
        };
        let properties = BTreeMap::from([("FmaxTendonStrain".to_string(), 0.049)]);
        ThelenMuscle::new(parameters, &properties).unwrap()
    }

    fn at_rest(length_m: f64) -> PathMotion {
        PathMotion {
            length_m,
            lengthening_speed_m_per_s: 0.0,
        }
    }

    fn all_finite(c: &Contraction) -> bool {
        [
            c.fiber_length_m,
            c.fiber_velocity_m_per_s,
            c.pennation_angle_rad,
            c.tendon_length_m,
            c.tendon_force_n,
            c.fiber_force_n,
            c.active_fiber_force_n,
            c.passive_fiber_force_n,
            c.normalized_fiber_length,
            c.normalized_fiber_velocity,
            c.force_length_multiplier,
            c.force_velocity_multiplier,
        ]
        .iter()
        .all(|v| !v.is_nan())
    }

    #[test]
    fn simtk_constants() {
        assert_eq!(SIGNIFICANT_REAL, f64::EPSILON.powf(0.875));
        assert_eq!(SQRT_EPS, f64::EPSILON.sqrt());
    }

    #[test]
    fn defaults_are_opensim_46() {
        let m = ThelenMuscle::new(*soleus().parameters(), &BTreeMap::new()).unwrap();
        assert_eq!(m.kshape_active, 0.45);
        assert_eq!(m.kshape_passive, 5.0);
        assert_eq!(m.fmax_muscle_strain, 0.6);
        assert_eq!(m.af, 0.25);
        assert_eq!(m.flen, 1.4);
        assert_eq!(m.fv_threshold, 0.95);
        assert_eq!(m.minimum_activation, 0.01);
        assert_eq!(m.maximum_pennation_rad, 0.1_f64.acos());
        assert_eq!(DEFAULT_MAXIMUM_PENNATION_ANGLE_RAD, 0.1_f64.acos());
        // ε_toe = 0.609·ε_T to the paper's rounding, for the default ε_T = 0.04.
        assert!(
            (m.toe_strain / 0.04 - 0.609).abs() < 5e-4,
            "{}",
            m.toe_strain / 0.04
        );
    }

    #[test]
    fn invalid_properties_are_errors() {
        let p = *soleus().parameters();
        let with = |name: &str, value: f64| {
            ThelenMuscle::new(p, &BTreeMap::from([(name.to_string(), value)]))
        };
        for (name, value) in [
            ("Flen", 1.0),
            ("Af", 0.0),
            ("FmaxTendonStrain", -0.1),
            ("KshapeActive", f64::NAN),
            ("fv_linear_extrap_threshold", 0.5),
            ("minimum_activation", 0.001),
            ("maximum_pennation_angle", 2.0),
        ] {
            assert!(
                matches!(with(name, value), Err(ThelenError::InvalidProperty { .. })),
                "{name} = {value} accepted"
            );
        }
        assert_eq!(
            with("ignore_tendon_compliance", 1.0),
            Err(ThelenError::Unsupported("ignore_tendon_compliance"))
        );
        assert!(
            with("default_activation", 0.2).is_ok(),
            "other properties are ignored"
        );
        let mut bad = p;
        bad.optimal_fiber_length_m = 0.0;
        assert!(ThelenMuscle::new(bad, &BTreeMap::new()).is_err());
        bad = p;
        bad.pennation_angle_at_optimal_rad = std::f64::consts::FRAC_PI_2;
        assert!(ThelenMuscle::new(bad, &BTreeMap::new()).is_err());
    }

    #[test]
    fn curves_have_their_defining_values() {
        let m = soleus();
        // Tendon: F_max at ε = FmaxTendonStrain, F_toe at ε_toe from both sides, 0 when slack.
        assert!((m.fse(1.1) - 1.0).abs() < 1e-12, "{}", m.fse(1.1));
        let toe = 1.0 + m.toe_strain;
        assert!((m.fse(toe) - TOE_FORCE).abs() < 1e-12);
        assert!((m.fse(toe + 1e-12) - m.fse(toe)).abs() < 1e-9);
        assert_eq!(m.fse(0.99), 0.0);
        // Active force–length: 1 at l̃ = 1, e^{-1} at l̃ = 1 ± √γ.
        assert_eq!(m.fal(1.0), 1.0);
        assert!((m.fal(1.0 + 0.45_f64.sqrt()) - (-1.0_f64).exp()).abs() < 1e-15);
        // Passive: 0 up to l̃ = 1, F_max at strain FmaxMuscleStrain.
        assert_eq!(m.fpe(0.9), 0.0);
        assert!((m.fpe(1.6) - 1.0).abs() < 1e-12);
        // Derivatives against central differences.
        for x in [0.6, 0.95, 1.2, 1.5] {
            let h = 1e-6;
            let fd = |f: &dyn Fn(f64) -> f64| (f(x + h) - f(x - h)) / (2.0 * h);
            assert!((m.dfal(x) - fd(&|x| m.fal(x))).abs() < 1e-7);
            if x > 1.0 {
                assert!((m.dfpe(x) - fd(&|x| m.fpe(x))).abs() < 1e-6);
            }
            let t = 1.01 + (x - 0.6) * 0.1;
            let fdt = (m.fse(t + h) - m.fse(t - h)) / (2.0 * h);
            assert!((m.dfse(t) - fdt).abs() < 1e-5 * m.dfse(t).max(1.0), "{t}");
        }
    }

    #[test]
    fn force_velocity_inverse_is_continuous_at_the_extrapolation_thresholds() {
        let m = soleus();
        for (a, fal) in [(0.01, 1.0), (0.3, 0.7), (1.0, 1.0), (1.0, 0.05)] {
            let afl = a * fal;
            let eccentric = m.fv_threshold * afl * m.flen;
            for edge in [0.0, eccentric] {
                let d = 1e-9 * afl;
                let (below, slope_below) = m.normalized_velocity(a, fal, edge - d);
                let (above, slope_above) = m.normalized_velocity(a, fal, edge + d);
                let scale = slope_below.abs().max(slope_above.abs());
                assert!(
                    (above - below).abs() <= 3.0 * d * scale,
                    "a {a} f_L {fal} at {edge}: {below} vs {above}"
                );
                assert!(
                    (slope_above - slope_below).abs() <= 1e-6 * scale,
                    "slopes {slope_below} vs {slope_above}"
                );
            }
            // Isometric at F = a·f_L, lengthening above, and the inverse is monotonic.
            assert_eq!(m.normalized_velocity(a, fal, afl).0, 0.0);
            let mut last = f64::NEG_INFINITY;
            for k in -20..=40 {
                let v = m.normalized_velocity(a, fal, afl * f64::from(k) / 20.0).0;
                assert!(v > last, "not increasing at F = {k}/20·a·f_L");
                last = v;
            }
        }
    }

    #[test]
    fn isometric_equilibrium_balances_fibre_and_tendon() {
        let m = soleus();
        let fiso = m.parameters.max_isometric_force_n;
        let vmax =
            m.parameters.max_contraction_velocity_lopt_per_s * m.parameters.optimal_fiber_length_m;
        // From a slack tendon to a fibre on its passive curve.
        for length_m in [0.27, 0.28, 0.285, 0.29, 0.30] {
            for a in [0.01, 0.2, 1.0] {
                let l = m.equilibrium_fiber_length(a, at_rest(length_m)).unwrap();
                let c = m.contraction(a, l, at_rest(length_m));
                let isometric_fiber_force = (a * c.force_length_multiplier * fiso
                    + c.passive_fiber_force_n)
                    * c.pennation_angle_rad.cos();
                assert!(
                    (c.tendon_force_n - isometric_fiber_force).abs() < 1e-6 * fiso,
                    "L {length_m} a {a}: tendon {} vs fibre {isometric_fiber_force}",
                    c.tendon_force_n
                );
                assert!(
                    c.fiber_velocity_m_per_s.abs() < 1e-6 * vmax,
                    "L {length_m} a {a}: {}",
                    c.fiber_velocity_m_per_s
                );
                assert!((c.force_velocity_multiplier - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn fibre_shortens_when_tendon_force_is_below_isometric_fibre_force() {
        for m in [soleus(), glut_max()] {
            let p = m.parameters;
            let slack = p.tendon_slack_length_m + p.optimal_fiber_length_m;
            for a in [0.01, 0.1, 0.5, 1.0] {
                for k in 0..40 {
                    let lce = p.optimal_fiber_length_m * (0.5 + 0.03 * f64::from(k));
                    let c = m.contraction(a, lce, at_rest(slack * 1.02));
                    let isometric = (a * c.force_length_multiplier * p.max_isometric_force_n
                        + c.passive_fiber_force_n)
                        * c.pennation_angle_rad.cos();
                    let surplus = c.tendon_force_n - isometric;
                    if surplus.abs() < 1e-9 * p.max_isometric_force_n {
                        continue;
                    }
                    assert_eq!(
                        c.fiber_velocity_m_per_s.signum(),
                        surplus.signum(),
                        "a {a} l_M {lce}: tendon {} isometric {isometric} velocity {}",
                        c.tendon_force_n,
                        c.fiber_velocity_m_per_s
                    );
                    assert_eq!(c.force_velocity_multiplier > 1.0, surplus > 0.0);
                }
            }
        }
    }

    #[test]
    fn no_nan_at_minimum_activation_or_extreme_lengths() {
        for m in [soleus(), glut_max()] {
            let p = m.parameters;
            let lopt = p.optimal_fiber_length_m;
            for a in [0.0, -1.0, 0.01, 1.0, 2.0] {
                for lce in [
                    -1.0,
                    0.0,
                    1e-9,
                    m.minimum_fiber_length_m(),
                    0.5 * lopt,
                    lopt,
                    2.0 * lopt,
                    5.0 * lopt,
                    25.0 * lopt,
                ] {
                    for length in [
                        0.0,
                        0.5 * p.tendon_slack_length_m,
                        p.tendon_slack_length_m + lopt,
                        2.0 * (p.tendon_slack_length_m + lopt),
                    ] {
                        for speed in [-10.0, 0.0, 10.0] {
                            let motion = PathMotion {
                                length_m: length,
                                lengthening_speed_m_per_s: speed,
                            };
                            let c = m.contraction(a, lce, motion);
                            assert!(all_finite(&c), "a {a} l_M {lce} L {length}: {c:?}");
                            assert!(c.fiber_length_m >= m.minimum_fiber_length_m());
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_fibre_at_its_minimum_length_does_not_shorten() {
        let m = soleus();
        let lmin = m.minimum_fiber_length_m();
        // A short path with the fibre at l_min: the tendon is slack, the fibre would shorten.
        let c = m.contraction(0.5, 0.5 * lmin, at_rest(m.parameters.tendon_slack_length_m));
        assert!(c.clamped);
        assert_eq!(c.fiber_length_m, lmin);
        assert_eq!(c.pennation_angle_rad, m.maximum_pennation_rad);
        assert_eq!(
            (c.fiber_velocity_m_per_s, c.force_velocity_multiplier),
            (0.0, 1.0)
        );
        assert_eq!((c.active_fiber_force_n, c.fiber_force_n), (0.0, 0.0));
        // Stretched tendon: the clamped fibre may lengthen again.
        let c = m.contraction(
            0.01,
            lmin,
            at_rest(m.parameters.tendon_slack_length_m * 1.2),
        );
        assert!(!c.clamped && c.fiber_velocity_m_per_s > 0.0);
    }

    #[test]
    fn activation_is_clamped() {
        let m = soleus();
        let motion = at_rest(0.29);
        assert_eq!(
            m.contraction(0.0, 0.04, motion),
            m.contraction(0.01, 0.04, motion)
        );
        assert_eq!(
            m.contraction(3.0, 0.04, motion),
            m.contraction(1.0, 0.04, motion)
        );
        assert_eq!(
            m.equilibrium_fiber_length(0.0, motion),
            m.equilibrium_fiber_length(0.01, motion)
        );
    }

    #[test]
    fn equilibrium_of_a_moving_path_and_bad_inputs() {
        let m = glut_max();
        for speed in [-0.5, 0.5] {
            let motion = PathMotion {
                length_m: 0.21,
                lengthening_speed_m_per_s: speed,
            };
            let l = m.equilibrium_fiber_length(0.3, motion).unwrap();
            let c = m.contraction(0.3, l, motion);
            // The fibre takes a share of the path speed, with the same sign.
            assert!(
                c.fiber_velocity_m_per_s * speed > 0.0
                    && c.fiber_velocity_m_per_s.abs() < speed.abs()
            );
        }
        assert!(matches!(
            m.equilibrium_fiber_length(f64::NAN, at_rest(0.2)),
            Err(ThelenError::NonFiniteInput { .. })
        ));
        assert!(matches!(
            m.equilibrium_fiber_length(0.5, at_rest(f64::INFINITY)),
            Err(ThelenError::NonFiniteInput { .. })
        ));
    }
}
