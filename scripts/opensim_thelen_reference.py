#!/usr/bin/env python3
"""Reference values from OpenSim 4.6's Thelen2003Muscle for sim-core's muscle::thelen.

On osim-rl 3.0.11's gait9dof18musc.osim (18 Thelen2003Muscle; the source package is downloaded
from PyPI into OUT/osim-rl, or reused from there), this writes OUT/thelen.json:

* muscles: each muscle's properties as OpenSim uses them (Muscle and Thelen2003Muscle
  properties, defaults included) and its minimum fibre length;
* samples: at STATES seeded random states (pelvis at its default pose and at rest; hips in
  [-0.5, 1.2], knees in [-1.6, 0], ankles in [-0.6, 0.5] rad; speeds in [-3, 3] rad/s) with a
  random activation in [0.02, 1] per muscle, every muscle's fibre length is set to OpenSim's
  equilibrium fibre length (Model.equilibrateMuscles) times a random factor in [0.9, 1.1], and
  after realizeDynamics each muscle's activation, fibre-length state, path length and lengthening
  speed, fibre velocity, tendon, fibre, active and passive fibre forces, pennation angle, tendon
  length, normalized fibre length and the force-length and force-velocity multipliers are
  recorded;
* equilibria: for the first EQUILIBRIUM_STATES states, each muscle's equilibrium fibre length
  with the activation and the path length and speed at which OpenSim computed it.

States where OpenSim cannot equilibrate every muscle are drawn again; the muscles that failed
are recorded with their activation, path length and speed ("equilibrium_failures").

Usage: python scripts/opensim_thelen_reference.py --out DIR [--if-stale]
The file records this script's SHA-256; with --if-stale nothing is recomputed when it matches.
"""
import argparse
import hashlib
import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import opensim as osim

OSIM_RL = "osim-rl==3.0.11"
MODEL = "gait9dof18musc.osim"
SEED = 20261215
STATES = 320
EQUILIBRIUM_STATES = 50
ACTIVATION_RANGE = (0.02, 1.0)
FIBER_FACTOR_RANGE = (0.9, 1.1)
SPEED_RAD_PER_S = 3.0
RANGES = {"hip_flexion": (-0.5, 1.2), "knee_angle": (-1.6, 0.0), "ankle_angle": (-0.6, 0.5)}

THELEN_PROPERTIES = [
    "FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af", "Flen",
    "fv_linear_extrap_threshold", "maximum_pennation_angle", "minimum_activation",
    "activation_time_constant", "deactivation_time_constant",
]


def fetch_osim_rl(out):
    """Downloads and unpacks the osim-rl source package (as scripts/opensim_reference.py does,
    into the same folder); returns its models folder."""
    target = out / "osim-rl"
    models = target / "osim-rl-3.0.11" / "osim" / "models"
    if models.is_dir():
        return models
    target.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:", "-d", str(target), OSIM_RL],
                   check=True, stdout=subprocess.DEVNULL)
    archive = next(target.glob("osim-rl-3.0.11.tar.gz"))
    with tarfile.open(archive) as tar:
        tar.extractall(target, filter="data")
    return models


def thelen_muscles(model):
    muscles = model.getMuscles()
    out = []
    for i in range(muscles.getSize()):
        muscle = osim.Thelen2003Muscle.safeDownCast(muscles.get(i))
        if muscle is None:
            raise SystemExit(f"{muscles.get(i).getName()} is not a Thelen2003Muscle")
        out.append(muscle)
    return out


def properties(muscle):
    record = {
        "max_isometric_force": muscle.getMaxIsometricForce(),
        "optimal_fiber_length": muscle.getOptimalFiberLength(),
        "tendon_slack_length": muscle.getTendonSlackLength(),
        "pennation_angle_at_optimal": muscle.getPennationAngleAtOptimalFiberLength(),
        "max_contraction_velocity": muscle.getMaxContractionVelocity(),
    }
    for name in THELEN_PROPERTIES:
        record[name] = getattr(muscle, "get_" + name)()
    record["minimum_fiber_length"] = muscle.getMinimumFiberLength()
    return record


def random_state(rng, model, state):
    """Coordinates and speeds: pelvis at its default pose and at rest, the legs random."""
    q, u = {}, {}
    for c in [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]:
        name = c.getName()
        if c.getLocked(state):
            continue
        kind = next((k for k in RANGES if name.startswith(k)), None)
        if kind is None:
            q[name], u[name] = c.getDefaultValue(), 0.0
        else:
            q[name] = float(rng.uniform(*RANGES[kind]))
            u[name] = float(rng.uniform(-SPEED_RAD_PER_S, SPEED_RAD_PER_S))
        c.setValue(state, q[name], False)
        c.setSpeedValue(state, u[name])
    model.realizeVelocity(state)
    return q, u


