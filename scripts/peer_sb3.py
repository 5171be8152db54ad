#!/usr/bin/env python3
"""The peer of gait-rl's throughput benchmark (scripts/bench_service.sh, section 4):
stable-baselines3 PPO or DDPG training on Gymnasium's MuJoCo Walker2d-v5 for a wall-clock
budget, printing one JSON line with its rates.

Runs in the peer environment (scripts/peer_env.sh prints its python):

    "$(scripts/peer_env.sh)" scripts/peer_sb3.py --algorithm ppo --seconds 60

The settings follow gait-rl's configs where SB3 has the same knob:

* PPO (configs/walk_torque_ppo.toml and the learner's defaults): 4096 env steps per update
  (2 environments × n_steps 2048), 10 epochs of minibatches of 256, γ 0.995, GAE λ 0.95,
  clip 0.2, advantages normalised, no entropy bonus, value coefficient 0.5, gradient norm
  0.5, initial log σ −0.5, tanh, separate policy and value MLPs of --hidden × 2 (the
  issue's 2 × 512; SB3's MlpPolicy has no shared layers: its features extractor is a
  Flatten). SB3 has one Adam for both networks: learning rate 3e-4 (gait-rl's policy rate;
  its value rate 1e-3 has no SB3 counterpart; rates do not change the throughput).
* DDPG (configs/walk_torque_ddpg.toml): one environment, one gradient step per env step
  (train_freq 1, gradient_steps 1), batch 128, replay 50,000, learning_starts 10,000,
  γ 0.99, τ 0.001, Ornstein–Uhlenbeck noise θ 0.15, σ 0.2 per step (dt 1, as gait-rl's
  x ← x − θx + σ·N(0, 1)), tanh actor and critic of --hidden × 2; one learning rate 3e-4
  for both (SB3 has one; gait-rl's critic uses 3e-3). Before learning_starts SB3 steps with
  uniform random actions.
* Both normalise observations by running mean and variance, clipped at 10 (VecNormalize,
  as gait-rl's learner does by default; rewards not normalised); --no-normalize turns it off.

Vectorised environments: DummyVecEnv (both environments stepped in the training process)
by default. On 2 cores a SubprocVecEnv's pipe round trip per step costs more than a
Walker2d step (tens of µs), and its workers would compete with torch's 2 threads during
the update; --vec-env subproc measures the other choice.

Torch threads: torch.set_num_threads(--threads), default 2 (this machine's cores; gait-rl's
learner uses libtorch's default, one thread per core). Device: CPU.

Rates. `env_steps_per_s` is the whole run's average: every env step taken, over the wall
time from building the environments to the stop (like gait-rl's metrics.csv, start-up
included). `steady_env_steps_per_s` leaves out the start: for PPO it is measured from the
end of the first rollout and update to the start of the last complete rollout (whole
rollout + update cycles only); for DDPG from the step after learning_starts (the first
gradient step) to the stop, and `steady_gradient_steps_per_s` over the same time. The run
stops at the first env step after --seconds.
"""

import argparse
import json
import os
import sys
import time


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algorithm", choices=["ppo", "ddpg"], required=True)
    parser.add_argument("--seconds", type=float, default=60.0, help="wall-clock budget (s)")
    parser.add_argument("--hidden", type=int, default=512, help="width of both hidden layers")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    parser.add_argument("--env", default="Walker2d-v5")
    parser.add_argument("--vec-env", choices=["dummy", "subproc"], default="dummy",
                        help="PPO's vectorised environments (DDPG uses one environment)")
    parser.add_argument("--batch-size", type=int, default=None,
                        help="DDPG transitions per gradient step (default 128) or PPO "
                             "minibatch (default 256)")
    parser.add_argument("--learning-starts", type=int, default=10_000,
                        help="DDPG: transitions before the first gradient step")
    parser.add_argument("--no-normalize", action="store_true",
                        help="no observation normalisation (VecNormalize)")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.hidden <= 0 or args.threads <= 0:
        parser.error("--seconds, --hidden and --threads must be positive")
    return args


PPO_BATCH_STEPS = 4096  # configs/walk_torque_ppo.toml: batch_steps
PPO_ENVS = 2


