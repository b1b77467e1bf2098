"""The arm's scale (step size beta, noise) chosen by the reference controllers alone.

    python figures/arm_scale.py --out figures/data/arm_scale/all     # writes all.json and all.md
    python figures/arm_scale.py --betas 0.5 0.6 --continuing-episodes 2 --out /tmp/scale
    python figures/arm_scale.py --from-json figures/data/arm_scale/*.json --out figures/arm_scale

The committed table, figures/arm_scale.md, was measured in two processes (betas 0.3-0.8 and
0.9-1.0, one per core) whose rows are figures/data/arm_scale/*.json, and written by --from-json.

The paper gives no beta, noise, obstacles or goal distances. The criteria below were written
before any learner ran on a new scale, and they read only the two reference controllers of
arm_reference.py (the straight line, blind to obstacles; the grid planner, which knows them), so
no discount setting can favour itself. Every candidate keeps the paper's goal sampler (goals
anywhere in the free joint space, at least 4 beta away), the goal tolerance beta, the obstacles
and the swept collision check, with the noise tied to the step as today (noise_std = 0.2 beta).

The criteria, each measured per beta on the grid BETAS:
1. the grid planner's median path (steps from a start to its goal, episodic episodes it
   completes) is 5-7 steps: a goal's reward then reaches the start of its path as gamma^6, so
   gamma = 0.5-0.75 can see it (0.5^6 = 0.016, 0.75^6 = 0.18) where 23 steps hid it;
2. planning still pays: the straight line completes <= 0.6 of the episodic episodes, the
   planner >= 0.95;
3. the ceiling leaves room: the planner, at its best safety margin (MARGINS noise stds, the one
   with the most paths), completes >= 150 paths per 5,000-step continuing episode;
4. (reported, not a filter) what the noise costs the planner: its paths per episode with the
   noise and without it, and the share of its collisions that the noise caused (the step it
   took would not have collided without the noise).
The chosen beta: of those that meet 1-3, the one whose planner median is nearest 6 steps (the
smaller beta on a tie); if none meets them all, the table says so and none is chosen.

A beta whose episodic numbers already fail 1 or 2 at every margin plays no continuing episodes.
Continuing episodes end at the first collision, so one early collision moves a mean of three
episodes by a third: a first pass with 3 episodes per margin (not committed) picked margins by
such accidents, and the committed table plays 10.

Also measured: the share of straight-line steps that pass through an obstacle that a check of
q_{t+1} alone misses (what the swept check, arm_env.ArmEnv.sweep, is for).

Episodes are seeded SCALE_SEED + k, apart from training (seeds 1..N), evaluations (seed +
1,000,000 + k) and the probe (seed + 2,000,000 + k).
"""
import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import arm_env  # noqa: E402
import arm_reference  # noqa: E402

HERE = Path(__file__).resolve().parent
BETAS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
NOISE_IN_BETAS = 0.2  # noise_std = 0.2 beta, today's ratio (0.03 at beta 0.15)
MARGINS = (3.0, 5.0, 7.0)  # the planner's safety margins tried, in noise stds
SCALE_SEED = 3_000_000
TARGET_MEDIAN = 6.0
MEDIAN_RANGE = (5.0, 7.0)
STRAIGHT_MAX = 0.6
PLANNER_MIN = 0.95
PATHS_MIN = 150.0


def make_arm(beta, mode, noise=True, swept=True, max_steps=None):
    noise_std = 0.0
    if noise:
        noise_std = NOISE_IN_BETAS * beta
    return arm_env.ArmEnv(mode=mode, beta=beta, noise_std=noise_std, swept_check=swept,
                          max_episode_steps=max_steps)


def planner_for(env, margin_stds):
    """A grid planner keeping margin_stds noise stds (of the noisy env at this beta) clear."""
    noise_std = NOISE_IN_BETAS * env.beta
    cells = arm_reference.margin_cells(noise_std, margin_stds)
    return arm_reference.GridPlanner(env, margin=cells)


def play(env, controller, seed, new_planner_state=True):
    """One episode: (paths, steps, collided, collisions caused by the noise, the steps each
    completed path took)."""
    if new_planner_state and hasattr(controller, "goal"):
        controller.goal = None  # plan anew for this episode's first goal
    obs = env.reset(seed=seed)[0]
    done = False
    steps = 0
    since_goal = 0
    path_steps = []
    noise_caused = 0
    info = {"paths": 0, "collision": False}
    while not done:
        action = controller.act(obs)
        q = env.q
        obs, _reward, terminated, truncated, info = env.step(action)
        steps += 1
        since_goal += 1
        if info["goal_reached"]:
            path_steps.append(since_goal)
            since_goal = 0
        if info["collision"]:
            planned = np.clip(q + env.beta * np.clip(action, -1, 1), -math.pi, math.pi)
            if env.sweep(q, planned) is None:
                noise_caused += 1
        done = terminated or truncated
    return info["paths"], steps, bool(info["collision"]), noise_caused, path_steps


