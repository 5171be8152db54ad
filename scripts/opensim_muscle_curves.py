#!/usr/bin/env python3
"""OpenSim 4.6 samples of the Millard2012 muscle curves, for sim-core's curve agreement test.

Writes OUT/muscle_curves.json (OUT defaults to $GAIT_CACHE_DIR/opensim-reference, GAIT_CACHE_DIR
to ~/.cache/gait-rl) with, for each curve, the kind, the properties OpenSim has in use, the
domain and 2801 evenly spaced samples from 20 % of the domain width below it to 20 % above it,
plus both domain ends exactly: x, value, first and second derivative (calcValue,
calcDerivative(x, 1), calcDerivative(x, 2)).

The curves:

* the four curves of the Millard2012EquilibriumMuscle vasti_r of Human0914.osim (shared/data/
  models; GAIT_SHARED_DIR or ../shared next to the repository), which has no curve elements,
  so OpenSim's defaults apply after the muscle's own adjustments (fiber_damping 0.1: the damped
  formulation, which sets the active force-length minimum value to 0);
* one curve of each kind built directly with non-default parameters, to catch a parameter
  that is mapped to the wrong place.

Usage: python scripts/opensim_muscle_curves.py [--out DIR] [--if-stale]
The file records this script's SHA-256; with --if-stale nothing is recomputed when it matches.
"""
import argparse
import hashlib
import json
import os
from pathlib import Path

import opensim as osim

MUSCLE = "vasti_r"
SAMPLES = 2800
MARGIN = 0.2


def shared_dir():
    return Path(os.environ.get("GAIT_SHARED_DIR", Path(__file__).resolve().parents[1] / ".." / "shared")).resolve()


def cache_dir():
    return Path(os.environ.get("GAIT_CACHE_DIR", Path.home() / ".cache" / "gait-rl"))


def active_force_length_properties(curve):
    return {
        "min_norm_active_fiber_length": curve.getMinActiveFiberLength(),
        "transition_norm_fiber_length": curve.getTransitionFiberLength(),
        "max_norm_active_fiber_length": curve.getMaxActiveFiberLength(),
        "shallow_ascending_slope": curve.getShallowAscendingSlope(),
        "minimum_value": curve.getMinValue(),
    }


def force_velocity_properties(curve):
    return {
        "concentric_slope_at_vmax": curve.getConcentricSlopeAtVmax(),
        "concentric_slope_near_vmax": curve.getConcentricSlopeNearVmax(),
        "isometric_slope": curve.getIsometricSlope(),
        "eccentric_slope_at_vmax": curve.getEccentricSlopeAtVmax(),
        "eccentric_slope_near_vmax": curve.getEccentricSlopeNearVmax(),
        "max_eccentric_velocity_force_multiplier": curve.getMaxEccentricVelocityForceMultiplier(),
        "concentric_curviness": curve.getConcentricCurviness(),
        "eccentric_curviness": curve.getEccentricCurviness(),
    }


def fiber_force_length_properties(curve):
    return {
        "strain_at_zero_force": curve.getStrainAtZeroForce(),
        "strain_at_one_norm_force": curve.getStrainAtOneNormForce(),
        "stiffness_at_low_force": curve.getStiffnessAtLowForceInUse(),
        "stiffness_at_one_norm_force": curve.getStiffnessAtOneNormForceInUse(),
        "curviness": curve.getCurvinessInUse(),
    }


def tendon_force_length_properties(curve):
    return {
        "strain_at_one_norm_force": curve.getStrainAtOneNormForce(),
        "stiffness_at_one_norm_force": curve.getStiffnessAtOneNormForceInUse(),
        "norm_force_at_toe_end": curve.getNormForceAtToeEndInUse(),
        "curviness": curve.getCurvinessInUse(),
    }


PROPERTIES = {
    "active_force_length": active_force_length_properties,
    "force_velocity": force_velocity_properties,
    "fiber_force_length": fiber_force_length_properties,
    "tendon_force_length": tendon_force_length_properties,
}


def sample(name, kind, curve):
    domain = curve.getCurveDomain()
    lo, hi = domain.get(0), domain.get(1)
    width = hi - lo
    xs = [lo - MARGIN * width + (1 + 2 * MARGIN) * width * k / SAMPLES for k in range(SAMPLES + 1)]
    xs += [lo, hi]
    return {
        "name": name,
        "kind": kind,
        "properties": PROPERTIES[kind](curve),
        "domain": [lo, hi],
        "x": xs,
        "value": [curve.calcValue(x) for x in xs],
        "d1": [curve.calcDerivative(x, 1) for x in xs],
        "d2": [curve.calcDerivative(x, 2) for x in xs],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=cache_dir() / "opensim-reference")
    parser.add_argument("--if-stale", action="store_true", help="do nothing when OUT/muscle_curves.json is from this script")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
    target = args.out / "muscle_curves.json"
    if args.if_stale and target.exists():
        try:
            if json.loads(target.read_text()).get("script_sha256") == digest:
                return
        except json.JSONDecodeError:
            pass
    osim.Logger.setLevelString("error")
    path = shared_dir() / "data" / "models" / "Human0914.osim"
    model = osim.Model(str(path))
    model.initSystem()
    muscle = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(MUSCLE))
    if muscle is None:
        raise SystemExit(f"{path}: {MUSCLE} is not a Millard2012EquilibriumMuscle")
    curves = [
        sample(f"{MUSCLE}/active_force_length", "active_force_length", muscle.getActiveForceLengthCurve()),
        sample(f"{MUSCLE}/force_velocity", "force_velocity", muscle.getForceVelocityCurve()),
        sample(f"{MUSCLE}/fiber_force_length", "fiber_force_length", muscle.getFiberForceLengthCurve()),
        sample(f"{MUSCLE}/tendon_force_length", "tendon_force_length", muscle.getTendonForceLengthCurve()),
        # Stand-alone curves: no muscle adjusts these parameters.
        sample("custom/active_force_length", "active_force_length",
               osim.ActiveForceLengthCurve(0.5, 0.7, 1.6, 0.8, 0.05)),
        sample("custom/force_velocity", "force_velocity",
               osim.ForceVelocityCurve(0.05, 0.2, 4.0, 0.05, 0.2, 1.6, 0.5, 0.8)),
        sample("custom/fiber_force_length", "fiber_force_length",
               osim.FiberForceLengthCurve(0.0, 0.6, 0.15, 3.0, 0.6)),
        sample("custom/tendon_force_length", "tendon_force_length",
               osim.TendonForceLengthCurve(0.04, 30.0, 0.6, 0.6)),
    ]
    result = {
        "script_sha256": digest,
        "opensim_version": osim.GetVersion(),
        "model": str(path),
        "muscle": MUSCLE,
        "fiber_damping": muscle.getFiberDamping(),
        "ignore_tendon_compliance": bool(muscle.get_ignore_tendon_compliance()),
        "curves": curves,
    }
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(target)


if __name__ == "__main__":
    main()
