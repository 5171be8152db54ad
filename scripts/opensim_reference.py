#!/usr/bin/env python3
"""Reference values from OpenSim 4.6 for the sim-core agreement tests.

For Human0914.osim (shared/data/models) and osim-rl 3.0.11's gait9dof18musc.osim and
gait9dof18musc_pros_20180507.osim (downloaded from PyPI here), this writes OUT/reference.json:

* poses: at seeded random (q, q-dot) in the coordinate ranges: the mass matrix, the generalized
  forces M*udot with every force off (gravity and Coriolis) and with zero speeds (gravity only),
  body-origin and body-COM positions and velocities, and the whole-body COM;
* contact: at seeded random poses with the feet pushed 1-20 mm into the ground and random speeds
  (approach, separation and slip): each HuntCrossleyForce's force and moment on each body;
* passive: a 0.3 s forward simulation from SCONE's InitStateGait10.sto with all muscles off
  (every other force on), RungeKuttaMerson at accuracy 1e-5, sampled at 100 Hz; the run is
  repeated at 1e-6 and the largest coordinate difference is stored as OpenSim's own
  convergence error ("convergence").

It also writes each model converted to the OpenSim 4 document format (OUT/<model>.v4.osim), so
the tests can check the importer on both formats against the same numbers.

Usage: python scripts/opensim_reference.py --out DIR [--if-stale]
The file records this script's SHA-256; with --if-stale nothing is recomputed when it matches.
"""
import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import opensim as osim

OSIM_RL = "osim-rl==3.0.11"
SEED = 20261214
POSES = 250
CONTACT_STATES = 120
PASSIVE_DURATION_S = 0.3
PASSIVE_SAMPLE_S = 0.01
PASSIVE_ACCURACY = 1e-5


def shared_dir():
    return Path(os.environ.get("GAIT_SHARED_DIR", Path(__file__).resolve().parents[1] / ".." / "shared")).resolve()


def fetch_osim_rl(out):
    """Downloads and unpacks the osim-rl source package; returns its models folder."""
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


def coordinates(model):
    cs = model.getCoordinateSet()
    return [cs.get(i) for i in range(cs.getSize())]


def u_index(model, state):
    """Index of each coordinate's speed in the state's u vector, by probing."""
    index = {}
    coords = coordinates(model)
    for c in coords:
        for other in coords:
            other.setSpeedValue(state, 0.0)
        c.setSpeedValue(state, 1.0)
        u = state.getU()
        index[c.getName()] = [abs(u.get(k)) for k in range(u.size())].index(1.0)
    for c in coords:
        c.setSpeedValue(state, 0.0)
    return index


def set_state(model, state, q, u):
    for c in coordinates(model):
        name = c.getName()
        if name in q and not c.getLocked(state):
            c.setValue(state, q[name], False)
        if name in u and not c.getLocked(state):
            c.setSpeedValue(state, u[name])
    model.realizeVelocity(state)


def vec(v):
    return [v.get(0), v.get(1), v.get(2)]


def load(path, disable=lambda force: False):
    model = osim.Model(str(path))
    forces = model.getForceSet()
    for i in range(forces.getSize()):
        if disable(forces.get(i)):
            forces.get(i).set_appliesForce(False)
    state = model.initSystem()
    return model, state


def is_muscle(force):
    return osim.Muscle.safeDownCast(force) is not None


def random_pose(rng, model, state, gait_like=False):
    q, u = {}, {}
    for c in coordinates(model):
        if c.getLocked(state):
            continue
        name = c.getName()
        lo, hi = c.getRangeMin(), c.getRangeMax()
        if gait_like:
            lo, hi = {
                "pelvis_tilt": (-0.3, 0.3), "pelvis_tx": (-1.0, 1.0), "pelvis_ty": (0.8, 1.0),
            }.get(name, (lo, hi))
            if name.startswith("hip"):
                lo, hi = -0.5, 0.8
            elif name.startswith("knee"):
                lo, hi = -1.2, 0.0
            elif name.startswith("ankle"):
                lo, hi = -0.5, 0.5
        q[name] = float(rng.uniform(lo, hi))
        speed = 3.0 if c.getMotionType() == 1 else 1.5
        u[name] = float(rng.uniform(-speed, speed))
    return q, u


def poses(path, rng):
    model, state = load(path)
    free, free_state = load(path, disable=lambda f: True)
    index = u_index(model, state)
    names = [c.getName() for c in coordinates(model) if not c.getLocked(state)]
    rows = [index[n] for n in names]
    bodies = model.getBodySet()
    out = []
    for k in range(POSES):
        q, u = random_pose(rng, model, state)
        set_state(model, state, q, u)
        matrix = osim.Matrix()
        model.getMatterSubsystem().calcM(state, matrix)
        full = np.array([[matrix.get(i, j) for j in range(matrix.ncol())] for i in range(matrix.nrow())])
        m = full[np.ix_(rows, rows)]

        def generalized(q, u):
            set_state(free, free_state, q, u)
            free.realizeAcceleration(free_state)
            udot = free_state.getUDot()
            return list(m @ np.array([udot.get(i) for i in rows]))

        record = {
            "q": q,
            "u": u,
            "mass_matrix": m.tolist(),
            "gravity_minus_coriolis": generalized(q, u),
            "gravity": generalized(q, {n: 0.0 for n in u}),
            "bodies": {},
            "com": vec(model.calcMassCenterPosition(state)),
            "com_velocity": vec(model.calcMassCenterVelocity(state)),
        }
        for i in range(bodies.getSize()):
            b = bodies.get(i)
            zero = osim.Vec3(0, 0, 0)
            record["bodies"][b.getName()] = {
                "origin": vec(b.getPositionInGround(state)),
                "origin_velocity": vec(b.findStationVelocityInGround(state, zero)),
                "com": vec(b.findStationLocationInGround(state, b.getMassCenter())),
                "com_velocity": vec(b.findStationVelocityInGround(state, b.getMassCenter())),
            }
        out.append(record)
    return {"coordinates": names, "poses": out}