def pass_through_share(beta, steps, seed):
    """Share of straight-line steps (episodic, the noisy env) whose motion touches an obstacle
    that the pose q_{t+1} alone does not."""
    env = make_arm(beta, "episodic", swept=False)
    controller = arm_reference.StraightLine(env)
    obs = env.reset(seed=seed)[0]
    unseen = 0
    for _ in range(steps):
        q = env.q
        obs, _reward, terminated, truncated, info = env.step(controller.act(obs))
        if not info["collision"] and env.sweep(q, env.q) is not None:
            unseen += 1
        if terminated or truncated:
            obs = env.reset()[0]
    return unseen / steps


def measure(beta, episodic_episodes, continuing_episodes):
    """Every number of the criteria for one beta."""
    row = {"beta": beta, "noise_std": NOISE_IN_BETAS * beta}
    seeds = [SCALE_SEED + k for k in range(episodic_episodes)]
    env = make_arm(beta, "episodic")
    straight = arm_reference.StraightLine(env)
    row["straight_success"] = float(np.mean([play(env, straight, s)[0] for s in seeds]))
    row["pass_through"] = pass_through_share(beta, 20_000, SCALE_SEED)
    by_margin = {}
    for margin in MARGINS:
        planner = planner_for(env, margin)
        results = [play(env, planner, s) for s in seeds]
        lengths = [r[4][0] for r in results if r[0]]
        by_margin[margin] = {"success": float(np.mean([r[0] for r in results])),
                             "median": float(np.median(lengths)),
                             "quartiles": [float(np.percentile(lengths, 25)),
                                           float(np.percentile(lengths, 75))]}
    row["episodic_by_margin"] = {str(m): v for m, v in by_margin.items()}
    could_pass = row["straight_success"] <= STRAIGHT_MAX and any(
        MEDIAN_RANGE[0] <= v["median"] <= MEDIAN_RANGE[1] and v["success"] >= PLANNER_MIN
        for v in by_margin.values())
    if continuing_episodes and could_pass:
        cont = make_arm(beta, "continuing")
        cont_seeds = [SCALE_SEED + k for k in range(continuing_episodes)]
        paths = {}
        for margin in MARGINS:
            planner = planner_for(cont, margin)
            results = [play(cont, planner, s) for s in cont_seeds]
            paths[margin] = results
        best = max(MARGINS, key=lambda m: np.mean([r[0] for r in paths[m]]))
        row["continuing_paths_by_margin"] = {str(m): float(np.mean([r[0] for r in paths[m]]))
                                             for m in MARGINS}
        row["best_margin"] = best
        results = paths[best]
        row["planner_paths"] = float(np.mean([r[0] for r in results]))
        collisions = sum(r[2] for r in results)
        row["planner_collisions"] = collisions
        row["noise_caused"] = sum(r[3] for r in results)
        calm = make_arm(beta, "continuing", noise=False)
        calm_planner = planner_for(calm, best)
        row["planner_paths_no_noise"] = float(np.mean([play(calm, calm_planner, s)[0]
                                                       for s in cont_seeds]))
        straight_cont = arm_reference.StraightLine(cont)
        row["straight_paths"] = float(np.mean([play(cont, straight_cont, s)[0]
                                               for s in cont_seeds]))
        episodic_best = by_margin[best]
    else:
        episodic_best = by_margin[max(MARGINS, key=lambda m: by_margin[m]["success"])]
    row["planner_success"] = episodic_best["success"]
    row["planner_median"] = episodic_best["median"]
    row["planner_quartiles"] = episodic_best["quartiles"]
    return row


def verdicts(row):
    """Criteria 1-3 for a row: {name: bool} (3 is None without continuing episodes)."""
    checks = {"median 5-7": MEDIAN_RANGE[0] <= row["planner_median"] <= MEDIAN_RANGE[1],
              "straight <= 0.6": row["straight_success"] <= STRAIGHT_MAX,
              "planner >= 0.95": row["planner_success"] >= PLANNER_MIN,
              "paths >= 150": None}
    if "planner_paths" in row:
        checks["paths >= 150"] = row["planner_paths"] >= PATHS_MIN
    return checks


def choose(rows):
    """The beta meeting criteria 1-3 with the median nearest 6 (smaller on a tie), or None."""
    passing = [r for r in rows if all(verdicts(r).values())]
    if not passing:
        return None
    return min(passing, key=lambda r: (abs(r["planner_median"] - TARGET_MEDIAN), r["beta"]))


