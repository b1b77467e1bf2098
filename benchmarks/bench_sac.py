"""Steps per second of sac_adg.py (fixed and adaptive gamma) against Stable-Baselines3's SAC.

One step = one env step + one gradient step (after learning starts), one torch thread, the same
env, network sizes (two hidden layers) and batch size for all three, measured in one run:

    python benchmarks/bench_sac.py                  # PlanarArm-v0, 3000 timed steps, 3 repeats
    python benchmarks/bench_sac.py --env-id Pendulum-v1 --steps 2000 --repeats 2

Timing is the same for every agent: the env is wrapped so each `step` call is time-stamped, and
steps/s is taken between the env step `--warmup` steps after learning starts and the last one, so
process start-up, imports, network construction and the final checkpoint are all left out.
Runs are interleaved, each repeat in a rotated order (A B C, B C A, C A B, ...), and a ratio is
the median over repeats of the agent's steps/s over SB3's in the same repeat: a neighbour's load
on the shared cores, which drifts over minutes, then hits both sides of each ratio alike. Needs
the `bench` extra (stable-baselines3); it is imported only here, never by the agent.
"""
import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import sac_adg  # noqa: E402

STAMPS = []  # perf_counter() of every env step of the current run
BASE_ENV = ["PlanarArm-v0"]


class TimedEnv(gym.Wrapper):
    def step(self, action):
        STAMPS.append(time.perf_counter())
        return self.env.step(action)


def make_timed_env(**kwargs):  # module level, so the agent's checkpoint can pickle the env
    return TimedEnv(gym.make(BASE_ENV[0], **kwargs))


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            return next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def steps_per_second(learning_starts, warmup):
    first = learning_starts + warmup  # index of the first timed step
    return (len(STAMPS) - 1 - first) / (STAMPS[-1] - STAMPS[first])


class SeparateAdams:
    """CleanRL's layout, for the comparison only: one plain (unfused) Adam per learning rate
    (policy; Q and V) instead of sac_adg.py's single fused Adam over both groups."""

    def __init__(self, groups, fused=False):
        self.optimizers = [ADAM([{"params": list(g["params"]), "lr": g["lr"]}]) for g in groups]

    def zero_grad(self, set_to_none=True):
        for optimizer in self.optimizers:
            optimizer.zero_grad(set_to_none=set_to_none)

    def step(self):
        for optimizer in self.optimizers:
            optimizer.step()

    def state_dict(self):
        return [optimizer.state_dict() for optimizer in self.optimizers]


ADAM = torch.optim.Adam


def run_sac_adg(gamma, args, run_dir, separate_adams=False):
    STAMPS.clear()
    argv = ["--gamma", gamma, "--seed", "0", "--env-id", "Timed-v0", "--total-steps",
            str(args.learning_starts + args.warmup + args.steps),
            "--learning-starts", str(args.learning_starts),
            "--hidden", args.hidden, "--batch-size", str(args.batch_size), "--run-dir", run_dir,
            "--torch-threads", "1", "--no-progress", "--checkpoint-minutes", "1e9",
            "--eval-every", "0"]
    if gamma == "adaptive":
        argv += ["--c", "1e-9"]  # keep both critic sets training for the whole timed window
    torch.optim.Adam = SeparateAdams if separate_adams else ADAM
    try:
        final = sac_adg.main(argv)
    finally:
        torch.optim.Adam = ADAM
    assert gamma != "adaptive" or final["met_step"] is None
    return steps_per_second(args.learning_starts, args.warmup)


