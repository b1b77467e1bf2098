"""The pilot that chose each grid's budget: eval score against budget, and where the curves flatten.

    python figures/pilot.py [--data figures/data] [--out figures]

Reads the pilot runs under `DATA/pilot_<task>/` (grid.py's pilot tasks: one seed of adaptive, the
best and the worst fixed γ of the earlier tables, run 5-10x the earlier grids' budgets with
evaluations along the way) and writes `pilot.md` and `fig_pilot.png`.

The measure is the tables' eval score: S(B), the mean of a run's evaluations in (0.8 B, B], what
the tables would report had the run stopped at B (B is moved to the evaluation that ends it: PPO
evaluates at the first whole update past each multiple of --eval-every). A run is *flat* at B when
the last 20% of the run raised it by less than 10%: rise(B) = (S(B) - S(0.8 B)) / S(B) < 0.1 (a
fall counts as flat: no longer rising; a run at S(B) <= 0 has not started and is not). One seed's
evaluations are noisy (10 episodes each on the arm), so the budgets checked are multiples of the
earlier grid's (1x, 1.5x, 2x, ...), whose windows hold several evaluations, and a run is flat *from*
B when it is flat at B and at the next multiple too: one low window alone does not make a curve
flat. A grid's budget is the latest of its runs' flat-from budgets, leaving out a run that has not
started: S(B) below 5% of the pilot's best S(B) at every budget (γ = 0.99 on the continuing arm,
about 0.1 paths per episode beside 20, has no rise to speak of and cannot flatten).
"""

import argparse
import json
import textwrap
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import grid  # noqa: E402  (this folder, as the imports below: the grids' chosen budgets)
from logs import (REFERENCES, non_training_share, read_csv, read_references,  # noqa: E402
                  run_evals, run_setting)
from plots import color  # noqa: E402
from stats import STARTED  # noqa: E402  (a run has started to learn at 5% of the best)
from tasks import label  # noqa: E402

HERE = Path(__file__).resolve().parent
FLAT, WINDOW = 0.10, 0.2
# pilot folder: (the task whose measure it uses, its title, the earlier grid's budget)
PILOTS = {
    "pilot_tetris": ("tetris", "Tetris, greedy lines per game", 3_000_000),
    "pilot_arm_episodic": ("arm_episodic", "Episodic arm, success ratio", 60_000),
    "pilot_arm_wide_goals": ("arm_episodic", "Episodic arm, goals anywhere, success ratio", 60_000),
    "pilot_arm_continuing": ("arm_continuing", "Continuing arm, paths per episode", 60_000),
    # the arm grids' rerun (issue 26): budgets in units of 50k steps
    "pilot_planning_episodic": ("arm_episodic", "Episodic arm, planning learner, goals anywhere, "
                                "success ratio", 50_000),
    "pilot_planning_continuing": ("arm_continuing", "Continuing arm, planning learner, goals "
                                  "anywhere, paths per 5,000-step episode", 50_000),
    # the arm on the paper's regime (issue 37: beta 0.8), with the search's learner before its
    # alpha candidates (alpha 0.005), then with the learner it chose (alpha 0.015)
    "pilot37_a0005_arm_episodic": ("arm_episodic", "Episodic arm, beta 0.8, alpha 0.005, "
                                   "success ratio", 50_000),
    "pilot37_a0005_arm_continuing": ("arm_continuing", "Continuing arm, beta 0.8, alpha 0.005, "
                                     "paths per 5,000-step episode", 50_000),
    "pilot37_arm_episodic": ("arm_episodic", "Episodic arm, beta 0.8, alpha 0.015 (the default), "
                             "success ratio", 50_000),
    "pilot37_arm_continuing": ("arm_continuing", "Continuing arm, beta 0.8, alpha 0.015 (the "
                               "default), paths per 5,000-step episode", 50_000),
}
GRID_OF = {"pilot_tetris": "tetris", "pilot_arm_episodic": "arm_episodic",
           "pilot_arm_wide_goals": "arm_episodic", "pilot_arm_continuing": "arm_continuing",
           "pilot_planning_episodic": "arm_episodic", "pilot_planning_continuing": "arm_continuing",
           "pilot37_a0005_arm_episodic": "arm_episodic",
           "pilot37_a0005_arm_continuing": "arm_continuing",
           "pilot37_arm_episodic": "arm_episodic", "pilot37_arm_continuing": "arm_continuing"}