def table(rows, chosen, command, episodic_episodes, continuing_episodes):
    lines = ["# The arm's scale: the step size beta and the noise, chosen by the reference controllers", "",
             f"Made by `{command}`: the criteria are in its docstring and in docs/envs.md, "
             f"written before any learner ran on a new scale. Noise std = {NOISE_IN_BETAS} beta; "
             f"the paper's goals (anywhere, at least 4 beta away); the swept collision check. "
             f"{episodic_episodes} episodic episodes and {continuing_episodes} continuing "
             "episodes of 5,000 steps per beta, seeded from 3,000,000. The planner's margin "
             f"is the best of {', '.join(f'{m:g}' for m in MARGINS)} noise stds by "
             "continuing paths (its episodic numbers at that margin; a beta that plays no "
             "continuing episodes shows the margin of its best episodic success).", "",
             "| beta | noise std | planner median steps [quartiles] | straight line success | "
             "planner success | planner paths per episode (best margin) | paths by margin "
             "| without noise | planner collisions (caused by the noise) | straight line paths "
             "| steps through an obstacle unseen at q_{t+1} | criteria 1-3 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        checks = verdicts(r)
        words = {True: "yes", False: "no", None: "–"}
        met = ", ".join(f"{k}: {words[v]}" for k, v in checks.items())
        cont = ["–"] * 5
        if "planner_paths" in r:
            by_margin = " / ".join(f"{float(m):g}σ {v:.0f}"
                                   for m, v in r["continuing_paths_by_margin"].items())
            cont = [f"{r['planner_paths']:.1f} ({r['best_margin']:g}σ)", by_margin,
                    f"{r['planner_paths_no_noise']:.1f}",
                    f"{r['planner_collisions']} ({r['noise_caused']})",
                    f"{r['straight_paths']:.2f}"]
        q1, q3 = r["planner_quartiles"]
        lines.append(f"| {r['beta']:g} | {r['noise_std']:.3g} | {r['planner_median']:g} "
                     f"[{q1:g}, {q3:g}] | {r['straight_success']:.2f} | "
                     f"{r['planner_success']:.2f} | {' | '.join(cont)} | "
                     f"{100 * r['pass_through']:.2f}% | {met} |")
    lines.append("")
    if chosen is None:
        lines.append("**No beta meets criteria 1-3**: none is chosen.")
    else:
        lines.append(f"**Chosen: beta = {chosen['beta']:g}, noise std = "
                     f"{chosen['noise_std']:.3g}** (planner median "
                     f"{chosen['planner_median']:g} steps).")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--betas", type=float, nargs="+", default=list(BETAS))
    parser.add_argument("--episodic-episodes", type=int, default=200)
    parser.add_argument("--continuing-episodes", type=int, default=10,
                        help="5,000-step episodes per beta and margin (0: episodic criteria only)")
    parser.add_argument("--out", type=Path, default=HERE / "arm_scale",
                        help="writes OUT.md and OUT.json")
    parser.add_argument("--from-json", type=Path, nargs="+", metavar="JSON",
                        help="measure nothing: write OUT.md alone from the rows of these "
                             "OUT.json files (runs of this script over parts of the betas)")
    options = parser.parse_args(argv)
    if options.from_json:
        rows = []
        for path in options.from_json:
            rows += json.loads(path.read_text())
        rows.sort(key=lambda r: r["beta"])
        write(rows, options.out, options.episodic_episodes, options.continuing_episodes, argv)
        return
    if options.episodic_episodes < 1 or options.continuing_episodes < 0:
        parser.error("need --episodic-episodes >= 1 and --continuing-episodes >= 0")
    if not all(0 < b < math.pi for b in options.betas):
        parser.error("every beta must lie in (0, pi)")
    rows = []
    for beta in options.betas:
        started = time.perf_counter()
        rows.append(measure(beta, options.episodic_episodes, options.continuing_episodes))
        print(f"beta {beta:g}: {json.dumps(rows[-1])} ({time.perf_counter() - started:.0f} s)",
              flush=True)
    options.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    write(rows, options.out, options.episodic_episodes, options.continuing_episodes, argv)


def write(rows, out, episodic_episodes, continuing_episodes, argv):
    """OUT.md: the table of rows and the chosen beta."""
    command = "python figures/arm_scale.py " + " ".join(argv or sys.argv[1:])
    command = command.strip()
    if "--from-json" in command:  # the same words from the shell and from make_figures.py
        command = ("python figures/arm_scale.py --betas ... --out figures/data/arm_scale/PART` "
                   "over parts of the betas (one process per core), then (make_figures.py "
                   "too) `python figures/arm_scale.py --from-json figures/data/arm_scale/*.json "
                   "--out figures/arm_scale")
    text = table(rows, choose(rows), command, episodic_episodes, continuing_episodes)
    out.with_suffix(".md").write_text(text)
    print(f"wrote {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
