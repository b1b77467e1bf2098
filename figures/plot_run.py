"""Plot one run of ppo_adg.py or sac_adg.py: its score and its discount against env steps.

    python figures/plot_run.py runs/Tetris-v0__adaptive__s1      # writes plot.png in the run folder
    python figures/plot_run.py figures/data/tetris/Tetris-v0__adaptive__s1   # committed: writes
                                                     # ./plot_Tetris-v0__adaptive__s1.png
    python figures/plot_run.py runs/first --out runs/first.png --log-steps

Two panels share the step axis, as Figures 8 and 9 show a setting. Top: the greedy evaluations
(evals.csv, the mean over each evaluation's episodes: Tetris lines per game, the episodic arm's
success ratio, the continuing arm's paths per episode; another env's return), the training
episodes faint (sampled actions, binned as Figures 8, 12 and 14 bin a seed), the eval score of a
finished run and, where the grid's folder has them, the arm's floor and ceiling on this seed's
test episodes. Bottom: γ1 and γ2 as Eq. 12 moves them (adaptive), or the run's one γ: fixed, or
Eq. 23's increasing schedule. A run folder under figures/data/ (the committed logs, read-only)
is plotted to the current folder unless --out says where. A run with no evaluation yet is
plotted with its γ and training episodes only, and says so.
"""

import argparse
import json
import os
import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")  # a file, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from logs import EVAL_MEASURE, REFERENCES, read_csv, read_training  # noqa: E402  (this folder,
from logs import reference_scores, run_evals, run_setting  # noqa: E402  as the imports below)
from plots import REFERENCE_STYLES, STEP_BINS, color, measure, step_axis, step_label  # noqa: E402
from plots import style  # noqa: E402
from stats import EVAL_LAST, binned_by_step, eval_score  # noqa: E402
from tasks import STEP_UNITS, TASKS, label  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TASK_OF_ENV = {"Tetris-v0": "tetris", "PlanarArm-v0": "arm_episodic",
               "PlanarArmContinuing-v0": "arm_continuing"}


class RunError(ValueError):
    """Something plot_run.py cannot plot: the message is its one error line."""


def read_run(run):
    """(args, updates, evals, training) of a run folder: args.json, updates.csv[.gz] as columns,
    (steps, eval means) or None, the training episodes (logs.read_training) or None."""
    if not run.exists():
        raise RunError(f"{run}: no such folder")
    if not run.is_dir():
        raise RunError(f"{run} is a file, not a run folder")
    if not (run / "args.json").exists():
        inside = sorted(p.name for p in run.iterdir() if (p / "args.json").exists())
        if inside:  # a grid's folder: name a run in it
            raise RunError(f"{run} is not a run folder but holds {len(inside)} runs: give one, "
                           f"e.g. {run / inside[0]}")
        raise RunError(f"{run} is not a run folder: no args.json (ppo_adg.py and sac_adg.py "
                       "write one)")
    try:
        args = json.loads((run / "args.json").read_text())
    except (OSError, ValueError) as e:
        raise RunError(f"{run / 'args.json'} cannot be read: {e}") from None
    if not (isinstance(args, dict) and {"gamma", "seed", "env_id"} <= set(args)):
        raise RunError(f"{run / 'args.json'} is not a run's arguments (no gamma, seed or env_id)")
    path = next((run / n for n in ("updates.csv", "updates.csv.gz") if (run / n).exists()), None)
    try:
        updates = read_csv(path) if path else {}
        task = TASK_OF_ENV.get(args["env_id"])
        evals = run_evals(run, task) if task else other_env_evals(run)
        training = read_training(run)
    except (OSError, EOFError, ValueError, KeyError, TypeError) as e:
        # a row cut mid-write, a gzip cut short: one line naming the run, not a traceback
        raise RunError(f"{run}: a log cannot be read ({type(e).__name__}: {e})") from None
    if not updates:
        raise RunError(f"{run} has logged no update yet: nothing to plot (updates.csv is "
                       "written from the first update on)")
    if not {"global_step", "gamma1", "gamma2"} <= set(updates):
        raise RunError(f"{path} has no global_step, gamma1 or gamma2 column: not a run's log")
    return args, updates, evals, training


