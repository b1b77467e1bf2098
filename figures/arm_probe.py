"""Why a trained arm agent does or does not take off: its critic against the returns it gets, and
where its arm spends its time (issue 25, item 5: gamma = 0.99 on the continuing arm).

    python figures/arm_probe.py RUN_FOLDER [RUN_FOLDER ...] [--steps 20000] [--out FILE.md]

Each run folder needs its checkpoint.pt (runs/, not the committed logs). The probe plays the run's
policy as it trains (sampled actions) in fresh env episodes seeded apart from training and from
the evaluations, each as long as the env id's own time limit (5,000 steps on the continuing arm,
whatever --max-episode-steps training ran with: V bootstraps at training's cut, so it estimates
the return past it), for --steps steps, and reports per run:

* V_psi1(s) on the visited states against the discounted return G_t = sum_k gamma^k r_{t+k}
  actually collected from them at the run's gamma1 (states within 5 / (1 - gamma1) steps of a
  time-limit cut are left out, since their return is cut short);
* the share of steps at a joint stop (within 0.01 rad of +-pi, or of elbow_limit);
* the share of steps spent in the fold |q2| >= the fold angle, the elbow angle from which no q1
  touches an obstacle (links never collide with each other, so a folded arm is safe anywhere),
  the fold angle computed from the env's own collision check;
* paths per 1,000 steps, the share of episodes that end in a collision, and those that run to the
  time limit.

With --continuing-episodes N it also plays each run's greedy policy (the tanh of the mean action,
as the evaluations do) on the continuing arm, whichever arm it was trained on, for N episodes of
the continuing id's 5,000 steps (its other env arguments as the run's), and splits what ends the
paths: per attempted path (a completed path, or the one a collision or the time limit cut), the
share completed, cut by a collision, and cut by the time limit with no goal in its last 1,000
steps (stuck) or with one (moving). An episodic run trained on one goal per episode meets there the
continuing arm's chain of goals: it tells whether a per-path failure rate, not the continuing
training, is what keeps the paths per episode low.
"""
import argparse
import dataclasses
import datetime
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import references  # noqa: E402  (this folder: a run's args.json as today's Args)
import sac_adg  # noqa: E402

PROBE_SEED = 2_000_000  # probe episode k is seeded seed + PROBE_SEED + k: neither training nor eval


def fold_angle(arm, samples=721):
    """The smallest elbow angle |q2| (rad, to 0.01) from which no shoulder angle q1 collides."""
    shoulders = np.linspace(-math.pi, math.pi, samples)
    for elbow in np.arange(0.0, math.pi + 1e-9, 0.01):
        safe = True
        for shoulder in shoulders:
            if arm.collides([shoulder, elbow]) or arm.collides([shoulder, -elbow]):
                safe = False
                break
        if safe:
            return float(elbow)
    return math.pi


def load_run(folder):
    """(args, actor, vf, gamma1, steps trained) of a run folder, as its checkpoint left it."""
    saved = json.loads((Path(folder) / "args.json").read_text())
    args = references.run_args(saved)  # older runs: the defaults they were made with
    checkpoint = torch.load(Path(folder) / "checkpoint.pt", weights_only=False)
    env = sac_adg.make_env(args)
    n_obs = env.observation_space.shape[0]
    n_act = env.action_space.shape[0]
    low = env.action_space.low.astype(np.float32)
    high = env.action_space.high.astype(np.float32)
    env.close()
    hidden = [int(size) for size in args.hidden.split(",")]
    n_sets = 1
    if args.gamma == "adaptive":
        n_sets = 2
    actor = sac_adg.Actor(n_obs, n_act, hidden, low, high)
    actor.load_state_dict(checkpoint["actor"])
    vf = sac_adg.Critics(n_sets, n_obs, hidden)
    vf.load_state_dict(checkpoint["vf"])
    return args, actor, vf, checkpoint["state"]["gamma1"], checkpoint["state"]["global_step"]


