//! Metabolic energy rate of a muscle: Wang, Hamner, Delp & Koltun 2012 (J. Biomech. Eng.
//! 134(6):061006), as SCONE computes it (`scone/measures/EffortMeasure.cpp`, GetWang2012) and the
//! study writes it (`../shared/design/model-spec.md` §10):
//!
//! - activation heat  Ȧ = m·[40·f·sin(πu/2) + 133·(1 − f)·(1 − cos(πu/2))]
//! - maintenance heat Ṁ = m·g(l̃)·[74·f·sin(πa/2) + 111·(1 − f)·(1 − cos(πa/2))],
//!   g = 0.5 (l̃ < 0.5), l̃ (0.5 ≤ l̃ < 1), 3 − 2l̃ (1 ≤ l̃ < 1.5), 0 beyond
//! - shortening heat  Ṡ = 0.25·max(0, −F_T·v_M)
//! - mechanical work  Ẇ = max(0, −F_active·v_M)
//!
//! in W, with u the excitation, a the activation, l̃ = l_M/l_opt, v_M the fibre velocity
//! (negative when shortening), F_T the tendon force and F_active the active fibre force. The
//! whole body adds a basal 1.51 W/kg. The muscle mass is m = F_max/σ·ρ·l_opt with σ = 0.25 MPa
//! and ρ = 1059.7 kg/m³ (SCONE, after OpenSim's Umberger documentation). The thesis prints u
//! where a belongs in Ṁ; SCONE and Wang use a, and so does this module.
//!
//! **Slow-twitch fraction f.** 0.5 for every muscle by default: SCONE's gait measure gives no
//! per-muscle values and uses 0.5, so this matches the study's reference data. A model file may
//! set `slow_twitch_ratio` per muscle (e.g. OpenSim gait10dof18musc's literature values:
//! hamstrings 0.49, glut_max 0.55, iliopsoas 0.50, vasti 0.50, gastroc 0.54, soleus 0.80,
//! tib_ant 0.70).

use std::f64::consts::FRAC_PI_2;

use super::Contraction;

/// Specific tension of muscle, Pa (SCONE, Umberger).
pub const SPECIFIC_TENSION_PA: f64 = 0.25e6;
/// Muscle density, kg/m³ (SCONE, Umberger).
pub const MUSCLE_DENSITY_KG_PER_M3: f64 = 1059.7;
/// Basal metabolic rate of the whole body, W/kg (Wang et al. 2012).
pub const BASAL_W_PER_KG: f64 = 1.51;
/// Default slow-twitch fraction (SCONE's default, see the module docs).
pub const DEFAULT_SLOW_TWITCH_RATIO: f64 = 0.5;

/// Muscle mass from its maximum isometric force (N) and optimal fibre length (m), kg.
pub fn muscle_mass_kg(max_isometric_force_n: f64, optimal_fiber_length_m: f64) -> f64 {
    max_isometric_force_n / SPECIFIC_TENSION_PA * MUSCLE_DENSITY_KG_PER_M3 * optimal_fiber_length_m
}

/// The four parts of a muscle's metabolic rate, W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MetabolicRate {
    /// Activation heat Ȧ, W.
    pub activation_w: f64,
    /// Maintenance heat Ṁ, W.
    pub maintenance_w: f64,
    /// Shortening heat Ṡ, W.
    pub shortening_w: f64,
    /// Positive mechanical work rate Ẇ, W.
    pub work_w: f64,
}

impl MetabolicRate {
    /// Ȧ + Ṁ + Ṡ + Ẇ, W.
    pub fn total_w(&self) -> f64 {
        self.activation_w + self.maintenance_w + self.shortening_w + self.work_w
    }
}

/// Wang et al. 2012 energy model of one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wang2012 {
    /// Muscle mass, kg.
    pub mass_kg: f64,
    /// Slow-twitch fibre fraction f in [0, 1].
    pub slow_twitch_ratio: f64,
}

impl Wang2012 {
    /// Rate for excitation `u`, activation `a` and the contraction state.
    pub fn rate(
        &self,
        excitation: f64,
        activation: f64,
        contraction: &Contraction,
    ) -> MetabolicRate {
        let (m, f) = (self.mass_kg, self.slow_twitch_ratio);
        let u = excitation.clamp(0.0, 1.0);
        let a = activation.clamp(0.0, 1.0);
        let l = contraction.normalized_fiber_length;
        let g = if l < 0.5 {
            0.5
        } else if l < 1.0 {
            l
        } else if l < 1.5 {
            3.0 - 2.0 * l
        } else {
            0.0
        };
        let shortening_speed = (-contraction.fiber_velocity_m_per_s).max(0.0);
        MetabolicRate {
            activation_w: m
                * (40.0 * f * (FRAC_PI_2 * u).sin()
                    + 133.0 * (1.0 - f) * (1.0 - (FRAC_PI_2 * u).cos())),
            maintenance_w: m
                * g
                * (74.0 * f * (FRAC_PI_2 * a).sin()
                    + 111.0 * (1.0 - f) * (1.0 - (FRAC_PI_2 * a).cos())),
            shortening_w: 0.25 * contraction.tendon_force_n * shortening_speed,
            work_w: contraction.active_fiber_force_n * shortening_speed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn muscle_masses_match_the_spec() {
        // model-spec.md §10: vasti 2.2678 kg, soleus 1.0887 kg.
        assert!((muscle_mass_kg(5000.0, 0.107) - 2.2678).abs() < 5e-5);
        assert!((muscle_mass_kg(5137.0, 0.05) - 1.0887).abs() < 5e-5);
    }

    #[test]
    fn worked_example() {
        // m = 1 kg, f = 0.5, u = a = 1, l̃ = 1, shortening at 0.1 m/s with F_T = 1000 N and
        // F_active = 800 N: Ȧ = 20 + 66.5 = 86.5, Ṁ = 1·(37 + 55.5) = 92.5, Ṡ = 25, Ẇ = 80 W.
        let model = Wang2012 {
            mass_kg: 1.0,
            slow_twitch_ratio: 0.5,
        };
        let c = Contraction {
            normalized_fiber_length: 1.0,
            fiber_velocity_m_per_s: -0.1,
            tendon_force_n: 1000.0,
            active_fiber_force_n: 800.0,
            ..Contraction::default()
        };
        let r = model.rate(1.0, 1.0, &c);
        assert!((r.activation_w - 86.5).abs() < 1e-9);
        assert!((r.maintenance_w - 92.5).abs() < 1e-9);
        assert!((r.shortening_w - 25.0).abs() < 1e-9);
        assert!((r.work_w - 80.0).abs() < 1e-9);
        // Lengthening produces no shortening heat or work.
        let lengthening = Contraction {
            fiber_velocity_m_per_s: 0.1,
            ..c
        };
        let r = model.rate(1.0, 1.0, &lengthening);
        assert_eq!((r.shortening_w, r.work_w), (0.0, 0.0));
    }
}
