#!/usr/bin/env python3
"""Muscle reference values from OpenSim 4.6 for the sim-core muscle agreement tests.

For Human0914.osim (14 Millard2012EquilibriumMuscle) and osim-rl 3.0.11's gait9dof18musc.osim and
gait9dof18musc_pros_20180507.osim (Thelen2003Muscle), this writes OUT/muscles.json:

* geometry: at >= 1000 seeded random poses and speeds per model, every muscle's path length,
  lengthening speed and moment arm about every free coordinate;
* millard (Human0914 only): at seeded random poses, speeds, activations and fibre lengths (the
  equilibrium fibre length times a random factor in [0.9, 1.1]), each muscle's fibre velocity,
  tendon, fibre, active and passive fibre force, pennation and multipliers, and for some states
  the equilibrium fibre length OpenSim's equilibrateMuscles computes; the same samples with
  every muscle's tendon rigid (millard_rigid_tendon) and without fibre damping
  (millard_undamped, OpenSim's other formulation);
* forward: a 0.3 s simulation from SCONE's InitStateGait10.sto with every excitation held at
  0.05 (activations from the file where it names the muscle, fibre lengths from
  equilibrateMuscles at the start), RungeKuttaMerson at accuracy 1e-5, sampled at 100 Hz:
  coordinates, activations and fibre lengths; repeated at 1e-6 to record OpenSim's own
  convergence error.

Usage: python scripts/opensim_muscle_reference.py --out DIR [--if-stale]
"""
import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).resolve().parent))
import opensim_reference as base  # noqa: E402  (shared helpers: model download, state setting)

SEED = 20261215
GEOMETRY_POSES = 1000
CONTRACTION_STATES = 200
EQUILIBRIUM_STATES = 40
EXCITATION = 0.05
DEFAULT_ACTIVATION = 0.05  # for muscles the state file does not name (OpenSim and SCONE default)
DURATION_S = 0.3
SAMPLE_S = 0.01
ACCURACY = 1e-5


def muscles(model):
    ms = model.getMuscles()
    return [ms.get(i) for i in range(ms.getSize())]


def free_coordinates(model, state):
    return [c for c in base.coordinates(model) if not c.getLocked(state)]


def geometry(path, rng):
    model, state = base.load(path)
    coords = free_coordinates(model, state)
    out = []
    for k in range(GEOMETRY_POSES):
        q, u = base.random_pose(rng, model, state)
        base.set_state(model, state, q, u)
        record = {"q": q, "u": u, "muscles": {}}
        for m in muscles(model):
            arms = {c.getName(): m.computeMomentArm(state, c) for c in coords}
            record["muscles"][m.getName()] = {
                "length": m.getLength(state),
                "lengthening_speed": m.getLengtheningSpeed(state),
                "moment_arms": {n: r for n, r in arms.items() if r != 0.0},
            }
        out.append(record)
    return out


def muscle_properties(m):
    props = {
        "max_isometric_force": m.getMaxIsometricForce(),
        "optimal_fiber_length": m.getOptimalFiberLength(),
        "tendon_slack_length": m.getTendonSlackLength(),
        "pennation_angle_at_optimal": m.getPennationAngleAtOptimalFiberLength(),
        "max_contraction_velocity": m.getMaxContractionVelocity(),
    }
    millard = osim.Millard2012EquilibriumMuscle.safeDownCast(m)
    if millard is not None:
        props["fiber_damping"] = millard.getFiberDamping()
        props["minimum_fiber_length"] = millard.getMinimumFiberLength()
        props["active_force_length_minimum_value"] = millard.getActiveForceLengthCurve().getMinValue()
    return props


def muscle_sample(m, state):
    """What OpenSim reports of muscle `m` at a state realized to dynamics."""
    return {
        "activation": m.getActivation(state),
        "path_length": m.getLength(state),
        "lengthening_speed": m.getLengtheningSpeed(state),
        "fiber_length": m.getFiberLength(state),
        "fiber_velocity": m.getFiberVelocity(state),
        "tendon_force": m.getTendonForce(state),
        "fiber_force": m.getFiberForce(state),
        "active_fiber_force": m.getActiveFiberForce(state),
        "passive_fiber_force": m.getPassiveFiberForce(state),
        "pennation_angle": m.getPennationAngle(state),
        "tendon_length": m.getTendonLength(state),
        "active_force_length_multiplier": m.getActiveForceLengthMultiplier(state),
        "force_velocity_multiplier": m.getForceVelocityMultiplier(state),
    }


