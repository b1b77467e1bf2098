"""Steps per second of ArmEnv with random actions, next to a gymnasium peer in the same run.

    python benchmarks/bench_arm.py                 # default arm, 50k steps, best/median of 3
    python benchmarks/bench_arm.py --steps 20000 --repeats 5

The peer is gymnasium's MuJoCo Reacher-v5 (also a 2-link planar arm) when mujoco imports, else
the classic-control Pendulum-v1. Actions are pre-sampled so the loop times the env, not the
sampler; an episode end triggers reset(), which is counted in the time as a learner would see it.
"""

import argparse
import pathlib
import platform
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import arm_env  # noqa: E402  (registers PlanarArm-v0 and PlanarArmContinuing-v0)


def steps_per_second(env, n_steps, seed):
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, (n_steps,) + env.action_space.shape).astype(np.float32)
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return n_steps / (time.perf_counter() - t0)


def measure(name, make, n_steps, repeats):
    env = make()
    steps_per_second(env, min(2000, n_steps), seed=123)  # warm-up
    runs = [steps_per_second(env, n_steps, seed=i) for i in range(repeats)]
    env.close()
    return name, max(runs), statistics.median(runs)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=50_000, help="steps per timed run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per env")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")

    try:
        import mujoco  # noqa: F401
        peer_id = "Reacher-v5"
        gym.make(peer_id).close()
    except Exception as exc:  # mujoco missing or broken: fall back to classic control
        print(f"Reacher-v5 unavailable ({type(exc).__name__}: {exc}); comparing with Pendulum-v1")
        peer_id = "Pendulum-v1"

    # The peer runs without gymnasium.make's checker/order wrappers, like ArmEnv() used directly.
    n, k = args.steps, args.repeats
    rows = [
        measure("ArmEnv episodic (2 links, default)", lambda: arm_env.ArmEnv(), n, k),
        measure("ArmEnv continuing (2 links, default)",
                lambda: arm_env.ArmEnv(mode="continuing"), n, k),
        measure("ArmEnv episodic (3 links)", lambda: arm_env.ArmEnv(n_links=3), n, k),
        measure("PlanarArm-v0 via gymnasium.make (checker wrappers)",
                lambda: gym.make("PlanarArm-v0"), n, k),
        measure(f"gymnasium {peer_id}", lambda: gym.make(peer_id).unwrapped, n, k),
    ]
    peer_best = rows[-1][1]
    print(f"\n{args.steps} random-action steps per run, best and median of {args.repeats} runs, "
          f"Python {platform.python_version()}, {platform.processor() or platform.machine()}\n")
    print("| env | best steps/s | median steps/s | best vs peer |")
    print("|---|---:|---:|---:|")
    for name, best, med in rows:
        print(f"| {name} | {best:,.0f} | {med:,.0f} | {best / peer_best:.2f}x |")


if __name__ == "__main__":
    main()
