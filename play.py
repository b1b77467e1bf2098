"""Watch a trained agent play: a run folder or its checkpoint.pt, from ppo_adg.py or sac_adg.py,
or one of the policies committed in trained/.

    python play.py --trained tetris                      # a trained Tetris game in the terminal
    python play.py --trained arm                         # trained arm episodes, in seconds:
    python play.py --trained arm-continuing              # play.png, play.gif in runs/play/NAME/
    python play.py runs/Tetris-v0__adaptive__s1          # your run: one greedy game as ANSI text
    python play.py runs/PlanarArm-v0__adaptive__s1       # the arm: play.png and play.gif in the
                                                         # run folder
    python play.py RUN_DIR --save-policy trained/x.pt    # a run's policy alone (kB, not MB)

A ppo_adg.py checkpoint plays one game with the most probable action at every step, drawn in the
terminal where the env renders text. A sac_adg.py checkpoint renders episodes of its deterministic
policy (the tanh of the mean action) to a PNG strip of 6 frames per episode and, with pillow (a
matplotlib dependency), a GIF, written beside the checkpoint (or to --out).
"""
import argparse
import json
import math
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch

ROOT = os.path.dirname(os.path.abspath(__file__))
# the policies committed in trained/ (trained/README.md names the run each came from)
TRAINED = {"tetris": "tetris.pt", "arm": "arm_episodic.pt", "arm-continuing": "arm_continuing.pt"}
# what a policy file keeps of a checkpoint: enough to play it and to name the run it came from
POLICY_KEYS = ("agent", "args", "actor")


def play_ppo(checkpoint, seed, delay=0.05):
    """One greedy game of a ppo_adg.py checkpoint; returns (return, lines, steps)."""
    import ppo_adg
    env_id = checkpoint["args"]["env_id"]
    ppo_adg.make_envs(env_id, 1).close()  # registers and checks the id as training did
    env = gym.make(env_id)
    if "ansi" in env.metadata.get("render_modes", []):
        env = gym.make(env_id, render_mode="ansi")
    # a run of an older version: its known arguments, today's defaults for the rest
    fields = vars(ppo_adg.Args())
    saved = ppo_adg.Args(**{**fields, "net": "mlp",
                            **{k: v for k, v in checkpoint["args"].items() if k in fields}})
    actor = ppo_adg.make_net(saved, env.observation_space.shape, env.action_space.n)
    actor.load_state_dict(checkpoint["actor"])
    (obs, _), total, lines, steps, done = env.reset(seed=seed), 0.0, 0, 0, False
    while not done:
        with torch.no_grad():
            action = int(actor(torch.as_tensor(obs[None], dtype=torch.float32)).argmax())
        obs, reward, terminated, truncated, info = env.step(action)
        total = total + reward
        lines = lines + int(info.get("lines", 0))
        steps = steps + 1
        done = terminated or truncated
        frame = env.render() if env.render_mode == "ansi" else ""
        print(f"\x1b[H\x1b[2J{frame}step {steps}  return {total:g}  lines {lines}", flush=True)
        time.sleep(delay)
    env.close()
    return total, lines, steps