def other_env_evals(run):
    """(steps, mean return per evaluation) of a run on an env of none of the paper's tasks
    (ppo_adg.py --env-id CartPole-v1): the return is the one measure every env logs."""
    rows = read_csv(run / "evals.csv") if (run / "evals.csv").exists() else {}
    if not rows:
        return None
    steps = np.unique(rows["global_step"])
    return steps, np.array([rows["episode_return"][rows["global_step"] == s].mean()
                            for s in steps])


def out_path(run, out):
    """Where the PNG goes: --out, else run/plot.png, or ./plot_<run>.png for a committed run
    (figures/data/ is read-only). Refuses figures/data/, a missing folder and a non-PNG name."""
    if out is None:
        out = run / "plot.png"
        if is_committed(run):
            out = Path.cwd() / f"plot_{run.resolve().name}.png"
            if is_committed(out.parent):
                raise RunError(f"{run} is a committed run and the current folder is inside "
                               "figures/data/ too (read-only): give --out PATH")
    elif out.suffix.lower() != ".png":
        raise RunError(f"--out {out}: not a .png file name")
    elif out.is_dir():
        raise RunError(f"--out {out} is a folder: give a file name ending in .png")
    elif not out.parent.is_dir():
        raise RunError(f"--out {out}: no folder {out.parent}")
    if is_committed(out.parent):
        raise RunError(f"{out}: figures/data/ holds the committed logs; give --out elsewhere")
    if not os.access(out.parent, os.W_OK):
        raise RunError(f"{out}: cannot write into {out.parent}; give --out elsewhere")
    return out


def is_committed(path):
    """Whether `path` is a figures/data/ folder or inside one: this checkout's or another's."""
    parts = path.resolve().parts
    return any(parts[i:i + 2] == ("figures", "data") for i in range(len(parts) - 1))


def gamma_panel(ax, args, setting, updates):
    """γ against steps: adaptive's γ1 and γ2 until they meet (Eq. 12), else the run's one γ.
    Returns (step, γ) where γ1 met γ2, or None."""
    steps = updates["global_step"]
    unit = STEP_UNITS.get(TASK_OF_ENV.get(args["env_id"]), "env steps")
    if setting == "adaptive":
        ax.plot(steps, updates["gamma1"], color=color(setting), lw=2,
                label="γ1: trains the policy; Eq. 12 raises it")
        ax.plot(steps, updates["gamma2"], color=color(setting), lw=1.6, ls="--",
                label="γ2: the baseline critic's; Eq. 12 lowers it")
        met = np.flatnonzero(updates["gamma1"] == updates["gamma2"])  # as stats.coin_flip_test
        if not len(met):
            ax.plot([], [], " ", label=f"not met by {steps[-1]:,.0f} {unit} "
                    f"(γ2 − γ1 = {updates['gamma2'][-1] - updates['gamma1'][-1]:.3f})")
            return None
        at, gamma = float(steps[met[0]]), float(updates["gamma1"][met[0]])
        share = at / args["total_steps"] if args.get("total_steps") else None
        ax.axvline(at, color="0.4", ls=":", lw=1,
                   label=f"met at γ = {gamma:.4f}, at {at:,.0f} {unit}"
                   + (f" ({share:.1%} of the budget)" if share else ""))
        return at, gamma
    name = f"{label(setting)} (fixed)"
    if setting == "increasing":
        name = (f"increasing, Eq. 23: γ ← 1 − 0.98 (1 − γ) each update, from "
                f"{args.get('gamma1_init', 0.5):g} up to {args.get('gamma2_init', 0.99):g}")
    ax.plot(steps, updates["gamma1"], color=color(setting), lw=2,
            ls=style(setting)["ls"], label=name)
    return None


def zoom(ax, updates, met, unit):
    """An inset of Eq. 12's moves up to 3 times the meeting step: on a linear axis they are a
    sliver at its left (the discounts meet in the first few percent of a run)."""
    at, gamma = met
    low, high = ax.get_ylim()
    # above or below the flat line the run trains with after the meeting, left of the legend
    bottom = 0.1 if (gamma - low) / (high - low) > 0.55 else 0.5
    inset = ax.inset_axes([0.16, bottom, 0.34, 0.4])
    shown = updates["global_step"] <= 3 * at
    for column, ls in (("gamma1", "-"), ("gamma2", "--")):
        inset.plot(updates["global_step"][shown], updates[column][shown], color=color("adaptive"),
                   lw=1.4, ls=ls)
    inset.axvline(at, color="0.4", ls=":", lw=1)
    inset.set_xlim(0, 3 * at)
    inset.set_title(f"zoom: the first {3 * at:,.0f} {unit}", fontsize=7)
    inset.tick_params(labelsize=6)
    inset.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    inset.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(step_label))


