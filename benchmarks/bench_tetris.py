"""Placements per second of tetris.py against the peer tetris-gymnasium, in one run.

    pip install -e ".[bench]"      # tetris-gymnasium (and jax) for the peer rows
    python benchmarks/bench_tetris.py [--seconds 2]

Every row does the same job: random placements on a 20x10 board, resetting finished games.
- ours: `TetrisEnv` (one board, one placement per step) and `TetrisVectorEnv` at N = 1, 16, 256
  (observations, rewards, piece draws and same-step autoresets all included);
- peer: tetris-gymnasium's Gymnasium env under its `GroupedActionsObservations` wrapper (one step
  is one placement, a random legal one), and its JAX functional env (`jax.jit(jax.vmap(step))`,
  autoreset inside the jitted step) at batch 1 and 256, where one placement is several atomic
  actions: we time a stream of atomic actions mixed as random placements need them (rotations,
  moves, one hard drop) and divide by the atomic actions per placement; the "hard drops only"
  row times a stream of nothing but hard drops (each one a placement).
Each figure is the best of three timed windows of about --seconds each.
"""

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

# run from a checkout, installed or not
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import tetris  # noqa: E402


def rate(run_once, seconds):
    """Best of three windows: placements per second. run_once() does some work, returns its
    count."""
    best = 0.0
    for _ in range(3):
        done, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            done += run_once()
        best = max(best, done / (time.perf_counter() - start))
    return best


def ours_single(seconds):
    env = tetris.TetrisEnv()
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, tetris.N_ACTIONS, 1000)

    def run():
        for a in actions:
            if env.step(a)[2]:
                env.reset()
        return len(actions)
    return rate(run, seconds)


def ours_vector(n, seconds):
    envs = tetris.TetrisVectorEnv(n)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, tetris.N_ACTIONS, (max(1, 4096 // n), n))

    def run():
        for a in actions:
            envs.step(a)
        return actions.size
    return rate(run, seconds)


def peer_grouped(seconds):
    import gymnasium
    from tetris_gymnasium.envs import Tetris  # noqa: F401  (registers the id)
    from tetris_gymnasium.wrappers.grouped import GroupedActionsObservations

    env = GroupedActionsObservations(gymnasium.make("tetris_gymnasium/Tetris"))
    _, info = env.reset(seed=0)
    rng = np.random.default_rng(0)

    def run():
        nonlocal info
        for _ in range(20):
            legal = np.flatnonzero(info["action_mask"])
            _, _, terminated, truncated, info = env.step(int(rng.choice(legal)))
            if terminated or truncated:
                _, info = env.reset()
        return 20
    return rate(run, seconds)


def atomic_actions_per_placement():
    """Mean rotations + moves + 1 hard drop of a uniformly random compound action, over pieces
    (a rotation by 3 is one counter-clockwise turn; the move is from the spawn column)."""
    counts = [min(r, 4 - r) + abs(c - tetris.SPAWN_COLUMN[p]) + 1
              for p in range(len(tetris.PIECES)) for a in range(tetris.N_ACTIONS)
              for r, c in [tetris.decode_action(a, p)]]
    return float(np.mean(counts))


def peer_jax(n, seconds, drops_only):
    import jax
    import jax.numpy as jnp
    from tetris_gymnasium.envs.tetris_fn import reset, step
    from tetris_gymnasium.functional.core import EnvConfig
    from tetris_gymnasium.functional.tetrominoes import TETROMINOES

    config = EnvConfig(width=10, height=20, padding=4, queue_size=7, gravity_enabled=True)

    def step_autoreset(state, action, key):
        state, obs, reward, terminated, _ = step(TETROMINOES, state, action, config)
        _, fresh, fresh_obs = reset(TETROMINOES, key, config)
        state = jax.tree.map(lambda a, b: jnp.where(terminated, b, a), state, fresh)
        return state, jnp.where(terminated, fresh_obs, obs), reward, terminated

    @jax.jit
    def batched(states, actions, key):
        return jax.vmap(step_autoreset)(states, actions, jax.random.split(key, n))

    _, states, _ = jax.vmap(lambda k: reset(TETROMINOES, k, config))(
        jax.random.split(jax.random.PRNGKey(0), n))
    per_placement = 1.0 if drops_only else atomic_actions_per_placement()
    rng = np.random.default_rng(0)
    hard_drop = 6
    others = np.array([0, 1, 3, 4])  # left, right, rotate x2 (see tetris_fn.update_state)
    stream = np.where(rng.random((64, n)) < 1 / per_placement, hard_drop,
                      rng.choice(others, (64, n)))
    stream = jnp.asarray(stream, jnp.int32)
    keys = jax.random.split(jax.random.PRNGKey(1), len(stream))
    states = batched(states, stream[0], keys[0])[0]  # compile outside the timing
    jax.block_until_ready(states)

    def run():
        nonlocal states
        for t in range(len(stream)):
            states = batched(states, stream[t], keys[t])[0]
        jax.block_until_ready(states)
        return len(stream) * n / per_placement
    return rate(run, seconds)


def machine():
    try:
        model = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        model = platform.processor() or platform.machine()
    return f"{model}, {os.cpu_count()} cores"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each timed window")
    args = parser.parse_args()
    rows = [("ours: TetrisEnv", ours_single(args.seconds))]
    for n in (1, 16, 256):
        rows.append((f"ours: TetrisVectorEnv, N={n}", ours_vector(n, args.seconds)))
    try:
        rows.append(("peer: tetris-gymnasium + GroupedActionsObservations",
                     peer_grouped(args.seconds)))
        for n in (1, 256):
            rows.append((f"peer: tetris-gymnasium JAX, batch {n}, hard drops only",
                         peer_jax(n, args.seconds, True)))
            rows.append((f"peer: tetris-gymnasium JAX, batch {n}, full placements",
                         peer_jax(n, args.seconds, False)))
    except ImportError as err:
        print(f"peer rows skipped ({err}); install them with: pip install -e \".[bench]\"")
    grouped = dict(rows).get("peer: tetris-gymnasium + GroupedActionsObservations")
    print(f"\n{time.strftime('%Y-%m-%d')}, {machine()}, "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}\n")
    print("| env | placements/s | × grouped wrapper |")
    print("|---|---:|---:|")
    for name, value in rows:
        ratio = f"{value / grouped:,.0f}×" if grouped else "–"
        print(f"| {name} | {value:,.0f} | {ratio} |")
    jax_drops = dict(rows).get("peer: tetris-gymnasium JAX, batch 256, hard drops only")
    if jax_drops:
        ours = dict(rows)["ours: TetrisVectorEnv, N=256"]
        print(f"\nTetrisVectorEnv N=256 / JAX batch-256 hard drops alone: {ours / jax_drops:.2f}×")
    print(f"(JAX full placements: {atomic_actions_per_placement():.2f} atomic actions per random "
          "placement)")


if __name__ == "__main__":
    main()