# a pilot's setting run by the same command elsewhere (one of the search's runs): read from there
BORROWED = {"pilot_planning_episodic": {
    "fixed0.98": "search_arm_episodic/PlanarArm-v0__fixed0.98__wsher__s1"},
    # the issue 37 search's runs of the same learners (alpha 0.005: fix on the episodic arm,
    # fix_nocut on the continuing; alpha 0.015, the default: fix_a0015, fix_nocut_a0015), the
    # scale and alpha spelt out in their commands
    "pilot37_a0005_arm_episodic": {
        "fixed0.98": "search37_arm_episodic/PlanarArm-v0__fixed0.98__fix__s1",
        "fixed0.5": "search37_arm_episodic/PlanarArm-v0__fixed0.5__fix__s1"},
    "pilot37_a0005_arm_continuing": {
        f"fixed{gamma}": ("search37_arm_continuing/"
                          f"PlanarArmContinuing-v0__fixed{gamma}__fix_nocut__s1")
        for gamma in ("0.75", "0.9", "0.99")},
    "pilot37_arm_episodic": {
        "fixed0.98": "search37_arm_episodic/PlanarArm-v0__fixed0.98__fix_a0015__s1",
        "fixed0.5": "search37_arm_episodic/PlanarArm-v0__fixed0.5__fix_a0015__s1"},
    "pilot37_arm_continuing": {
        f"fixed{gamma}": ("search37_arm_continuing/"
                          f"PlanarArmContinuing-v0__fixed{gamma}__fix_nocut_a0015__s1")
        for gamma in ("0.75", "0.99")}}
# a grid's budget row comes from its newest pilot with runs: the planning pilots replace the earlier
NEWER = {"pilot_arm_episodic": "pilot_planning_episodic",
         "pilot_arm_wide_goals": "pilot_planning_episodic",
         "pilot_arm_continuing": "pilot_planning_continuing",
         "pilot_planning_episodic": "pilot37_a0005_arm_episodic",
         "pilot_planning_continuing": "pilot37_a0005_arm_continuing",
         "pilot37_a0005_arm_episodic": "pilot37_arm_episodic",
         "pilot37_a0005_arm_continuing": "pilot37_arm_continuing"}
SEEDS = 5  # the grids' seeds
# the budgets checked, in units of the earlier grid's
MULTIPLES = (1, 1.5, 2, 2.5, 3, 4, 5, 6, 7.5, 10)


def end_of(steps, budget):
    """The evaluation step that ends a run stopped at `budget`: the first at or past it, if within
    2% (PPO evaluates after whole updates), else budget itself."""
    past = steps[(steps >= budget) & (steps <= 1.02 * budget)]
    return float(past[0]) if len(past) else float(budget)


def score(steps, means, budget):
    """S(budget): the mean of the evaluations in (0.8 end, end], end = end_of(budget); None if
    none."""
    end = end_of(steps, budget)
    inside = (steps > (1 - WINDOW) * end) & (steps <= end)
    return float(means[inside].mean()) if inside.any() else None


def rise(steps, means, budget):
    """(S(budget) - S(0.8 budget)) / S(budget); None if either window holds no evaluation or the run
    did not reach budget."""
    end = end_of(steps, budget)
    now, before = score(steps, means, end), score(steps, means, (1 - WINDOW) * end)
    if end > steps[-1] or now is None or before is None:
        return None
    return (now - before) / now if now > 0 else np.inf


def flat_at(steps, means, budget):
    r = rise(steps, means, budget)
    return r is not None and r < FLAT


def flat_from(steps, means, budgets):
    """The smallest of `budgets` (ascending) at which the run is flat and still flat at the next
    one, or None."""
    reached = [b for b in budgets if end_of(steps, b) <= steps[-1]]
    return next((b for b, after in zip(reached, reached[1:])
                 if flat_at(steps, means, b) and flat_at(steps, means, after)),
                None)