def contraction(path, rng):
    model, state = base.load(path)
    out = {"properties": {m.getName(): muscle_properties(m) for m in muscles(model)}, "states": [], "equilibrium": []}
    for k in range(CONTRACTION_STATES + EQUILIBRIUM_STATES):
        q, u = base.random_pose(rng, model, state, gait_like=True)
        q["pelvis_ty"] = 1.5  # feet in the air: no contact needed here
        base.set_state(model, state, q, u)
        activation = {m.getName(): float(rng.uniform(0.02, 1.0)) for m in muscles(model)}
        for m in muscles(model):
            m.setActivation(state, activation[m.getName()])
        model.equilibrateMuscles(state)
        equilibrium = {m.getName(): m.getFiberLength(state) for m in muscles(model)}
        if k >= CONTRACTION_STATES:
            model.realizeVelocity(state)
            out["equilibrium"].append({
                "q": q, "u": u, "activation": activation, "fiber_length": equilibrium,
                "path": {m.getName(): [m.getLength(state), m.getLengtheningSpeed(state)] for m in muscles(model)},
            })
            continue
        for m in muscles(model):
            # The typed setter also invalidates the muscle's cached length information.
            osim.Millard2012EquilibriumMuscle.safeDownCast(m).setFiberLength(
                state, equilibrium[m.getName()] * float(rng.uniform(0.9, 1.1)))
        model.realizeDynamics(state)
        record = {"q": q, "u": u, "muscles": {}}
        for m in muscles(model):
            record["muscles"][m.getName()] = dict(
                muscle_sample(m, state), fiber_length_state=m.getStateVariableValue(state, "fiber_length"))
        out["states"].append(record)
    return out


def variant_states(path, rng, configure, fiber_state):
    """CONTRACTION_STATES states of Human0914 with every Millard muscle changed by
    `configure(muscle)` before initSystem (rigid tendon, or no fibre damping): random poses,
    speeds and activations; with `fiber_state`, the fibre length state at 0.9–1.1 times its
    equilibrium. Returns the muscles' properties and samples like `contraction`."""
    model = osim.Model(str(path))
    for m in muscles(model):
        configure(osim.Millard2012EquilibriumMuscle.safeDownCast(m))
    state = model.initSystem()
    out = {"properties": {m.getName(): muscle_properties(m) for m in muscles(model)}, "states": [],
           "skipped_without_equilibrium": 0}
    while len(out["states"]) < CONTRACTION_STATES:
        q, u = base.random_pose(rng, model, state, gait_like=True)
        q["pelvis_ty"] = 1.5
        base.set_state(model, state, q, u)
        for m in muscles(model):
            m.setActivation(state, float(rng.uniform(0.02, 1.0)))
        if fiber_state:
            try:
                model.equilibrateMuscles(state)
            except RuntimeError:
                # The undamped formulation has no equilibrium for some random states; OpenSim
                # gives up on those, and so does this sample.
                out["skipped_without_equilibrium"] += 1
                continue
            for m in muscles(model):
                millard = osim.Millard2012EquilibriumMuscle.safeDownCast(m)
                millard.setFiberLength(state, m.getFiberLength(state) * float(rng.uniform(0.9, 1.1)))
        model.realizeDynamics(state)
        record = {"muscles": {}}
        for m in muscles(model):
            record["muscles"][m.getName()] = dict(
                muscle_sample(m, state), fiber_length_state=m.getFiberLength(state))
        out["states"].append(record)
    return out