def run_sb3(args):
    from stable_baselines3 import SAC  # the optional `bench` extra, imported lazily

    STAMPS.clear()
    torch.set_num_threads(1)
    model = SAC("MlpPolicy", gym.make("Timed-v0"), learning_rate=3e-4, buffer_size=100_000,
                learning_starts=args.learning_starts, batch_size=args.batch_size, tau=0.005,
                gamma=0.98, train_freq=1, gradient_steps=1, ent_coef=sac_adg.Args.alpha,
                policy_kwargs=dict(net_arch=[int(h) for h in args.hidden.split(",")]),
                device="cpu", seed=0, verbose=0)
    model.learn(total_timesteps=args.learning_starts + args.warmup + args.steps, progress_bar=False)
    return steps_per_second(args.learning_starts, args.warmup)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="PlanarArm-v0", help="env to run all agents on")
    p.add_argument("--steps", type=int, default=3000, help="timed steps per run")
    p.add_argument("--warmup", type=int, default=200,
                   help="untimed gradient steps after learning starts")
    p.add_argument("--learning-starts", type=int, default=500)
    p.add_argument("--hidden", default=sac_adg.Args.hidden,
                   help="hidden layer sizes, comma-separated")
    p.add_argument("--batch-size", type=int, default=sac_adg.Args.batch_size)
    p.add_argument("--repeats", type=int, default=3,
                   help="interleaved repeats; the median is reported")
    args = p.parse_args()
    if min(args.steps, args.warmup + 1, args.learning_starts, args.batch_size, args.repeats) < 1:
        p.error("--steps, --learning-starts, --batch-size and --repeats must be >= 1, "
                "--warmup >= 0")
    if not all(h.strip().isdigit() and int(h) > 0 for h in args.hidden.split(",")):
        p.error("--hidden must be comma-separated positive integers like 128,128")
    if args.env_id in sac_adg.ARM_IDS:
        import arm_env  # noqa: F401
    try:
        import stable_baselines3
    except ImportError:
        p.error("needs stable-baselines3: pip install -e '.[bench]'")
    BASE_ENV[0] = args.env_id
    gym.register("Timed-v0", entry_point=make_timed_env)
    torch.set_num_threads(1)

    agents = {"sac_adg.py fixed (gamma 0.98)": lambda d: run_sac_adg("0.98", args, d),
              "sac_adg.py adaptive (2 critic sets)": lambda d: run_sac_adg("adaptive", args, d),
              "sac_adg.py fixed, separate Adams (CleanRL)":
                  lambda d: run_sac_adg("0.98", args, d, True),
              f"SB3 SAC {stable_baselines3.__version__}": lambda d: run_sb3(args)}
    results = {name: [] for name in agents}
    with tempfile.TemporaryDirectory() as tmp:
        names = list(agents)
        for rep in range(args.repeats):
            for name in names[rep % len(names):] + names[:rep % len(names)]:
                results[name].append(agents[name](os.path.join(tmp, f"{names.index(name)}_{rep}")))
                print(f"  repeat {rep + 1}/{args.repeats}  {name}: {results[name][-1]:.0f} steps/s",
                      file=sys.stderr)
    sb3 = results[f"SB3 SAC {stable_baselines3.__version__}"]
    targets = ["≥ 1.2", "≥ 0.7", "", "1"]
    print(f"\n{args.env_id}, {args.hidden} MLPs, batch {args.batch_size}, 1 torch thread, "
          f"{args.steps} timed steps after {args.learning_starts} random + {args.warmup} warm-up "
          f"steps, median of {args.repeats} interleaved runs; {time.strftime('%Y-%m-%d')}, "
          f"{cpu_name()}, {os.cpu_count()} cores, torch {torch.__version__}, numpy "
          f"{np.__version__}\n")
    print("| agent | nets trained per step | steps/s (median) | all runs | ratio vs SB3 (median) "
          "| target |")
    print("|---|---|---|---|---|---|")
    nets = ["policy, twin Q, V (+ V target)", "policy, 2 × (twin Q, V) (+ 2 V targets)",
            "policy, twin Q, V (+ V target)", "policy, twin Q (+ 2 Q targets)"]
    for (name, values), net, target in zip(results.items(), nets, targets):
        ratio = statistics.median(v / b for v, b in zip(values, sb3))
        print(f"| {name} | {net} | {statistics.median(values):.0f} | "
              f"{', '.join(f'{v:.0f}' for v in values)} | {ratio:.2f} | {target} |")
    print("\nNotes: SB3's SAC is the later SAC form (twin Q and their target copies, no V net), "
          f"here with the same constant entropy weight ({sac_adg.Args.alpha}) and gamma 0.98; "
          "sac_adg.py is the paper's value-network SAC (per discount: twin Q, V and a target V), "
          "its adaptive run keeping both critic sets training (c = 1e-9, so they never meet). All "
          "nets are 2 hidden layers of the same width; every agent also runs the policy once per "
          "step to act.")


if __name__ == "__main__":
    main()