def cost_per_step(run):
    """Training CPU-seconds per env step, from the last evaluation's train_cpu_s (evaluations
    excluded)."""
    rows = read_csv(run / "evals.csv")
    return float(rows["train_cpu_s"][-1] / rows["global_step"][-1])


def load_pilot(folder, task, borrowed=None):
    """[(setting name, steps, eval means, CPU-s per step, steps run)] for the runs under folder,
    and the borrowed run folders ({setting: folder}) of settings the pilot has not run itself."""
    runs = []
    if folder.is_dir():
        runs = sorted(p for p in folder.iterdir() if (p / "evals.csv").exists())
    own = {run_setting(json.loads((run / "args.json").read_text()))[0] for run in runs}
    for setting, other in (borrowed or {}).items():
        if setting not in own and (other / "evals.csv").exists():
            runs.append(other)
    found = []
    for run in runs:
        args = json.loads((run / "args.json").read_text())
        setting, _ = run_setting(args)
        name = label(setting) + (", goals anywhere"
                                 if "max_goal_distance" in args.get("env_kwargs", "") else "")
        if run.parent != folder:
            name += f" (the run of {run.parent.name})"
        found_evals = run_evals(run, task)
        if found_evals is None:  # started, no evaluation yet
            continue
        steps, means = found_evals
        found.append((setting, name, steps, means, cost_per_step(run), int(steps[-1]),
                      non_training_share(run)))
    return found


def budget_label(steps):
    return f"{steps / 1e6:g}M" if steps >= 1e6 else f"{steps / 1e3:g}k"


def pilot_flat(runs, earlier):
    """A pilot's budget: the latest of its started runs' own flat_from (None if one of them never
    is). Requiring every run flat at one budget and the next would ask more than one seed's
    evaluations can tell: past its flat point, rise(B) of a continuing-arm run still swings by about
    ±15%."""
    budgets = [int(m * earlier) for m in MULTIPLES if m * earlier <= max(r[5] for r in runs) * 1.02]
    counted = [r for r in runs if any(r[1] == c[1] for b in budgets for c in started(runs, b))]
    flats = [flat_from(steps, means, budgets) for _, _, steps, means, *_ in counted]
    return max(flats) if flats and all(flats) else None


def started(runs, budget):
    """The runs whose S(budget) is at least STARTED x the pilot's best S(budget)."""
    scores = [score(steps, means, budget) or 0.0 for _, _, steps, means, *_ in runs]
    return [r for r, sc in zip(runs, scores) if sc >= STARTED * max(scores) and sc > 0]


def budget_table(pilots):
    """Each grid's cost in core-hours at its pilot's flat budget and at the budget grid.py runs,
    from the pilot's training CPU per step (all its runs' mean) plus the evaluations' share where
    measured."""
    lines = ["### The budgets chosen", "",
             f"Core-hours for {SEEDS} seeds of every setting: the pilot's training CPU per step "
             "(mean over its runs) times the budget, plus the evaluations' measured share where "
             "grid.py timed the runs (the grids' cap and plan: docs/experiments.md).", "",
             "| grid | runs | pilot: S at the earlier budget → at the last budget checked, "
             "per run | pilot flat from | core-hours there | budget run (grid.py) | core-hours |",
             "|---|---|---|---|---|---|---|"]
    total_flat, total = 0.0, 0.0
    for pilot, runs in pilots.items():
        task = GRID_OF[pilot]
        if (pilot == "pilot_arm_episodic" and "pilot_arm_wide_goals" in pilots
                and grid_samples_wide()):
            continue  # the episodic grid runs goals anywhere: its budget is the wide-goal pilot's
        if pilot == "pilot_arm_wide_goals" and not grid_samples_wide():
            continue
        if NEWER.get(pilot) in pilots:
            continue  # the grid's rerun: its budget is the newer pilot's
        n_runs = (SEEDS * len(grid.GRIDS[task]["gammas"])
                  * len(grid.GRIDS[task].get("variants", {"": []})))
        shares = [r[6] for r in runs if r[6] is not None]
        per_step = np.mean([r[4] for r in runs]) / (1 - (np.mean(shares) if shares else 0)) / 3600
        flat, chosen = pilot_flat(runs, PILOTS[pilot][2]), grid.GRIDS[task]["total_steps"]
        flat_cell = (f"{budget_label(flat)} | {n_runs * per_step * flat:.1f}" if flat
                     else "not within the pilot | –")
        total_flat += n_runs * per_step * (flat or np.nan)
        total += n_runs * per_step * chosen
        lines.append(f"| {task} | {n_runs} | `{pilot}`: {course(runs, PILOTS[pilot][2])} | "
                     f"{flat_cell} | {budget_label(chosen)} | {n_runs * per_step * chosen:.1f} |")
    flat_total = f"{total_flat:.1f}" if np.isfinite(total_flat) else "– (not all flat)"
    lines.append(f"| all {len(lines) - 6} grid{'s' if len(lines) > 7 else ''} | | | | {flat_total} "
                 f"| | **{total:.1f}** |")
    lines += ["", "Flat from: the latest of the pilot's started runs' flat-from budgets (see each "
              "pilot's table)."]
    return "\n".join(lines) + "\n"


