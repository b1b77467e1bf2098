"""The search for an arm learner that plans around obstacles (issue 25): its table and curves.

    python figures/arm_search.py [--data figures/data] [--out figures]

Reads the committed runs of the two search grids (figures/data/search_arm_episodic/ and
search_arm_continuing/, made by `grid.py search_arm_episodic` and collected), one folder per
candidate and seed, and the reference controllers' rows on the same evaluation episodes
(figures/references.py). Writes `arm_search.md` (the table) and `fig_arm_search.png` (greedy
score against env steps and against core-minutes of training for every candidate and seed, with
the straight-line floor and the planner's ceiling; the continuing arm's a row per gamma). The
score of an evaluation is the success ratio (episodic) or the paths per episode (continuing) of
its greedy episodes; core-minutes are evals.csv's train_cpu_s.
"""
import argparse
import csv
import json
import shlex
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import grid  # noqa: E402  (this folder: the candidates' flags)
from logs import reference_scores  # noqa: E402  (this folder: the reference controllers' logs)
from plots import step_label  # noqa: E402  (ticks as 50k)

HERE = Path(__file__).resolve().parent
TASKS = {"search_arm_episodic": ("goal_reached", "success ratio (greedy)", "episodic arm"),
         "search_arm_continuing": ("paths", "paths per episode (greedy)", "continuing arm")}
MAIN_GAMMA = {"search_arm_episodic": "0.98", "search_arm_continuing": "0.75"}
MARKS = (15, 60)  # core-minutes at which the table reads each run
BASELINE = "base"  # the learner before the search: its cost per env step is 1x
# the planning pilot of each task (grid.py pilot_planning_*): its fixed-γ runs at the search's γ
# are today's defaults, the search's best candidate, run on to the pilot's budget; shown as
# candidate "default" (they ran on another machine than the search, so their CPU is not compared)
PILOTS = {"search_arm_episodic": "pilot_planning_episodic",
          "search_arm_continuing": "pilot_planning_continuing"}
DEFAULT = "default"


def read_evals(run):
    """[(step, core-minutes, score)] of a run's evaluations, score as TASKS measures it."""
    by_step = {}
    with open(run / "evals.csv", newline="") as f:
        for row in csv.DictReader(f):
            by_step.setdefault(int(row["global_step"]), []).append(row)
    return by_step


def run_key(run):
    """(candidate, gamma, seed) of a search run folder <env>__fixed<gamma>__<candidate>__s<seed>."""
    name, seed = run.name.rsplit("__s", 1)
    return name.split("__")[-1], name.split("__")[1].removeprefix("fixed"), int(seed)


def run_evals(run, measure):
    """[(step, core-minutes, score)] of one run folder's evaluations."""
    evals = []
    for step, rows in sorted(read_evals(run).items()):
        minutes = max(float(row["train_cpu_s"]) for row in rows) / 60
        score = float(np.mean([float(row[measure]) for row in rows]))
        evals.append((step, minutes, score))
    return evals


def load(folder, measure):
    """{(candidate, gamma): {seed: [(step, core-minutes, score)]}} of a search grid's runs."""
    runs = {}
    if not Path(folder).is_dir():
        return runs
    for run in sorted(Path(folder).iterdir()):
        if "__s" not in run.name or not (run / "evals.csv").exists():
            continue
        candidate, gamma, seed = run_key(run)
        runs.setdefault((candidate, gamma), {})[seed] = run_evals(run, measure)
    return runs


def load_pilot(folder, gammas, measure):
    """{(DEFAULT, gamma): {seed: evals}} of a planning pilot's fixed-γ runs at these γ."""
    runs = {}
    if not Path(folder).is_dir():
        return runs
    for run in sorted(Path(folder).iterdir()):
        if "__s" not in run.name or not (run / "evals.csv").exists():
            continue
        _, gamma, seed = run_key(run)  # <env>__fixed<gamma>__s<seed>: no candidate part
        if gamma in gammas:
            runs.setdefault((DEFAULT, gamma), {})[seed] = run_evals(run, measure)
    return runs