def forward_start(path):
    """Human0914-style forward-simulation start: every excitation held at EXCITATION by a
    PrescribedController, coordinates and speeds from InitStateGait10.sto, activations from the
    file where it names the muscle, fibre lengths from equilibrateMuscles. Returns the model,
    its state and the initial values set."""
    model = osim.Model(str(path))
    controller = osim.PrescribedController()
    for m in muscles(model):
        controller.addActuator(m)
        controller.prescribeControlForActuator(m.getName(), osim.Constant(EXCITATION))
    model.addController(controller)
    state = model.initSystem()
    init = base.read_sto_row(base.shared_dir() / "data" / "models" / "InitStateGait10.sto")
    names = {c.getName() for c in base.coordinates(model)}
    q = {n: init[n] for n in names if n in init}
    u = {n: init[n + "_u"] for n in names if n + "_u" in init}
    state.setTime(0.0)
    base.set_state(model, state, q, u)
    activation = {}
    for m in muscles(model):
        a = init.get(m.getName() + ".activation", DEFAULT_ACTIVATION)
        m.setActivation(state, a)
        activation[m.getName()] = a
    model.equilibrateMuscles(state)
    fiber = {m.getName(): m.getFiberLength(state) for m in muscles(model)}
    return model, state, {"q": q, "u": u, "activation": activation, "fiber_length": fiber}


def manager_for(model, state, accuracy):
    """OpenSim's RungeKuttaMerson at `accuracy`, started at `state`."""
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.initialize(state)
    return manager


def forward(path, accuracy):
    model, state, init = forward_start(path)
    manager = manager_for(model, state, accuracy)
    coords = free_coordinates(model, state)
    series = {"times": [], "q": {c.getName(): [] for c in coords},
              "activation": {m.getName(): [] for m in muscles(model)},
              "fiber_length": {m.getName(): [] for m in muscles(model)}}
    for k in range(round(DURATION_S / SAMPLE_S) + 1):
        if k > 0:
            state = manager.integrate(k * SAMPLE_S)
        series["times"].append(state.getTime())
        for c in coords:
            series["q"][c.getName()].append(c.getValue(state))
        for m in muscles(model):
            series["activation"][m.getName()].append(m.getActivation(state))
            series["fiber_length"][m.getName()].append(m.getFiberLength(state))
    series["init"] = init
    return series


def forward_with_convergence(path):
    result = forward(path, ACCURACY)
    tighter = forward(path, ACCURACY / 10)
    result["convergence"] = {
        "q": max(max(abs(a - b) for a, b in zip(v, tighter["q"][n])) for n, v in result["q"].items()),
        "activation": max(max(abs(a - b) for a, b in zip(v, tighter["activation"][n])) for n, v in result["activation"].items()),
    }
    result["accuracy"] = ACCURACY
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--if-stale", action="store_true")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(Path(__file__).read_bytes() + Path(base.__file__).read_bytes()).hexdigest()
    target = args.out / "muscles.json"
    if args.if_stale and target.exists():
        try:
            if json.loads(target.read_text()).get("script_sha256") == digest:
                return
        except json.JSONDecodeError:
            pass
    osim.Logger.setLevelString("error")
    models_dir = base.fetch_osim_rl(args.out)
    models = {
        "Human0914": base.shared_dir() / "data" / "models" / "Human0914.osim",
        "gait9dof18musc": models_dir / "gait9dof18musc.osim",
        "gait9dof18musc_pros": models_dir / "gait9dof18musc_pros_20180507.osim",
    }
    rng = np.random.default_rng(SEED)
    result = {"script_sha256": digest, "opensim_version": osim.GetVersion(), "seed": SEED, "excitation": EXCITATION, "models": {}}
    for label, path in models.items():
        print(f"opensim_muscle_reference: {label}", file=sys.stderr)
        entry = {"path": os.path.relpath(path, args.out) if path.is_relative_to(args.out) else str(path)}
        entry["geometry"] = geometry(path, rng)
        if label == "Human0914":
            entry["millard"] = contraction(path, rng)
            entry["millard_rigid_tendon"] = variant_states(
                path, rng, lambda m: m.set_ignore_tendon_compliance(True), fiber_state=False)
            entry["millard_undamped"] = variant_states(
                path, rng, lambda m: m.setFiberDamping(0.0), fiber_state=True)
        entry["forward"] = forward_with_convergence(path)
        result["models"][label] = entry
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(target)


if __name__ == "__main__":
    main()
