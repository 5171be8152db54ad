//! Agreement of sim-core's Millard 2012 muscle curves (`sim_core::muscle::curves`) with
//! OpenSim 4.6's `ActiveForceLengthCurve`, `ForceVelocityCurve`, `FiberForceLengthCurve` and
//! `TendonForceLengthCurve`.
//!
//! Reference samples come from `scripts/opensim_muscle_curves.py`, run on demand with the Python
//! of the setup step (`GAIT_PYTHON`) and cached as
//! `~/.cache/gait-rl/opensim-reference/muscle_curves.json` (`GAIT_CACHE_DIR` moves it) until the
//! script changes: the four curves of Human0914's vasti_r (OpenSim's defaults, adjusted for the
//! damped formulation) and one curve of each kind with other parameters, each sampled from 20 %
//! below to 20 % above its domain. Every curve prints its worst errors.
//!
//! No sample needs to be left out: OpenSim's second derivative is smooth at the segment joints
//! (it is 0 there on both sides, by the construction of the Bézier corners).

mod common;

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::Deserialize;
use sim_core::muscle::curves::{
    ActiveForceLengthParameters, FiberForceLengthParameters, ForceVelocityParameters,
    MillardCurveParameters, MillardFormulation, SmoothSegmentedFunction,
    TendonForceLengthParameters,
};

/// Values (normalised force), absolute.
const VALUE_ABS: f64 = 1e-9;
/// First derivatives, relative to max(1, |OpenSim's value|).
const D1_REL: f64 = 1e-7;
/// Second derivatives, relative to max(1, |OpenSim's value|).
const D2_REL: f64 = 1e-5;
/// Parameters in use, OpenSim's against sim-core's defaults, absolute.
const PROPERTY_ABS: f64 = 1e-12;

#[derive(Debug, Deserialize)]
struct Reference {
    opensim_version: String,
    muscle: String,
    fiber_damping: f64,
    ignore_tendon_compliance: bool,
    curves: Vec<CurveSamples>,
}

#[derive(Debug, Deserialize)]
struct CurveSamples {
    name: String,
    kind: String,
    properties: BTreeMap<String, f64>,
    domain: [f64; 2],
    x: Vec<f64>,
    value: Vec<f64>,
    d1: Vec<f64>,
    d2: Vec<f64>,
}

/// The reference, computed on first use (about a second) and cached.
fn reference() -> &'static Reference {
    static REFERENCE: OnceLock<Reference> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = common::cache_dir().join("opensim-reference");
        let dir_arg = dir.display().to_string();
        common::run_python(&[
            "scripts/opensim_muscle_curves.py",
            "--out",
            &dir_arg,
            "--if-stale",
        ]);
        let text = std::fs::read_to_string(dir.join("muscle_curves.json"))
            .expect("muscle_curves.json written");
        serde_json::from_str(&text).expect("muscle_curves.json parses")
    })
}

/// The parameters of one curve kind as OpenSim property names and values.
fn properties(kind: &str, p: &MillardCurveParameters) -> BTreeMap<String, f64> {
    let a = &p.active_force_length;
    let v = &p.force_velocity;
    let f = &p.fiber_force_length;
    let t = &p.tendon_force_length;
    let pairs: Vec<(&str, f64)> = match kind {
        "active_force_length" => vec![
            (
                "min_norm_active_fiber_length",
                a.min_norm_active_fiber_length,
            ),
            (
                "transition_norm_fiber_length",
                a.transition_norm_fiber_length,
            ),
            (
                "max_norm_active_fiber_length",
                a.max_norm_active_fiber_length,
            ),
            ("shallow_ascending_slope", a.shallow_ascending_slope),
            ("minimum_value", a.minimum_value),
        ],
        "force_velocity" => vec![
            ("concentric_slope_at_vmax", v.concentric_slope_at_vmax),
            ("concentric_slope_near_vmax", v.concentric_slope_near_vmax),
            ("isometric_slope", v.isometric_slope),
            ("eccentric_slope_at_vmax", v.eccentric_slope_at_vmax),
            ("eccentric_slope_near_vmax", v.eccentric_slope_near_vmax),
            (
                "max_eccentric_velocity_force_multiplier",
                v.max_eccentric_velocity_force_multiplier,
            ),
            ("concentric_curviness", v.concentric_curviness),
            ("eccentric_curviness", v.eccentric_curviness),
        ],
        "fiber_force_length" => vec![
            ("strain_at_zero_force", f.strain_at_zero_force),
            ("strain_at_one_norm_force", f.strain_at_one_norm_force),
            ("stiffness_at_low_force", f.stiffness_at_low_force),
            ("stiffness_at_one_norm_force", f.stiffness_at_one_norm_force),
            ("curviness", f.curviness),
        ],
        "tendon_force_length" => vec![
            ("strain_at_one_norm_force", t.strain_at_one_norm_force),
            ("stiffness_at_one_norm_force", t.stiffness_at_one_norm_force),
            ("norm_force_at_toe_end", t.norm_force_at_toe_end),
            ("curviness", t.curviness),
        ],
        other => panic!("unknown curve kind {other}"),
    };
    pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}