def sample(muscle, state):
    return {
        "muscle": muscle.getName(),
        "activation": muscle.getStateVariableValue(state, "activation"),
        "fiber_length_state": muscle.getStateVariableValue(state, "fiber_length"),
        "length": muscle.getLength(state),
        "lengthening_speed": muscle.getLengtheningSpeed(state),
        "fiber_length": muscle.getFiberLength(state),
        "fiber_velocity": muscle.getFiberVelocity(state),
        "tendon_force": muscle.getTendonForce(state),
        "fiber_force": muscle.getFiberForce(state),
        "active_fiber_force": muscle.getActiveFiberForce(state),
        "passive_fiber_force": muscle.getPassiveFiberForce(state),
        "pennation_angle": muscle.getPennationAngle(state),
        "tendon_length": muscle.getTendonLength(state),
        "normalized_fiber_length": muscle.getNormalizedFiberLength(state),
        "active_force_length_multiplier": muscle.getActiveForceLengthMultiplier(state),
        "force_velocity_multiplier": muscle.getForceVelocityMultiplier(state),
    }


def failed_equilibria(model, state, muscles):
    """The muscles whose equilibrium OpenSim cannot find at this state, with their inputs."""
    model.realizeVelocity(state)
    failed = []
    for muscle in muscles:
        inputs = {
            "muscle": muscle.getName(),
            "activation": muscle.getStateVariableValue(state, "activation"),
            "length": muscle.getLength(state),
            "lengthening_speed": muscle.getLengtheningSpeed(state),
        }
        try:
            muscle.computeInitialFiberEquilibrium(state)
        except Exception as error:
            print(f"opensim_thelen_reference: {muscle.getName()} does not equilibrate (state drawn again): "
                  f"{str(error).strip().splitlines()[0]}", file=sys.stderr)
            failed.append(inputs)
    return failed


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--if-stale", action="store_true", help="do nothing when OUT/thelen.json is from this script")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
    target = args.out / "thelen.json"
    if args.if_stale and target.exists():
        try:
            if json.loads(target.read_text()).get("script_sha256") == digest:
                return
        except json.JSONDecodeError:
            pass
    osim.Logger.setLevelString("error")
    path = fetch_osim_rl(args.out) / MODEL
    model = osim.Model(str(path))
    state = model.initSystem()
    muscles = thelen_muscles(model)
    rng = np.random.default_rng(SEED)
    samples, equilibria, states, failures = [], [], [], []
    while len(states) < STATES:
        q, u = random_state(rng, model, state)
        activations = rng.uniform(*ACTIVATION_RANGE, size=len(muscles))
        factors = rng.uniform(*FIBER_FACTOR_RANGE, size=len(muscles))
        for muscle, a in zip(muscles, activations):
            muscle.setActivation(state, float(a))
        try:
            model.equilibrateMuscles(state)
        except Exception:  # MuscleCannotEquilibrate, wrapped by the bindings
            failures.extend(failed_equilibria(model, state, muscles))
            continue
        index = len(states)
        states.append({"q": q, "u": u})
        for muscle in muscles:
            if index < EQUILIBRIUM_STATES:
                equilibria.append({
                    "muscle": muscle.getName(),
                    "state": index,
                    "activation": muscle.getStateVariableValue(state, "activation"),
                    "length": muscle.getLength(state),
                    "lengthening_speed": muscle.getLengtheningSpeed(state),
                    "fiber_length": muscle.getStateVariableValue(state, "fiber_length"),
                })
        for muscle, factor in zip(muscles, factors):
            muscle.setFiberLength(state, muscle.getStateVariableValue(state, "fiber_length") * float(factor))
        model.realizeDynamics(state)
        for muscle in muscles:
            record = sample(muscle, state)
            record["state"] = index
            samples.append(record)
    result = {
        "script_sha256": digest,
        "opensim_version": osim.GetVersion(),
        "seed": SEED,
        # Files under OUT are recorded relative to it, so the cache can move.
        "model": os.path.relpath(path, args.out),
        "equilibrium_failures": failures,
        "muscles": {m.getName(): properties(m) for m in muscles},
        "states": states,
        "samples": samples,
        "equilibria": equilibria,
    }
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(target)


if __name__ == "__main__":
    main()