def score_panel(ax, run, args, task, setting, evals, training, last_step):
    """The greedy evaluations, the training episodes faint, the eval score of a finished run and
    the arm's reference controllers where the grid has them. Returns a note on what is missing,
    or None."""
    games = "games" if task == "tetris" else "episodes"
    policy = "greedy" if task in ("tetris", None) else "deterministic policy"
    shown, drew_training = [], False
    if training is not None:
        try:
            values = measure(task, training) if task else training["episode_return"]
        except (KeyError, ValueError):  # a log without the measure: plot the rest
            values = None
        if values is not None:
            # binned as Figures 8, 12 and 14 bin a seed: a run logs thousands of games
            edges = np.linspace(0, last_step, STEP_BINS + 1)
            edges[-1] = np.nextafter(last_step, np.inf)  # the last episode falls in the last bin
            binned = binned_by_step(training["global_step"], values, edges, training["weight"])
            what = ("success ratio of the last 100, " if task == "arm_episodic" else "")
            ax.plot((edges[:-1] + edges[1:]) / 2, binned, color="0.55", lw=1.2, alpha=0.6,
                    label=f"training {games} (sampled actions): {what}mean per 1/{STEP_BINS} "
                    "of the steps")
            shown += [v for v in binned if v == v]
            drew_training = True
    note = None
    if evals is None:
        # "yet" unless the run is over (runs made before the agents evaluated)
        missing = "no evaluation logged" + ("" if (run / "final.json").exists() else " yet")
        ax.plot([], [], " ", label=f"{missing} (evals.csv)")
        note = (f"{missing} (evals.csv): plotted γ"
                + (" and the training episodes only" if drew_training else " only"))
    else:
        steps, means = evals
        count = args.get("eval_episodes")
        each = f"mean of {count} {games}" if count else f"mean over its {games}"
        if task == "arm_episodic":
            each = f"share of {count or 'its'} episodes reaching the goal"
        if task == "arm_continuing" and args.get("eval_max_steps"):
            each += f" of up to {args['eval_max_steps']:,} steps"
        line = style(setting)
        ax.plot(steps, means, color=line["color"], marker=line["marker"], lw=1.8, ms=5,
                zorder=5, label=f"evaluation ({policy}): {each}")
        shown += list(means)
        if (run / "final.json").exists():  # the tables' eval score: a finished run's
            score = eval_score(steps, means)
            start = (1 - EVAL_LAST) * steps[-1]
            ax.axvspan(start, steps[-1], color="0.92", zorder=0)
            ax.hlines(score, start, steps[-1], color="black", lw=1.2, ls="--", zorder=6,
                      label=f"eval score {score:.3g}: mean of the evaluations in the last "
                      f"{EVAL_LAST:.0%} of steps (shaded)")
    if task in ("arm_episodic", "arm_continuing"):
        reference_lines(ax, run, args, task, shown)
    return note


def reference_lines(ax, run, args, task, shown):
    """The arm's floor and ceiling on this seed's evaluation episodes, where figures/references.py
    logged them beside the run; a line far off the run's values only in the legend."""
    for controller, by_seed in reference_scores(run.parent, EVAL_MEASURE[task]).items():
        level = by_seed.get(int(args["seed"]))
        if level is None:
            continue
        name = f"{REFERENCES[controller]}: {level:.3g}"
        low, high = (min(shown), max(shown)) if shown else (level, level)
        if high - low and not low - (high - low) <= level <= high + (high - low):
            # drawing it would squash the run's curves flat
            ax.plot([], [], **REFERENCE_STYLES[controller], label=f"{name}, off the axis")
            continue
        ax.axhline(level, **REFERENCE_STYLES[controller], zorder=2.5, label=name)