def course(runs, earlier):
    """'adaptive 33.3 → 62.2 (9M); ...': each run's S at the earlier budget and at its last budget
    checked."""
    parts = []
    for _, name, steps, means, *_ in runs:
        last = max(int(m * earlier) for m in MULTIPLES if m * earlier <= steps[-1] * 1.02)
        first = score(steps, means, earlier)
        parts.append(f"{name} {'–' if first is None else f'{first:.3g}'} → "
                     f"{score(steps, means, last):.3g} ({budget_label(last)})")
    return "; ".join(parts)


def grid_samples_wide():
    """Whether grid.py's episodic grid draws goals anywhere (the wide-goal pilot decided it)."""
    return any("max_goal_distance" in arg
               for arg in sum(grid.GRIDS["arm_episodic"].get("variants", {}).values(), []))


def pilot_references(folder, task):
    """{label: seed 1's score} of the arm's reference controllers on the pilot's evaluation
    episodes (figures/references.py writes them under <pilot folder>/references/); {} if none."""
    return {name: by_seed[1] for name, by_seed in read_references(folder, task).items()
            if 1 in by_seed}


def pilot_table(pilot, runs, earlier, references=None):
    """A pilot's S(B) and rise(B) per run; `references` ({label: score}) adds a row per
    reference controller, its score in every column (it does not train)."""
    task, title, _ = PILOTS[pilot]
    ran = max(r[5] for r in runs)
    shares = [r[6] for r in runs if r[6] is not None]
    budgets = [int(m * earlier) for m in MULTIPLES if m * earlier <= ran * 1.02]
    lines = [f"### {title} (`{pilot}`, seed 1)", "",
             "S(B), the eval score had the run stopped at B, and in brackets rise(B), the change "
             "over its last 20% (none where S(B) = 0). "
             f"Budgets in units of the earlier grid's {budget_label(earlier)}.", "",
             "| run | "
             + " | ".join(f"{m:g}x ({budget_label(b)})" for m, b in zip(MULTIPLES, budgets))
             + " | ran to | flat from | training CPU-min per " + budget_label(earlier) + " |",
             "|---|" + "---|" * (len(budgets) + 3)]
    flats = []
    for _, name, steps, means, cost, reached, _ in runs:
        cells = []
        for b in budgets:
            r = rise(steps, means, b)
            cells.append("–" if r is None
                         else f"{score(steps, means, b):.3g} ({r:+.0%})" if np.isfinite(r)
                         else f"{score(steps, means, b):.3g}")  # S = 0: no rise to speak of
        flats.append(flat_from(steps, means, budgets))
        not_started = all(name not in {r[1] for r in started(runs, b)} for b in budgets)
        flat = ("not started" if not_started
                else budget_label(flats[-1]) if flats[-1] else "not within the run")
        lines.append(f"| {name} | {' | '.join(cells)} | {budget_label(reached)} | {flat} | "
                     f"{cost * earlier / 60:.1f} |")
    for name, reference in (references or {}).items():
        cells = [f"{reference:.3g}"] * len(budgets)
        lines.append(f"| {name} | {' | '.join(cells)} | – | – | – |")
    together = pilot_flat(runs, earlier)
    verdict = (f"Every started run flat from **{budget_label(together)}** or earlier." if together
               else "Not every started run is flat within the pilot.")
    if shares:
        verdict += (" Not training (evaluations, start-up, steps redone after a resume): "
                    f"{min(shares):.1%}–{max(shares):.1%} of the process CPU of the "
                    f"{len(shares)} runs grid.py timed (process_cpu.csv).")
    return "\n".join(lines + ["", verdict]) + "\n"