def contact(path, rng):
    model, state = load(path, disable=is_muscle)
    geometry = model.getContactGeometrySet()
    spheres = []
    for i in range(geometry.getSize()):
        sphere = osim.ContactSphere.safeDownCast(geometry.get(i))
        if sphere is not None:
            spheres.append(sphere)
    forces = [model.getForceSet().get(i) for i in range(model.getForceSet().getSize())]
    forces = [f for f in forces if f.getConcreteClassName() == "HuntCrossleyForce"]
    out = []
    for k in range(CONTACT_STATES):
        q, u = random_pose(rng, model, state, gait_like=True)
        if k < 3:  # rest, pressing down, sliding forward: the spec's check situations
            u = {n: 0.0 for n in u}
            u["pelvis_ty"] = [0.0, -0.1, 0.0][k]
            u["pelvis_tx"] = [0.0, 0.0, 0.5][k]
        q["pelvis_ty"] = 0.0
        set_state(model, state, q, u)
        lowest = min(s.getFrame().findStationLocationInGround(state, s.get_location()).get(1) - s.getRadius() for s in spheres)
        depth = float(rng.uniform(0.001, 0.02))
        q["pelvis_ty"] = -lowest - depth
        set_state(model, state, q, u)
        model.realizeDynamics(state)
        record = {"q": q, "u": u, "forces": {}}
        for f in forces:
            labels = f.getRecordLabels()
            values = f.getRecordValues(state)
            per_body = {}
            for i in range(labels.getSize()):
                name, body, kind, axis = labels.get(i).split(".")
                if body == "ground":
                    continue
                per_body.setdefault(body, {})[f"{kind}.{axis}"] = values.get(i)
            record["forces"][f.getName()] = {
                b: [v["force.X"], v["force.Y"], v["torque.Z"]] for b, v in per_body.items()
            }
        out.append(record)
    return out


def read_sto_row(path):
    lines = Path(path).read_text().splitlines()
    end = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    labels = lines[end + 1].split()
    values = [float(v) for v in lines[end + 2].split()]
    return dict(zip(labels, values))


def passive(path, accuracy=PASSIVE_ACCURACY):
    model, state = load(path, disable=is_muscle)
    init = read_sto_row(shared_dir() / "data" / "models" / "InitStateGait10.sto")
    names = {c.getName() for c in coordinates(model)}
    q = {n: init[n] for n in names if n in init}
    u = {n: init[n + "_u"] for n in names if n + "_u" in init}
    state.setTime(0.0)
    set_state(model, state, q, u)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.initialize(state)
    coords = [c for c in coordinates(model) if not c.getLocked(state)]
    times, values, speeds = [], {c.getName(): [] for c in coords}, {c.getName(): [] for c in coords}
    steps = round(PASSIVE_DURATION_S / PASSIVE_SAMPLE_S)
    for k in range(steps + 1):
        if k > 0:
            state = manager.integrate(k * PASSIVE_SAMPLE_S)
        times.append(state.getTime())
        for c in coords:
            values[c.getName()].append(c.getValue(state))
            speeds[c.getName()].append(c.getSpeedValue(state))
    return {"init": {"q": q, "u": u}, "times": times, "q": values, "u": speeds, "accuracy": accuracy}


def passive_with_convergence(path):
    result = passive(path)
    tighter = passive(path, PASSIVE_ACCURACY / 10)
    result["convergence"] = {
        name: max(abs(a - b) for a, b in zip(series, tighter["q"][name])) for name, series in result["q"].items()
    }
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--if-stale", action="store_true", help="do nothing when OUT/reference.json is from this script")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
    target = args.out / "reference.json"
    if args.if_stale and target.exists():
        try:
            if json.loads(target.read_text()).get("script_sha256") == digest:
                return
        except json.JSONDecodeError:
            pass
    osim.Logger.setLevelString("error")
    models_dir = fetch_osim_rl(args.out)
    models = {
        "Human0914": shared_dir() / "data" / "models" / "Human0914.osim",
        "gait9dof18musc": models_dir / "gait9dof18musc.osim",
        "gait9dof18musc_pros": models_dir / "gait9dof18musc_pros_20180507.osim",
    }
    rng = np.random.default_rng(SEED)
    result = {"script_sha256": digest, "opensim_version": osim.GetVersion(), "seed": SEED, "models": {}}
    for label, path in models.items():
        print(f"opensim_reference: {label} ({path.name})", file=sys.stderr)
        v4 = args.out / f"{label}.v4.osim"
        converted = osim.Model(str(path))
        converted.initSystem()
        converted.printToXML(str(v4))
        # Files under OUT are recorded relative to it, so the cache can move.
        entry = {"path": os.path.relpath(path, args.out) if path.is_relative_to(args.out) else str(path),
                 "path_v4": v4.name}
        entry.update(poses(path, rng))
        entry["contact"] = contact(path, rng)
        entry["passive"] = passive_with_convergence(path)
        result["models"][label] = entry
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(target)


if __name__ == "__main__":
    main()