def title(run, args, setting, updates):
    """'Tetris-v0, adaptive, seed 1 (PPO, ppo_adg.py)' over the folder and how far it ran."""
    agent = "PPO, ppo_adg.py" if "num_minibatches" in args else "SAC, sac_adg.py"
    unit = STEP_UNITS.get(TASK_OF_ENV.get(args["env_id"]), "env steps")
    last = updates["global_step"][-1]
    if (run / "final.json").exists():
        status = f"finished: {last:,.0f} {unit}"
    else:
        budget = (f" of {args['total_steps']:,} {unit}" if args.get("total_steps")
                  else f" {unit}")
        status = f"unfinished (no final.json): {last:,.0f}{budget} logged"
    return (f"{args['env_id']}, {label(setting)}, seed {args['seed']} ({agent})\n"
            f"{display(run)}; {status}")


def display(path):
    """A path as the user would type it: relative to the current folder, else to the repository,
    when inside it."""
    path = path.resolve()
    for base in (Path.cwd(), ROOT):
        if base in path.parents:
            return str(path.relative_to(base))
    return str(path)


def plot_run(run, out=None, log_steps=False):
    """Draw the run's two panels to `out` (out_path's default if None); returns (path written,
    note on what it lacks or None)."""
    run = Path(run)
    args, updates, evals, training = read_run(run)
    out = out_path(run, None if out is None else Path(out))
    task = TASK_OF_ENV.get(args["env_id"])
    setting = run_setting(args)[0]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True,
                                      gridspec_kw=dict(height_ratios=[3, 2]))
    last_step = max(updates["global_step"][-1], evals[0][-1] if evals else 0)
    note = score_panel(top, run, args, task, setting, evals, training, last_step)
    met = gamma_panel(bottom, args, setting, updates)
    if met:  # the meeting on the score's axis too: what the run scored from then on
        top.axvline(met[0], color="0.4", ls=":", lw=1)
    # the measure's name without the training figures' smoothing note: both panels' unit
    top.set_ylabel(TASKS[task][1].split(" (")[0] if task else "episode return")
    top.legend(fontsize=7.5, loc="best", framealpha=0.85)
    low, high = bottom.get_ylim()
    bottom.set_ylim(min(low, 0.48), max(high, 1.0))  # the paper's range of γ, 0.5 to 0.99
    if met and not log_steps and met[0] < 0.1 * last_step:
        zoom(bottom, updates, met, STEP_UNITS.get(task, "env steps"))
    bottom.set_ylabel("discount factor γ")
    bottom.legend(fontsize=7.5, loc="lower right", framealpha=0.85)
    for ax in (top, bottom):
        ax.grid(alpha=0.3, lw=0.5)
    if task:
        step_axis(bottom, task, log=log_steps)
    else:
        if log_steps:
            bottom.set_xscale("log")
        bottom.set_xlabel("env steps" + (" (log scale)" if log_steps else ""))
        bottom.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(step_label))
    if not log_steps:
        bottom.set_xlim(0, last_step * 1.02)
    fig.suptitle(title(run, args, setting, updates), fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=110)
    except OSError as e:
        raise RunError(f"{out}: cannot write it ({e.strerror or e}); give --out elsewhere"
                       ) from None
    finally:
        plt.close(fig)
    return out, note


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="plot_run.py", description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.error = lambda message: parser.exit(2, f"plot_run.py: error: {message} (see --help)\n")
    parser.add_argument("run_dir", metavar="RUN_DIR",
                        help="a run folder: runs/<env>__<mode>__s<seed>/, a --run-dir, or a "
                        "committed one under figures/data/<grid>/")
    parser.add_argument("--out", metavar="PATH", default=None,
                        help="the PNG to write (default: RUN_DIR/plot.png; for a run under "
                        "figures/data/, ./plot_<run folder name>.png)")
    parser.add_argument("--log-steps", action="store_true",
                        help="a log step axis: γ1 and γ2 meet in the first few percent of a run")
    args = parser.parse_args(argv)
    try:
        out, note = plot_run(args.run_dir, args.out, args.log_steps)
    except RunError as e:
        parser.exit(2, f"plot_run.py: error: {e}\n")
    if note:
        print(f"plot_run.py: {args.run_dir}: {note}", file=sys.stderr)
    print(out)
    return out


if __name__ == "__main__":
    main()