def main(argv):
    args = parse_args(argv)
    start = time.perf_counter()
    load_start = os.getloadavg()

    import numpy as np
    import torch
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3 import DDPG, PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    torch.set_num_threads(args.threads)
    hidden = [args.hidden, args.hidden]
    imported = time.perf_counter()

    class Budget(BaseCallback):
        """Stops at the first env step after the budget; records the steady-state marks."""

        def __init__(self, seconds, learning_starts):
            super().__init__()
            self.seconds = seconds
            self.learning_starts = learning_starts
            self.rollout_starts = []  # PPO: (time, env steps) at each rollout's start
            self.mark = None  # DDPG: (time, env steps, gradient steps) at learning_starts
            self.end = None

        def _on_rollout_start(self):
            if args.algorithm == "ppo":
                self.rollout_starts.append((time.perf_counter(), self.num_timesteps))

        def _on_step(self):
            now = time.perf_counter()
            if self.mark is None and self.num_timesteps > self.learning_starts:
                self.mark = (now, self.num_timesteps, self.model._n_updates)
            if now - built >= self.seconds:
                self.end = (now, self.num_timesteps, self.model._n_updates)
                return False
            return True

    built = time.perf_counter()  # the budget counts from building the environments
    if args.algorithm == "ppo":
        vec_env_cls = DummyVecEnv if args.vec_env == "dummy" else SubprocVecEnv
        env = make_vec_env(args.env, n_envs=PPO_ENVS, seed=args.seed, vec_env_cls=vec_env_cls)
        n_envs = PPO_ENVS
    else:
        env = make_vec_env(args.env, n_envs=1, seed=args.seed, vec_env_cls=DummyVecEnv)
        n_envs = 1
    if not args.no_normalize:
        env = VecNormalize(env, norm_obs=True, norm_reward=False, clip_obs=10.0)

    if args.algorithm == "ppo":
        batch = args.batch_size or 256
        model = PPO(
            "MlpPolicy", env,
            n_steps=PPO_BATCH_STEPS // PPO_ENVS, batch_size=batch, n_epochs=10,
            gamma=0.995, gae_lambda=0.95, clip_range=0.2, learning_rate=3e-4,
            ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, normalize_advantage=True,
            policy_kwargs=dict(net_arch=dict(pi=hidden, vf=hidden),
                               activation_fn=torch.nn.Tanh, log_std_init=-0.5),
            seed=args.seed, device="cpu", verbose=0,
        )
        callback = Budget(args.seconds, learning_starts=-1)
    else:
        batch = args.batch_size or 128
        action_dim = env.action_space.shape[0]
        noise = OrnsteinUhlenbeckActionNoise(
            mean=np.zeros(action_dim), sigma=0.2 * np.ones(action_dim), theta=0.15, dt=1.0)
        model = DDPG(
            "MlpPolicy", env,
            learning_rate=3e-4, buffer_size=50_000, learning_starts=args.learning_starts,
            batch_size=batch, tau=0.001, gamma=0.99, train_freq=1, gradient_steps=1,
            action_noise=noise,
            policy_kwargs=dict(net_arch=dict(pi=hidden, qf=hidden),
                               activation_fn=torch.nn.Tanh),
            seed=args.seed, device="cpu", verbose=0,
        )
        callback = Budget(args.seconds, learning_starts=args.learning_starts)

    model.learn(total_timesteps=10**12, callback=callback)
    stop = time.perf_counter()
    env.close()
    end_time, env_steps, gradient_steps = callback.end or (stop, model.num_timesteps,
                                                           model._n_updates)
    wall = end_time - built
    result = {
        "peer": "stable-baselines3",
        "sb3_version": sb3.__version__,
        "torch_version": torch.__version__,
        "gymnasium_version": gym.__version__,
        "algorithm": args.algorithm,
        "env": args.env,
        "hidden": hidden,
        "activation": "tanh",
        "n_envs": n_envs,
        "vec_env": args.vec_env if args.algorithm == "ppo" else "dummy",
        "normalize_observations": not args.no_normalize,
        "batch_size": batch,
        "torch_threads": torch.get_num_threads(),
        "seed": args.seed,
        "budget_seconds": args.seconds,
        "import_seconds": round(imported - start, 3),
        "env_steps": int(env_steps),
        "wall_seconds": round(wall, 3),
        "env_steps_per_s": round(env_steps / wall, 1),
        "steady_env_steps": None,
        "steady_seconds": None,
        "steady_env_steps_per_s": None,
    }
    if args.algorithm == "ppo":
        marks = callback.rollout_starts
        result["ppo_updates"] = max(len(marks) - 1, 0)
        result["gradient_steps"] = int(model._n_updates)
        if len(marks) >= 3:  # from the second rollout's start to the last one's
            (t0, s0), (t1, s1) = marks[1], marks[-1]
            result.update(steady_env_steps=s1 - s0, steady_seconds=round(t1 - t0, 3),
                          steady_env_steps_per_s=round((s1 - s0) / (t1 - t0), 1))
    else:
        result["learning_starts"] = args.learning_starts
        result["gradient_steps"] = int(gradient_steps)
        result["gradient_steps_per_s"] = round(gradient_steps / wall, 1)
        result["steady_gradient_steps_per_s"] = None
        if callback.mark is not None and end_time > callback.mark[0]:
            t0, s0, g0 = callback.mark
            dt = end_time - t0
            result.update(steady_env_steps=env_steps - s0, steady_seconds=round(dt, 3),
                          steady_env_steps_per_s=round((env_steps - s0) / dt, 1),
                          steady_gradient_steps_per_s=round((gradient_steps - g0) / dt, 1))
    result["load_average_start"] = [round(x, 2) for x in load_start]
    result["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