def floor_and_ceiling(folder, measure):
    """{controller: {seed: score}} of the reference controllers on the runs' eval episodes."""
    return reference_scores(folder, measure)


def finished_runs(folder):
    """{(candidate, gamma, seed)} of the runs that ran their whole budget (a final.json)."""
    found = set()
    if not Path(folder).is_dir():
        return found
    for run in Path(folder).iterdir():
        if "__s" in run.name and (run / "final.json").exists():
            found.add(run_key(run))
    return found


def at_minutes(evals, minutes, finished=False):
    """The score of the last evaluation at most `minutes` core-minutes in, or None if the run
    stopped more than 10% short of that without finishing its budget (a run that finished sooner
    scores its last evaluation)."""
    before = [e for e in evals if e[1] <= minutes]
    if not before or (evals[-1][1] < 0.9 * minutes and not finished):
        return None
    return before[-1][2]


def took_off(evals, floor):
    """(step, core-minutes) of the first evaluation at or above the straight-line floor from
    which the run stays above it on average: every stretch of evaluations from it or a later one
    to the last averages at least the floor. A run at the floor whose noise crosses it now and
    then has not taken off."""
    if floor is None:
        return None
    scores = [score for _, _, score in evals]
    suffix_means = [np.mean(scores[index:]) for index in range(len(scores))]
    for index, (step, minutes, score) in enumerate(evals):
        if score >= floor and min(suffix_means[index:]) >= floor:
            return step, minutes
    return None


def candidate_flags(task, candidate):
    """The candidate's flags as a shell would take them, with the task's own training flags
    (the search grids' alpha and arrival rule) where the candidate does not set them."""
    if candidate == DEFAULT:
        return "nothing: the defaults of the time (the planning pilot's run)"
    flags = list(grid.ARM_CANDIDATES[candidate])
    task_args = grid.GRIDS[task].get("args", [])
    for name, value in zip(task_args[::2], task_args[1::2]):
        if not name.startswith("--eval") and name not in flags:
            flags += [name, value]
    return shlex.join(flags) or "nothing"


def last_fifth(evals):
    """The mean score of the evaluations in the run's last 20% of steps (the grids' eval score,
    here of however far the run went)."""
    last_step = evals[-1][0]
    return float(np.mean([score for step, _, score in evals if step >= 0.8 * last_step]))


def cost_per_step(evals):
    """Training CPU seconds per env step, from the last evaluation."""
    step, minutes, _ = evals[-1]
    return 60 * minutes / step


def fmt(value, digits=2):
    if value is None:
        return "–"
    return f"{value:.{digits}f}"


