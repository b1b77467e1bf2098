"""Steps per second of ppo_adg.py (fixed gamma, adaptive before and after gamma1 and gamma2 meet)
against Stable-Baselines3 PPO, in one run, on CartPole-v1 and Tetris-v0 (today's default learner,
and the MLP default it replaced).

    pip install -e .[bench]        # stable-baselines3 (and the other peers)
    python benchmarks/bench_ppo.py [--rows CartPole-v1,Tetris-v0,Tetris-v0-mlp] [--steps 32768] \\
        [--repeats 1]

Both learners get the same networks (separate actor and critic: MLPs with tanh for CartPole and the
old Tetris default; on Tetris ppo_adg.py's ColumnNet itself, put into SB3's policy through a custom
extractor, its heads used as SB3's action and value nets), rollout length, number of envs, epochs,
minibatch size and learning settings, one torch thread, CPU.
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

# row: (env, the rollout/network settings): CartPole as CleanRL's, Tetris as ppo_adg.py's defaults
# and as its defaults before the learner search (MLP 128-128, 16 envs, 4 minibatches)
SETTINGS = {
    "CartPole-v1": ("CartPole-v1", dict(num_envs=4, num_steps=128, num_minibatches=4, net="mlp",
                                        hidden="64,64")),
    "Tetris-v0": ("Tetris-v0", dict(num_envs=ppo_adg.Args.num_envs,
                                    num_steps=ppo_adg.Args.num_steps,
                                    num_minibatches=ppo_adg.Args.num_minibatches, net="columns",
                                    hidden=ppo_adg.Args.hidden)),
    "Tetris-v0-mlp": ("Tetris-v0", dict(num_envs=16, num_steps=128, num_minibatches=4, net="mlp",
                                        hidden="128,128")),
}


def run_ppo_adg(row, steps, gamma, c=0.01):
    env_id, s = SETTINGS[row]
    with tempfile.TemporaryDirectory() as tmp:
        args = ppo_adg.Args(gamma=gamma, env_id=env_id, total_steps=steps, c=c, eval_every=0,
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


def column_policy(obs_shape, channels, n_actions):
    """SB3's ActorCriticPolicy with ppo_adg.ColumnNet as actor and critic: the extractor returns the
    nets' outputs and the action and value 'nets' are identities, so the network is ours, layer for
    layer (SB3's orthogonal init is off: ColumnNet has its own)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    class ColumnExtractor(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.actor = ppo_adg.ColumnNet(obs_shape, channels, n_actions, 0.01)
            self.critic = ppo_adg.ColumnNet(obs_shape, channels, 1, 1.0)
            self.latent_dim_pi, self.latent_dim_vf = n_actions, 1

        def forward(self, features):
            return self.forward_actor(features), self.forward_critic(features)

        # SB3 flattens the observation: back to (B, 2, rows, cols)
        def forward_actor(self, features):
            return self.actor(features.view(-1, *obs_shape))

        def forward_critic(self, features):
            return self.critic(features.view(-1, *obs_shape))

    class ColumnPolicy(ActorCriticPolicy):
        def _build_mlp_extractor(self):
            self.mlp_extractor = ColumnExtractor()

        def _build(self, lr_schedule):
            super()._build(lr_schedule)
            self.action_net, self.value_net = torch.nn.Identity(), torch.nn.Identity()
            self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1),
                                                  **self.optimizer_kwargs)

    return ColumnPolicy


def run_sb3(row, steps, batched=False):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    (env_id, s), a = SETTINGS[row], ppo_adg.Args()
    if env_id.startswith("Tetris"):
        import tetris  # noqa: F401
    if batched:
        venv = sb3_vec_adapter(ppo_adg.make_envs(env_id, s["num_envs"]))
    else:
        venv = make_vec_env(env_id, n_envs=s["num_envs"], seed=1)
    hidden = [int(h) for h in s["hidden"].split(",")]
    if s["net"] == "columns":
        policy = column_policy(venv.observation_space.shape, hidden, venv.action_space.n)
        policy_kwargs = dict(ortho_init=False)
    else:
        policy = "MlpPolicy"
        policy_kwargs = dict(net_arch=dict(pi=hidden, vf=hidden), activation_fn=torch.nn.Tanh)
    model = PPO(policy, venv, learning_rate=a.lr, n_steps=s["num_steps"],
                batch_size=s["num_envs"] * s["num_steps"] // s["num_minibatches"],
                n_epochs=a.update_epochs,
                gamma=0.99, gae_lambda=a.gae_lambda, clip_range=a.clip_coef, ent_coef=a.ent_coef,
                vf_coef=a.vf_coef, max_grad_norm=a.max_grad_norm, device="cpu", seed=1, verbose=0,
                policy_kwargs=policy_kwargs)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - start
    venv.close()
    return model.num_timesteps / wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", default="CartPole-v1,Tetris-v0,Tetris-v0-mlp",
                        help=f"of {', '.join(SETTINGS)}")
    parser.add_argument("--steps", type=int, default=32768, help="env steps per measurement")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    try:
        import stable_baselines3
    except ImportError:
        sys.exit("stable-baselines3 is missing: pip install -e .[bench]")
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, stable-baselines3 {stable_baselines3.__version__}, "
          f"1 torch thread, {args.steps} steps per measurement, best of {args.repeats}\n",
          flush=True)
    rows = []
    for row in args.rows.split(","):
        env_id, s = SETTINGS[row]
        sb3 = {"sb3": lambda: run_sb3(row, args.steps)}
        if env_id.startswith("Tetris"):
            sb3["sb3_batched"] = lambda: run_sb3(row, args.steps, batched=True)
        ours = {"fixed": lambda: run_ppo_adg(row, args.steps, "0.99")[0],
                "adaptive_two_critics": lambda: run_ppo_adg(row, args.steps, "adaptive", 1e-9)[0],
                "adaptive_met": lambda: run_ppo_adg(row, args.steps, "adaptive", 1.0)[0]}
        best = {}
        for _ in range(args.repeats):  # interleaved, so a change in machine load hits all alike
            for name, fn in {**sb3, **ours}.items():
                sps = fn()
                best[name] = max(best.get(name, 0.0), sps)
                print(f"  {row:14s} {name:22s} {sps:8.0f} SPS", flush=True)
        rows.append((row, s, best))
    print("\n| row | envs x steps, net | SB3 PPO SPS | ppo_adg fixed SPS | fixed / SB3 "
          "| adaptive two critics SPS | time vs fixed | adaptive met SPS | time vs fixed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row, s, b in rows:
        sb3_text = f"{b['sb3']:.0f}"
        ratio = f"{b['fixed'] / b['sb3']:.2f}x"
        if "sb3_batched" in b:
            sb3_text += f" (batched env: {b['sb3_batched']:.0f})"
            ratio += f" ({b['fixed'] / b['sb3_batched']:.2f}x)"
        print(f"| {row} | {s['num_envs']} x {s['num_steps']}, {s['net']} {s['hidden']} "
              f"| {sb3_text} | {b['fixed']:.0f} | {ratio} "
              f"| {b['adaptive_two_critics']:.0f} | {b['fixed'] / b['adaptive_two_critics']:.2f}x "
              f"| {b['adaptive_met']:.0f} | {b['fixed'] / b['adaptive_met']:.2f}x |")


if __name__ == "__main__":
    main()