def discounted_returns(rewards, gamma):
    """G_t = r_t + gamma G_{t+1} over one episode, from its end."""
    returns = np.zeros(len(rewards))
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def probe(folder, steps):
    """The probe's numbers for one run folder, as a dict."""
    args, actor, vf, gamma1, trained = load_run(folder)
    # episodes of the env id's own length, not training's --max-episode-steps: V_psi1 bootstraps
    # at training's cut, so what it estimates is the return past it
    env = sac_adg.make_env(dataclasses.replace(args, max_episode_steps=None))
    arm = env.unwrapped
    fold = fold_angle(arm)
    torch.manual_seed(args.seed + PROBE_SEED)
    values = []
    returns = []
    folded = 0
    at_stop = 0  # steps with a joint within 0.01 rad of its stop
    paths = 0
    endings = {"collision": 0, "time limit": 0, "goal (episodic)": 0}
    episodes = 0
    played = 0
    horizon = int(5 / (1 - gamma1))
    while played < steps:
        obs = env.reset(seed=args.seed + PROBE_SEED + episodes)[0]
        episodes += 1
        observations = []
        rewards = []
        done = False
        while not done and played < steps:
            observations.append(obs)
            obs, reward, terminated, truncated, info = env.step(actor.act(obs))
            rewards.append(float(reward))
            played += 1
            folded += abs(arm.q[1]) >= fold
            at_stop += any(abs(x) >= limit - 0.01 for x, limit in zip(arm.q, arm.joint_limits))
            paths += info["goal_reached"]
            done = terminated or truncated
        cut = not terminated  # a time limit, or the probe's own end: the tail's return is short
        if terminated and info["collision"]:
            endings["collision"] += 1
        elif terminated:
            endings["goal (episodic)"] += 1
        else:
            endings["time limit"] += 1
        episode_returns = discounted_returns(rewards, gamma1)
        keep = len(rewards)
        if cut:
            keep = max(0, len(rewards) - horizon)
        if keep:
            batch = torch.as_tensor(np.array(observations[:keep]), dtype=torch.float32)
            with torch.no_grad():
                values.extend(vf(batch, 1)[0].tolist())
        returns.extend(episode_returns[:keep].tolist())
    env.close()
    mean_v = math.nan
    mean_return = math.nan
    if values:
        mean_v = float(np.mean(values))
        mean_return = float(np.mean(returns))
    result = dict(run=Path(folder).name, trained=trained, gamma1=gamma1, fold=fold, mean_v=mean_v,
                  mean_return=mean_return, states=len(values), folded=folded / played,
                  at_stop=at_stop / played,
                  paths_per_1000=1000 * paths / played,
                  episodes=episodes, **{f"end {k}": v / episodes for k, v in endings.items()})
    return result


CONTINUING_ID = "PlanarArmContinuing-v0"
STUCK_STEPS = 1_000  # a time limit with no goal in this many last steps: the arm got stuck


def split_paths(env, policy, episodes, first_seed):
    """Play `episodes` episodes of `policy` (obs -> action), episode k seeded first_seed + k, and
    split what ends each attempted path. Every episode ends with one path it did not complete:
    cut by a collision, or by the time limit with no goal in its last STUCK_STEPS steps (stuck)
    or with one (moving). Returns a dict: paths (mean per episode), completed, collided, stuck,
    moving (shares of the attempted paths, summing to 1), steps_per_path (mean steps of a
    completed path, nan if none) and episodes."""
    paths = []
    collisions = 0
    stuck = 0
    moving = 0
    steps_per_path = []
    for episode in range(episodes):
        obs = env.reset(seed=first_seed + episode)[0]
        done = False
        since_goal = 0
        paths_this_episode = 0
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            since_goal += 1
            if info["goal_reached"]:
                paths_this_episode += 1
                steps_per_path.append(since_goal)
                since_goal = 0
            done = terminated or truncated
        paths.append(paths_this_episode)
        if info["collision"]:
            collisions += 1
        elif since_goal >= STUCK_STEPS:
            stuck += 1
        else:
            moving += 1
    attempts = sum(paths) + episodes
    mean_steps = math.nan
    if steps_per_path:
        mean_steps = float(np.mean(steps_per_path))
    return dict(paths=float(np.mean(paths)), completed=sum(paths) / attempts,
                collided=collisions / attempts, stuck=stuck / attempts, moving=moving / attempts,
                steps_per_path=mean_steps, episodes=episodes)