/// The curve of sim-core with the parameters OpenSim reports for `samples`.
fn curve_from_properties(samples: &CurveSamples) -> SmoothSegmentedFunction {
    let p = |name: &str| -> f64 {
        *samples
            .properties
            .get(name)
            .unwrap_or_else(|| panic!("{}: no property {name} in the reference", samples.name))
    };
    let built = match samples.kind.as_str() {
        "active_force_length" => ActiveForceLengthParameters {
            min_norm_active_fiber_length: p("min_norm_active_fiber_length"),
            transition_norm_fiber_length: p("transition_norm_fiber_length"),
            max_norm_active_fiber_length: p("max_norm_active_fiber_length"),
            shallow_ascending_slope: p("shallow_ascending_slope"),
            minimum_value: p("minimum_value"),
        }
        .curve(),
        "force_velocity" => ForceVelocityParameters {
            concentric_slope_at_vmax: p("concentric_slope_at_vmax"),
            concentric_slope_near_vmax: p("concentric_slope_near_vmax"),
            isometric_slope: p("isometric_slope"),
            eccentric_slope_at_vmax: p("eccentric_slope_at_vmax"),
            eccentric_slope_near_vmax: p("eccentric_slope_near_vmax"),
            max_eccentric_velocity_force_multiplier: p("max_eccentric_velocity_force_multiplier"),
            concentric_curviness: p("concentric_curviness"),
            eccentric_curviness: p("eccentric_curviness"),
        }
        .curve(),
        "fiber_force_length" => FiberForceLengthParameters {
            strain_at_zero_force: p("strain_at_zero_force"),
            strain_at_one_norm_force: p("strain_at_one_norm_force"),
            stiffness_at_low_force: p("stiffness_at_low_force"),
            stiffness_at_one_norm_force: p("stiffness_at_one_norm_force"),
            curviness: p("curviness"),
        }
        .curve(),
        "tendon_force_length" => TendonForceLengthParameters {
            strain_at_one_norm_force: p("strain_at_one_norm_force"),
            stiffness_at_one_norm_force: p("stiffness_at_one_norm_force"),
            norm_force_at_toe_end: p("norm_force_at_toe_end"),
            curviness: p("curviness"),
        }
        .curve(),
        other => panic!("{}: unknown curve kind {other}", samples.name),
    };
    built.unwrap_or_else(|e| panic!("{}: {e}", samples.name))
}

/// The worst error of one quantity over the samples, and where.
#[derive(Debug, Default, Clone, Copy)]
struct Worst {
    error: f64,
    at: f64,
}

impl Worst {
    fn update(&mut self, error: f64, x: f64) {
        if error > self.error || error.is_nan() {
            *self = Self { error, at: x };
        }
    }
}

#[test]
fn defaults_reproduce_the_curves_of_a_model_muscle() {
    let reference = reference();
    let formulation =
        MillardFormulation::of_muscle(reference.fiber_damping, reference.ignore_tendon_compliance);
    let defaults = MillardCurveParameters::default().adjusted_for(formulation);
    let prefix = format!("{}/", reference.muscle);
    let mut checked = 0;
    for samples in reference
        .curves
        .iter()
        .filter(|c| c.name.starts_with(&prefix))
    {
        let ours = properties(&samples.kind, &defaults);
        assert_eq!(
            ours.keys().collect::<Vec<_>>(),
            samples.properties.keys().collect::<Vec<_>>(),
            "{}",
            samples.name
        );
        for (name, value) in &ours {
            let theirs = samples.properties[name];
            assert!(
                (value - theirs).abs() <= PROPERTY_ABS,
                "{}: {name} is {theirs} in OpenSim {}, {value} in sim-core's defaults \
                 ({formulation:?})",
                samples.name,
                reference.opensim_version
            );
        }
        checked += 1;
    }
    assert_eq!(checked, 4, "the reference has the muscle's four curves");
    println!(
        "{}: OpenSim {}'s curve parameters equal sim-core's defaults adjusted for {formulation:?}",
        reference.muscle, reference.opensim_version
    );
}

#[test]
fn curves_agree_with_opensim() {
    let reference = reference();
    assert!(reference.curves.len() >= 8);
    let mut failures = Vec::new();
    for samples in &reference.curves {
        let curve = curve_from_properties(samples);
        let (lo, hi) = curve.domain();
        assert!(
            (lo - samples.domain[0]).abs() < 1e-12 && (hi - samples.domain[1]).abs() < 1e-12,
            "{}: domain [{lo}, {hi}], OpenSim's [{}, {}]",
            samples.name,
            samples.domain[0],
            samples.domain[1]
        );
        assert!(samples.x.len() >= 2000, "{}: too few samples", samples.name);
        let (mut value, mut d1, mut d2) = (Worst::default(), Worst::default(), Worst::default());
        for (k, &x) in samples.x.iter().enumerate() {
            let (y, dydx, d2ydx2) = curve.value_slope_curvature(x);
            value.update((y - samples.value[k]).abs(), x);
            d1.update(
                (dydx - samples.d1[k]).abs() / samples.d1[k].abs().max(1.0),
                x,
            );
            d2.update(
                (d2ydx2 - samples.d2[k]).abs() / samples.d2[k].abs().max(1.0),
                x,
            );
        }
        println!(
            "{}: worst |value error| {:.1e} (x = {:.6}), first derivative {:.1e} (x = {:.6}), \
             second {:.1e} (x = {:.6}), relative to max(1, |OpenSim|); {} samples",
            samples.name,
            value.error,
            value.at,
            d1.error,
            d1.at,
            d2.error,
            d2.at,
            samples.x.len()
        );
        // NaN fails these comparisons.
        if !(value.error <= VALUE_ABS && d1.error <= D1_REL && d2.error <= D2_REL) {
            failures.push(samples.name.clone());
        }
    }
    assert!(
        failures.is_empty(),
        "curves outside the bounds (value {VALUE_ABS:e}, first derivative {D1_REL:e}, second \
         {D2_REL:e}): {failures:?}"
    );
}