def play_sac(checkpoint, out_dir, episodes=3, seed=10_000):
    """Render `episodes` episodes of a sac_adg.py checkpoint to out_dir/play.png (and play.gif), the
    first seeded `seed`, the next seed + 1, ..."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    import run_folder
    import sac_adg
    # a run of an older version: the defaults it was made with (sac_args_as_today), today's for
    # arguments it did not have
    fields = vars(sac_adg.Args())
    made_with = run_folder.sac_args_as_today(checkpoint["args"])
    saved = sac_adg.Args(**{k: v for k, v in made_with.items() if k in fields})
    env = sac_adg.make_env(saved, render_mode="rgb_array")
    actor = sac_adg.Actor(env.observation_space.shape[0], env.action_space.shape[0],
                          [int(h) for h in saved.hidden.split(",")], env.action_space.low,
                          env.action_space.high)
    actor.load_state_dict(checkpoint["actor"])
    runs = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        frames, done = [env.render()], False
        while not done and len(frames) <= 300:  # a continuing episode runs for thousands of steps
            obs, _, terminated, truncated, _ = env.step(actor.act(obs, deterministic=True))
            frames.append(env.render())
            done = terminated or truncated
        runs.append(frames)
    out = os.path.join(out_dir, "play")
    fig, axes = plt.subplots(len(runs), 6, figsize=(12, 2 * len(runs)), squeeze=False)
    for row, frames in zip(axes, runs):
        for ax, i in zip(row, np.linspace(0, len(frames) - 1, 6).astype(int)):
            ax.imshow(frames[i])
            ax.set_axis_off()
            ax.set_title(f"t={i}", fontsize=8)
    fig.savefig(out + ".png", dpi=80, bbox_inches="tight")
    written = [out + ".png"]
    if animation.writers.is_available("pillow"):
        frames = [frame for episode_frames in runs for frame in episode_frames]
        frames = frames[::math.ceil(len(frames) / 300)]  # at most 300 frames
        fig, ax = plt.subplots(figsize=(3, 3))
        image = ax.imshow(frames[0])
        ax.set_axis_off()
        anim = animation.FuncAnimation(fig, lambda i: [image.set_data(frames[i])],
                                       frames=len(frames))
        anim.save(out + ".gif", writer=animation.PillowWriter(fps=20), dpi=60)
        written.append(out + ".gif")
    plt.close("all")
    print("wrote", " and ".join(written))
    return written


def load(path):
    """The checkpoint at `path` (a checkpoint.pt, its run folder, or a policy file) and the file's
    path. Raises ValueError (one line) for anything that is not a checkpoint of either agent."""
    path = os.path.join(path, "checkpoint.pt") if os.path.isdir(path) else path
    if not os.path.isfile(path):
        raise ValueError(f"no checkpoint at {path}")
    try:
        # our own pickle: load trusted files only
        checkpoint = torch.load(path, "cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 (any unreadable file is the same one-line error)
        raise ValueError(f"cannot read {path}: {e}") from None
    agent = checkpoint.get("agent") if isinstance(checkpoint, dict) else None
    if agent not in ("ppo_adg", "sac_adg") or "actor" not in checkpoint:
        raise ValueError(f"{path} is not a checkpoint of ppo_adg.py or sac_adg.py")
    return checkpoint, path


def play(path, seed=10_000, episodes=3, out_dir=None, delay=0.05):
    """Play the checkpoint at `path` (a checkpoint.pt, its run folder, or a policy file) with the
    agent that made it; an arm checkpoint's play.png / play.gif go to out_dir (default: beside the
    checkpoint). Raises ValueError (one line) for anything that is not such a checkpoint."""
    checkpoint, path = load(path)
    if checkpoint["agent"] == "ppo_adg":
        return play_ppo(checkpoint, seed, delay)
    if out_dir is None:
        out_dir = os.path.dirname(os.path.abspath(path))
    os.makedirs(out_dir, exist_ok=True)
    return play_sac(checkpoint, out_dir, episodes, seed)


def save_policy(path, out):
    """Write the policy of the checkpoint at `path` to `out`: the actor's weights and the run's
    arguments (what play() needs), the step it reached, its discounts and the machines and code
    that made it (made_by.json, where the run folder has one). The replay memory, critics and
    optimiser stay behind: a few hundred kB where a SAC checkpoint holds about 200 MB."""
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):  # before reading a checkpoint of hundreds of MB
        raise ValueError(f"--save-policy: no folder {folder}")
    checkpoint, path = load(path)
    policy = {key: checkpoint[key] for key in POLICY_KEYS}
    run_dir = os.path.dirname(os.path.abspath(path))
    run = checkpoint["args"].get("run_dir") or run_dir
    if os.path.isabs(run) and os.path.abspath(run).startswith(ROOT + os.sep):
        run = os.path.relpath(run, ROOT)  # the run's name in this repository, on any machine
    policy["run"] = run
    state = checkpoint.get("state", {})
    policy["reached"] = {key: state[key] for key in ("global_step", "gamma1", "gamma2")
                         if key in state}
    made_by = os.path.join(run_dir, "made_by.json")
    if os.path.isfile(made_by):
        with open(made_by) as f:
            policy["made_by"] = json.load(f)
    torch.save(policy, out)
    print(f"wrote {out} ({os.path.getsize(out) / 1e3:.0f} kB) from {path}")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="play.py", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.error = lambda message: parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    parser.add_argument("checkpoint", nargs="?",
                        help="a run folder, its checkpoint.pt, or a policy file")
    parser.add_argument("--trained", choices=sorted(TRAINED),
                        help="play a policy committed in trained/ (no training needed): "
                             "tetris, arm (episodic), arm-continuing")
    parser.add_argument("--seed", type=int, default=10_000,
                        help="seed of the game's pieces / the first episode "
                             "(apart from the training seeds)")
    parser.add_argument("--episodes", type=int, default=3,
                        help="episodes rendered (sac_adg.py checkpoints)")
    parser.add_argument("--out", metavar="DIR",
                        help="folder for an arm checkpoint's play.png and play.gif (default: "
                             "beside the checkpoint; runs/play/NAME for --trained)")
    parser.add_argument("--delay", type=float, default=0.05,
                        help="seconds between two Tetris placements on screen")
    parser.add_argument("--save-policy", metavar="PATH",
                        help="instead of playing, write the checkpoint's policy (weights, "
                             "arguments, where it came from) to PATH, as trained/ holds them")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.delay < 0:
        parser.error("--delay must be >= 0")
    if (args.checkpoint is None) == (args.trained is None):
        parser.error("give a run folder or checkpoint, or --trained NAME (one of them)")
    path = args.checkpoint
    out_dir = args.out
    if args.trained is not None:
        path = os.path.join(ROOT, "trained", TRAINED[args.trained])
        if out_dir is None:
            out_dir = os.path.join("runs", "play", args.trained)
    try:
        if args.save_policy is not None:
            return save_policy(path, args.save_policy)
        return play(path, args.seed, args.episodes, out_dir, args.delay)
    except ValueError as e:
        print(f"play.py: error: {e}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
