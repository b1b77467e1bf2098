"""Steps per second of ppo_adg.py (fixed gamma, adaptive before and after gamma1 and gamma2 meet)
against Stable-Baselines3 PPO, in one run, on CartPole-v1 and Tetris-v0.

    pip install -e .[bench]        # stable-baselines3 (and the other peers)
    python benchmarks/bench_ppo.py [--envs CartPole-v1,Tetris-v0] [--steps 32768] [--repeats 1]

Both learners get the same network (separate actor and critic MLPs, tanh, same sizes), rollout
length, number of envs, epochs, minibatch size and learning settings, one torch thread, CPU.
SB3 runs on its usual DummyVecEnv of single envs and, for Tetris, also on the same batched
TetrisVectorEnv that ppo_adg.py uses (through a small VecEnv adapter below), so the second ratio
compares the learners alone. Adaptive "two critics" is --c 1e-9 (gamma1 and gamma2 never
meet, critic 2 trains throughout); "met" is --c 1 (they meet in the first update).
Each figure is the best of --repeats runs (the machine is shared: best-of is the least noisy).
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import ppo_adg  # noqa: E402

# the rollout/network settings per env: CartPole as CleanRL's, Tetris as ppo_adg.py's defaults
SETTINGS = {
    "CartPole-v1": dict(num_envs=4, num_steps=128, hidden="64,64"),
    "Tetris-v0": dict(num_envs=ppo_adg.Args.num_envs, num_steps=ppo_adg.Args.num_steps, hidden=ppo_adg.Args.hidden),
}


def run_ppo_adg(env_id, steps, gamma, c=0.01):
    s = SETTINGS[env_id]
    with tempfile.TemporaryDirectory() as tmp:
        args = ppo_adg.Args(gamma=gamma, env_id=env_id, total_steps=steps, c=c,
                            run_dir=os.path.join(tmp, "run"), progress=False, **s)
        start = time.perf_counter()
        summary = ppo_adg.train(args)
        wall = time.perf_counter() - start
    return summary["total_steps"] / wall, summary


def sb3_vec_adapter(envs):
    """A gymnasium VectorEnv with same-step autoreset seen as an SB3 VecEnv (Tetris only)."""
    from stable_baselines3.common.vec_env import VecEnv

    class GymnasiumVecEnv(VecEnv):
        def __init__(self):
            super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
            self.seed_value = None

        def reset(self):
            obs, _ = envs.reset(seed=self.seed_value)
            return obs

        def seed(self, seed=None):
            self.seed_value = seed

        def step_async(self, actions):
            self.actions = actions

        def step_wait(self):
            obs, rewards, terminated, truncated, info = envs.step(self.actions)
            done = terminated | truncated
            infos = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(done):
                infos[i] = {"terminal_observation": info["final_obs"][i],
                            "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
            return obs, rewards.astype(np.float32), done, infos

        def close(self):
            envs.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(envs, attr_name, None)] * self.num_envs

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

    return GymnasiumVecEnv()


def run_sb3(env_id, steps, batched=False):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    s, a = SETTINGS[env_id], ppo_adg.Args()
    if env_id.startswith("Tetris"):
        import tetris  # noqa: F401
    if batched:
        venv = sb3_vec_adapter(ppo_adg.make_envs(env_id, s["num_envs"]))
    else:
        venv = make_vec_env(env_id, n_envs=s["num_envs"], seed=1)
    hidden = [int(h) for h in s["hidden"].split(",")]
    model = PPO("MlpPolicy", venv, learning_rate=a.lr, n_steps=s["num_steps"],
                batch_size=s["num_envs"] * s["num_steps"] // a.num_minibatches, n_epochs=a.update_epochs,
                gamma=0.99, gae_lambda=a.gae_lambda, clip_range=a.clip_coef, ent_coef=a.ent_coef,
                vf_coef=a.vf_coef, max_grad_norm=a.max_grad_norm, device="cpu", seed=1, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=hidden, vf=hidden), activation_fn=torch.nn.Tanh))
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - start
    venv.close()
    return model.num_timesteps / wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", default="CartPole-v1,Tetris-v0")
    parser.add_argument("--steps", type=int, default=32768, help="env steps per measurement")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    try:
        import stable_baselines3
    except ImportError:
        sys.exit("stable-baselines3 is missing: pip install -e .[bench]")
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, stable-baselines3 {stable_baselines3.__version__}, 1 torch thread, "
          f"{args.steps} steps per measurement, best of {args.repeats}\n", flush=True)
    rows = []
    for env_id in args.envs.split(","):
        s = SETTINGS[env_id]
        sb3 = {"sb3": lambda: run_sb3(env_id, args.steps)}
        if env_id.startswith("Tetris"):
            sb3["sb3_batched"] = lambda: run_sb3(env_id, args.steps, batched=True)
        ours = {"fixed": lambda: run_ppo_adg(env_id, args.steps, "0.99")[0],
                "adaptive_two_critics": lambda: run_ppo_adg(env_id, args.steps, "adaptive", 1e-9)[0],
                "adaptive_met": lambda: run_ppo_adg(env_id, args.steps, "adaptive", 1.0)[0]}
        best = {}
        for _ in range(args.repeats):  # interleaved, so a change in machine load hits all alike
            for name, fn in {**sb3, **ours}.items():
                sps = fn()
                best[name] = max(best.get(name, 0.0), sps)
                print(f"  {env_id:12s} {name:22s} {sps:8.0f} SPS", flush=True)
        rows.append((env_id, s, best))
    print("\n| env | envs x steps, net | SB3 PPO SPS | ppo_adg fixed SPS | fixed / SB3 | adaptive two critics SPS "
          "| time vs fixed | adaptive met SPS | time vs fixed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for env_id, s, b in rows:
        sb3_text = f"{b['sb3']:.0f}"
        ratio = f"{b['fixed'] / b['sb3']:.2f}x"
        if "sb3_batched" in b:
            sb3_text += f" (batched env: {b['sb3_batched']:.0f})"
            ratio += f" ({b['fixed'] / b['sb3_batched']:.2f}x)"
        print(f"| {env_id} | {s['num_envs']} x {s['num_steps']}, {s['hidden']} | {sb3_text} | {b['fixed']:.0f} | {ratio} "
              f"| {b['adaptive_two_critics']:.0f} | {b['fixed'] / b['adaptive_two_critics']:.2f}x "
              f"| {b['adaptive_met']:.0f} | {b['fixed'] / b['adaptive_met']:.2f}x |")


if __name__ == "__main__":
    main()