def pilot_figure(pilots, out, references=None):
    """A panel per pilot: each evaluation thin, S(B) bold, the earlier budget and 3x marked, the
    reference controllers' scores ({pilot: {label: score}}) as horizontal lines; each
    panel's legend below it (inside, it sat on the curves), its title wrapped to its width. Sized
    to read at page width."""
    cols = min(2, len(pilots))
    rows = -(-len(pilots) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.1 * rows), squeeze=False,
                             layout="constrained")
    for ax in axes.flat[len(pilots):]:
        ax.set_visible(False)
    for ax, (pilot, runs) in zip(axes.flat, pilots.items()):
        task, title, earlier = PILOTS[pilot]
        settings = [r[0] for r in runs]
        for setting, name, steps, means, *_ in runs:
            c = color(setting, settings)
            ax.plot(steps, means, color=c, lw=0.6, alpha=0.6)
            ax.plot(steps, [score(steps, means, b) for b in steps], color=c, lw=2, label=name)
        for m in (1, 3):
            ax.axvline(m * earlier, color="grey", ls=":" if m == 1 else "--", lw=0.8)
        for name, reference in (references or {}).get(pilot, {}).items():
            floor = name == REFERENCES["straight_line"]
            ax.axhline(reference, color="black", ls=":" if floor else "--", lw=1, label=name)
        ax.xaxis.set_major_formatter(
            matplotlib.ticker.FuncFormatter(lambda x, _: budget_label(x) if x else "0"))
        # one line cut "paths per 5,000-step episode" off at the figure's edge
        ax.set_title(textwrap.fill(title, 50), fontsize=10)
        ax.set_xlabel("env steps (dotted: earlier budget, dashed: 3x)", fontsize=9.5)
        ax.tick_params(labelsize=9)
        names = ax.get_legend_handles_labels()[1]
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8.5, frameon=False,
                  ncol=1 if max(map(len, names)) > 24 else 3)
    fig.suptitle("Pilot, one seed per setting. Thin: each evaluation; bold: S(B), the mean of the "
                 "evaluations in the last 20% of B", fontsize=11)
    fig.savefig(out / "fig_pilot.png", dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data",
                        help="folder holding the pilot_<task> folders")
    parser.add_argument("--out", type=Path, default=HERE,
                        help="where pilot.md and fig_pilot.png go")
    args = parser.parse_args(argv)
    pilots = {p: load_pilot(args.data / p, PILOTS[p][0],
                            {k: args.data / v for k, v in BORROWED.get(p, {}).items()})
              for p in PILOTS}
    pilots = {p: runs for p, runs in pilots.items() if runs}
    if not pilots:
        print(f"pilot: no runs under {args.data}/pilot_*, skipped")
        return
    parts = ["# The pilot: eval score against budget", "",
             "Made by `python figures/pilot.py` (also run by make_figures.py) from "
             "`figures/data/pilot_*/`. "
             f"S(B): the mean of a run's evaluations in the last {WINDOW:.0%} of B. Flat at B: "
             f"rise(B) = (S(B) − S(0.8 B)) / S(B) < {FLAT:.0%}; flat from B: at B and at the "
             "next budget checked. "
             "CPU-minutes: training only, from evals.csv's train_cpu_s. Where a pilot has them, "
             "the arm's reference controllers (figures/references.py) play the same evaluation "
             "episodes: the straight line (the floor) and the grid planner (the ceiling).", ""]
    references = {p: pilot_references(args.data / p, PILOTS[p][0]) for p in pilots}
    parts += [pilot_table(p, runs, PILOTS[p][2], references[p]) for p, runs in pilots.items()]
    parts += [budget_table(pilots)]
    (args.out / "pilot.md").write_text("\n".join(parts))
    pilot_figure(pilots, args.out, references)
    print(f"pilot: {sum(map(len, pilots.values()))} runs -> pilot.md, fig_pilot.png")


if __name__ == "__main__":
    main()