def table(task, runs, refs, finished=(), base_runs=None):
    """The task's search table; finished: finished_runs' (candidate, gamma, seed); base_runs:
    {seed: evals} of the run whose CPU per step is 1x (None: the task's own BASELINE run)."""
    if base_runs is None:
        base_runs = runs.get((BASELINE, MAIN_GAMMA[task]), {})
    measure_name = TASKS[task][1]
    lines = [f"### {TASKS[task][2]} ({measure_name}; goals anywhere)", "",
             "| candidate | γ | its flags | CPU per step vs "
             "base's run | seed | at 15 core-min | at 60 core-min | last (steps, core-min) | "
             "eval score: mean of the last 20% of steps | took off (step, core-min) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    base_costs = [cost_per_step(e) for e in base_runs.values()]
    order = [*grid.ARM_CANDIDATES, DEFAULT]
    for key in sorted(runs, key=lambda key: (key[1] != MAIN_GAMMA[task], key[1],
                                             order.index(key[0]))):
        candidate, gamma = key
        flags = candidate_flags(task, candidate)
        costs = [cost_per_step(e) for e in runs[key].values()]
        relative = "–"
        if base_costs and candidate != DEFAULT:
            relative = f"{np.mean(costs) / np.mean(base_costs):.2f}×"
        for seed, evals in sorted(runs[key].items()):
            step, minutes, score = evals[-1]
            off = took_off(evals, refs["straight_line"].get(seed))
            off_text = "not yet"
            if off:
                off_text = f"{off[0]:,}, {off[1]:.0f}"
            done = (candidate, gamma, seed) in finished
            stopped = ""
            if not done:
                stopped = ", stopped"
            lines.append(f"| {candidate} | {gamma} | `{flags}` | {relative} | {seed} | "
                         f"{fmt(at_minutes(evals, MARKS[0], done))} | "
                         f"{fmt(at_minutes(evals, MARKS[1], done))}"
                         f" | {score:.2f} ({step:,}, {minutes:.0f}{stopped}) | "
                         f"{last_fifth(evals):.2f} | {off_text} |")
    for controller, label in (("straight_line", "straight line (floor)"),
                              ("grid_planner", "grid planner (ceiling)")):
        for seed, score in sorted(refs[controller].items()):
            lines.append(f"| {label} | – | no learning | – | {seed} | | | {score:.2f} | "
                         f"{score:.2f} | |")
    return lines


def candidate_colours(data):
    """A colour per candidate, the same in every panel: tab10's in the order they first come."""
    names = list(dict.fromkeys(candidate for runs, _ in data.values() for candidate, _ in runs))
    return dict(zip(names, plt.get_cmap("tab10").colors * 2))


# a task with more (candidate, gamma) pairs than this gets a panel per gamma: the continuing
# arm's 13 pairs on one panel were a tangle
MOST_PAIRS = 8


def panel_groups(data):
    """[(task, title, runs)]: a row's runs, a task's all of them, or one gamma's where a task has
    over MOST_PAIRS (candidate, gamma) pairs; a gamma with one or two pairs joins the row with
    the fewest."""
    groups = []
    for task, (runs, _) in data.items():
        title = TASKS[task][2]
        if len(runs) <= MOST_PAIRS:
            groups.append((task, title, runs))
            continue
        pairs = {}
        for _, gamma in runs:
            pairs[gamma] = pairs.get(gamma, 0) + 1
        rows = [[gamma] for gamma in sorted(pairs, key=float) if pairs[gamma] > 2]
        for gamma in sorted((g for g in pairs if pairs[g] <= 2), key=float):
            if rows:
                min(rows, key=lambda row: sum(pairs[g] for g in row)).append(gamma)
            else:
                rows.append([gamma])
        for row in rows:
            names = " and ".join(sorted(row, key=float))
            groups.append((task, f"{title}, γ = {names}",
                           {key: value for key, value in runs.items() if key[1] in row}))
    return groups


def figure(data, out):
    """Greedy score of every candidate and seed against env steps (left) and core-minutes of
    training (right), a row per task (per gamma where a task has many candidates:
    panel_groups), with the reference controllers' means; a legend per row beside it, off the
    curves. Colour: candidate, marker: gamma, line style: seed. Sized to read at page width."""
    groups = panel_groups(data)
    fig, axes = plt.subplots(len(groups), 2, figsize=(10.5, 2.9 * len(groups) + 0.8),
                             squeeze=False, layout="constrained")
    markers = (".", "x", "+", "^")
    colours = candidate_colours(data)
    for row, (task, title, runs) in enumerate(groups):
        measure, ylabel, _ = TASKS[task]
        refs = data[task][1]
        gammas = grid.GRIDS[task]["gammas"]
        for column, (x_index, xlabel) in enumerate(((0, "env steps"),
                                                    (1, "core-minutes of training"))):
            ax = axes[row][column]
            for (candidate, gamma), by_seed in runs.items():
                for seed, evals in sorted(by_seed.items()):
                    ax.plot([e[x_index] for e in evals], [e[2] for e in evals],
                            color=colours[candidate],
                            linestyle=("-", "--", ":")[(seed - 1) % 3],
                            marker=markers[gammas.index(gamma) % len(markers)],
                            label=f"{candidate} γ {gamma} s{seed}")
            for controller, style in (("straight_line", ":"), ("grid_planner", "--")):
                if refs[controller]:
                    ax.axhline(np.mean(list(refs[controller].values())), color="k",
                               linestyle=style, linewidth=1,
                               label=controller.replace("_", " ") + " (mean over seeds)")
            ax.set_title(title, fontsize=10.5)
            ax.set_xlabel(xlabel)
            if x_index == 0:  # 300000 beside 250000 ran together
                ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(step_label))
            ax.set_ylabel(ylabel)
            if measure == "paths":  # the learners' 0-2 paths and the planner's ~200 on one axis
                ax.set_yscale("symlog", linthresh=1)
            if not ax.get_legend_handles_labels()[0]:
                ax.text(0.5, 0.5, "no runs yet", ha="center", transform=ax.transAxes)
        side = axes[row][-1]
        if side.get_legend_handles_labels()[0]:  # the same lines in both panels: one legend
            side.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8.5,
                        frameon=False)
    fig.suptitle("Arm-learner search: greedy evaluations against env steps and training CPU, "
                 "goals anywhere\n(colour: candidate, marker: γ, line style: seed)",
                 fontsize=11)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data", help="the committed logs")
    parser.add_argument("--out", type=Path, default=HERE, help="where the table and figure go")
    options = parser.parse_args(argv)
    data = {}
    lines = ["# The arm-learner search on the earlier scale", "",
             "Made by `python figures/arm_search.py` from `figures/data/search_arm_*` and the "
             "planning pilots' fixed-γ runs at the search's γ (`figures/data/pilot_planning_*`, "
             "candidate `default`: sac_adg.py's defaults of the time, the search's best candidate). "
             "Scores are the mean over one evaluation's greedy episodes; the reference rows play "
             "the same episodes (figures/references.py). At 15 and 60 core-min: the last "
             "evaluation by then (– where the run stopped short of it; a run that finished its "
             "budget sooner gives its last); \"stopped\": the run was stopped before its "
             "budget. Took off: the first evaluation from which the run stays above the straight "
             "line on the same seed's episodes (it and every later stretch of evaluations "
             "average at least the straight line's score). CPU per step: training CPU per env "
             "step of whole runs against the episodic `base` run's, on the 2-core AMD EPYC the "
             "search ran on with other jobs beside it (a controlled measurement of `wsher`'s "
             "cost, 1.14×, is in docs/agents.md); the pilots and the episodic γ = 0.99 check ran "
             "on an Intel Xeon, about 2.4× "
             "faster per step (the same flags at γ = 0.75: 9.7 and 4.0 core-minutes for the "
             "first 50k steps). Flags are given as a shell takes them, the search grid's own "
             "training flags included.", "",
             "![The search's curves](fig_arm_search.png)", ""]
    base_runs = load(options.data / "search_arm_episodic", "goal_reached").get(
        (BASELINE, MAIN_GAMMA["search_arm_episodic"]), {})
    for task, (measure, _, _) in TASKS.items():
        runs = load(options.data / task, measure)
        runs.update(load_pilot(options.data / PILOTS[task], grid.GRIDS[task]["gammas"], measure))
        refs = floor_and_ceiling(options.data / task, measure)
        data[task] = (runs, refs)
        finished = finished_runs(options.data / task)
        finished |= {(DEFAULT, gamma, seed)
                     for _, gamma, seed in finished_runs(options.data / PILOTS[task])}
        lines += table(task, runs, refs, finished, base_runs) + [""]
    (options.out / "arm_search.md").write_text("\n".join(lines))
    figure(data, options.out / "fig_arm_search.png")
    print(f"arm search: {options.out / 'arm_search.md'}, {options.out / 'fig_arm_search.png'}")


if __name__ == "__main__":
    main()
