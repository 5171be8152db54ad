#!/usr/bin/env python3
"""Speed of sim-core against OpenSim 4.6 on Human0914 with its 14 muscles (issue 3, check 2).

Both simulate the scenario of the forward agreement test (tests/tests/opensim_muscles.rs):
0.3 s from SCONE's InitStateGait10.sto with every excitation held at 0.05, on one core.

* OpenSim: RungeKuttaMerson at accuracy 1e-5 (the reference of the agreement test) and at
  1e-3 (looser, to show the ratio is not an artefact of a tight tolerance; its RMS difference
  to 1e-5 is printed). Model loading, initSystem and equilibrateMuscles are not timed; the best
  of --repeats integrations counts.
* sim-core: `gait bench sim` with its default integrator and step (1 ms, the settings the
  agreement test runs every model with), `--episodes` repetitions of the 0.3 s from the same
  start, then at 2 ms, the largest step at which Human0914 passes check 1 (the agreement test
  runs Human0914 at 2 ms too).

Prints each realtime factor (simulated seconds per wall second) and the ratios. Usage:
    python scripts/speed_vs_opensim.py --gait PATH_TO_GAIT [--episodes N] [--repeats N]
(scripts/bench_vs_opensim.sh builds gait and runs this.)
"""
import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

import opensim as osim

sys.path.insert(0, str(Path(__file__).resolve().parent))
import opensim_muscle_reference as reference  # noqa: E402

SAMPLE_S = 0.01


def opensim_run(path, accuracy):
    """(wall seconds of the integration, coordinates sampled every 10 ms)."""
    model, state, _ = reference.forward_start(path)
    manager = reference.manager_for(model, state, accuracy)
    coords = reference.free_coordinates(model, state)
    samples = []
    start = time.perf_counter()
    for k in range(1, round(reference.DURATION_S / SAMPLE_S) + 1):
        state = manager.integrate(k * SAMPLE_S)
        samples.append([c.getValue(state) for c in coords])
    wall = time.perf_counter() - start
    return wall, samples


def rms_degrees(a, b):
    """Worst RMS over coordinates of the difference of two sampled runs, degrees."""
    worst = 0.0
    for i in range(len(a[0])):
        mean_square = sum((x[i] - y[i]) ** 2 for x, y in zip(a, b)) / len(a)
        worst = max(worst, mean_square ** 0.5)
    return worst * 180.0 / 3.141592653589793


def gait_bench(gait, model, init, episodes, extra):
    command = [str(gait), "bench", "sim", "--model", str(model), "--init", str(init),
               "--controls", str(reference.EXCITATION), "--duration", str(reference.DURATION_S),
               "--episodes", str(episodes), *extra]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    factor = float(re.search(r"realtime_factor=([0-9.eE+-]+)", output).group(1))
    settings = output.splitlines()[0]
    return factor, settings


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gait", required=True, type=Path, help="the gait binary (release build)")
    parser.add_argument("--episodes", type=int, default=3000, help="0.3 s episodes timed in gait")
    parser.add_argument("--repeats", type=int, default=3, help="OpenSim integrations per accuracy")
    args = parser.parse_args()
    osim.Logger.setLevelString("error")
    data = reference.base.shared_dir() / "data" / "models"
    model, init = data / "Human0914.osim", data / "InitStateGait10.sto"

    opensim = {}
    for accuracy in (1e-5, 1e-3):
        runs = [opensim_run(model, accuracy) for _ in range(args.repeats)]
        wall = min(w for w, _ in runs)
        opensim[accuracy] = (reference.DURATION_S / wall, runs[0][1])
        print(f"OpenSim {osim.GetVersion()} RungeKuttaMerson accuracy {accuracy:g}: "
              f"best of {args.repeats}: {wall:.3f} s wall for {reference.DURATION_S} s, "
              f"realtime factor {opensim[accuracy][0]:.2f}")
    print(f"OpenSim accuracy 1e-3 vs 1e-5: worst RMS {rms_degrees(opensim[1e-3][1], opensim[1e-5][1]):.4f} deg "
          "(check 1 allows 1 deg)")

    baseline = opensim[1e-5][0]
    loose = opensim[1e-3][0]
    ratios = []
    for label, extra in (("default 1 ms step (passes check 1 on all three models)", []),
                         ("2 ms step (the largest passing check 1 on Human0914)", ["--dt", "0.002"])):
        factor, settings = gait_bench(args.gait, model, init, args.episodes, extra)
        ratios.append((factor / baseline, factor / loose))
        print(f"gait bench sim, {label}: {settings}")
        print(f"  realtime factor {factor:.1f}: {factor / baseline:.0f}x OpenSim at 1e-5, "
              f"{factor / loose:.0f}x OpenSim at 1e-3")
    print(f"ratio={ratios[1][0]:.0f} (Human0914 at 2 ms against OpenSim at its reference accuracy 1e-5; "
          f"{ratios[1][1]:.0f} against 1e-3; at 1 ms {ratios[0][0]:.0f} and {ratios[0][1]:.0f}; "
          "required >= 300, aim >= 1000)")


if __name__ == "__main__":
    main()
