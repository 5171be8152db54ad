"""Gymnasium's Pendulum-v1 from given starts under given torques, as JSON on stdout.

The reference for sim-core's `task::pendulum` (tests/tests/pendulum.rs): each case sets the
unwrapped environment's state (θ, θ̇) and applies a torque sequence; the script prints every
observation (cos θ, sin θ, θ̇), reward and truncation flag. Usage: python this.py < cases.json
where cases.json is [{"angle": θ0, "speed": θ̇0, "torques": [u0, u1, ...]}, ...].
"""
import json
import sys

import gymnasium
import numpy as np


def run(case):
    env = gymnasium.make("Pendulum-v1")
    env.reset(seed=0)
    env.unwrapped.state = np.array([case["angle"], case["speed"]], dtype=np.float64)
    steps = []
    for u in case["torques"]:
        obs, reward, terminated, truncated, _ = env.step(np.array([u], dtype=np.float64))
        state = env.unwrapped.state
        steps.append(
            {
                "angle": float(state[0]),
                "speed": float(state[1]),
                "observation": [float(x) for x in obs],
                "reward": float(reward),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
            }
        )
    return steps


def main():
    cases = json.load(sys.stdin)
    json.dump({"gymnasium": gymnasium.__version__, "cases": [run(c) for c in cases]}, sys.stdout)


if __name__ == "__main__":
    main()