def greedy_continuing(folder, episodes):
    """A run's greedy policy on the continuing arm: split_paths' dict, with run (the folder's
    name), trained (env steps) and trained_on (the env id it trained on)."""
    args, actor, _, _, trained = load_run(folder)
    trained_on = args.env_id
    args = dataclasses.replace(args, env_id=CONTINUING_ID, max_episode_steps=None)
    env = sac_adg.make_env(args)
    def greedy(obs):
        return actor.act(obs, deterministic=True)
    result = split_paths(env, greedy, episodes, args.seed + PROBE_SEED)
    env.close()
    return dict(run=Path(folder).name, trained=trained, trained_on=trained_on, **result)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    parser.add_argument("--steps", type=int, default=20_000, help="probe steps per run")
    parser.add_argument("--out", type=Path, help="also write the table to this markdown file")
    parser.add_argument("--continuing-episodes", type=int, default=0, metavar="N",
                        help="also play each run's greedy policy for N continuing episodes")
    options = parser.parse_args(argv)
    for folder in options.runs:
        if not (folder / "checkpoint.pt").exists():
            parser.error(f"{folder} has no checkpoint.pt (a run folder under runs/)")
    if options.continuing_episodes < 0:
        parser.error("--continuing-episodes must be >= 0")
    lines = ["| run | trained (env steps) | gamma1 | steps probed | mean V_psi1(s) | mean "
             "discounted return | in the fold | at a joint stop | paths per 1,000 steps | "
             "episodes ending in a collision / at the "
             "time limit |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for folder in options.runs:
        r = probe(folder, options.steps)
        lines.append(f"| {r['run']} | {r['trained']:,} | {r['gamma1']:.3f} | {options.steps:,} | "
                     f"{r['mean_v']:.3f} | {r['mean_return']:.3f} | "
                     f"{r['folded']:.0%} (elbow ≥ {r['fold']:.2f}) | {r['at_stop']:.0%} | "
                     f"{r['paths_per_1000']:.1f} | {r['end collision']:.0%} / "
                     f"{r['end time limit']:.0%} of {r['episodes']} |")
    if options.continuing_episodes > 0:
        lines += ["", f"Greedy on the continuing arm ({options.continuing_episodes} episodes of "
                  "5,000 steps per run): paths per episode, and per attempted path the share "
                  "completed, cut by a collision, or cut by the time limit with no goal in its "
                  f"last {STUCK_STEPS:,} steps (stuck) or with one (moving).", "",
                  "| run | trained on | trained (env steps) | paths per episode | completed | "
                  "collision | stuck | moving | steps per completed path |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for folder in options.runs:
            r = greedy_continuing(folder, options.continuing_episodes)
            lines.append(f"| {r['run']} | {r['trained_on']} | {r['trained']:,} | "
                         f"{r['paths']:.1f} | {r['completed']:.1%} | {r['collided']:.1%} | "
                         f"{r['stuck']:.1%} | {r['moving']:.1%} | "
                         f"{r['steps_per_path']:.1f} |")
    print("\n".join(lines))
    if options.out:
        command = " ".join(["python figures/arm_probe.py", *map(str, options.runs),
                            "--steps", str(options.steps)])
        if options.continuing_episodes > 0:
            command += f" --continuing-episodes {options.continuing_episodes}"
        header = [f"Made on {datetime.date.today()} by `{command}` from the runs' checkpoints "
                  "(run folders are not committed; their logs are, under figures/data/). Each run "
                  "as its last checkpoint left it.", ""]
        options.out.write_text("\n".join(header + lines) + "\n")


if __name__ == "__main__":
    main()
