"""The search for an arm learner that plans around obstacles (issue 25): its table and curves.

    python figures/arm_search.py [--data figures/data] [--out figures]

Reads the committed runs of the two search grids (figures/data/search_arm_episodic/ and
search_arm_continuing/, made by `grid.py search_arm_episodic` and collected), one folder per
candidate and seed, and the reference controllers' rows on the same evaluation episodes
(figures/references.py). Writes `arm_search.md` (the table) and `fig_arm_search.png` (greedy
score against env steps and against core-minutes of training for every candidate and seed, with
the straight-line floor and the planner's ceiling). The score of an evaluation is the success
ratio (episodic) or the paths per episode (continuing) of its greedy episodes; core-minutes are
evals.csv's train_cpu_s.
"""
import argparse
import csv
import json
import shlex
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import grid  # noqa: E402  (this folder: the candidates' flags)
from logs import reference_scores  # noqa: E402  (this folder: the reference controllers' logs)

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
    (the continuing search's --max-episode-steps 5000) where the candidate does not set them."""
    if candidate == DEFAULT:
        return "nothing: today's defaults (the planning pilot's run)"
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


def figure(data, out):
    """Greedy score of every candidate and seed against env steps (top) and core-minutes of
    training (bottom), a column per task, with the reference controllers' means."""
    fig, axes = plt.subplots(2, len(TASKS), figsize=(12, 7.5), squeeze=False)
    markers = (".", "x", "+", "^")
    for column, (task, (measure, ylabel, title)) in enumerate(TASKS.items()):
        runs, refs = data[task]
        for row, (x_index, xlabel) in enumerate(((0, "env steps"),
                                                 (1, "core-minutes of training"))):
            ax = axes[row][column]
            # a colour per (candidate, gamma), a marker per gamma, a line style per seed
            colours = dict(zip(runs, plt.get_cmap("tab10").colors * 2))
            gammas = grid.GRIDS[task]["gammas"]
            for (candidate, gamma), by_seed in runs.items():
                for seed, evals in sorted(by_seed.items()):
                    ax.plot([e[x_index] for e in evals], [e[2] for e in evals],
                            color=colours[candidate, gamma],
                            linestyle=("-", "--", ":")[(seed - 1) % 3],
                            marker=markers[gammas.index(gamma) % len(markers)],
                            label=f"{candidate} γ {gamma} s{seed}")
            for controller, style in (("straight_line", ":"), ("grid_planner", "--")):
                if refs[controller]:
                    ax.axhline(np.mean(list(refs[controller].values())), color="k",
                               linestyle=style, linewidth=1,
                               label=controller.replace("_", " ") + " (mean over seeds)")
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if measure == "paths":  # the learners' 0-2 paths and the planner's ~200 on one axis
                ax.set_yscale("symlog", linthresh=1)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, "no runs yet", ha="center", transform=ax.transAxes)
    fig.suptitle("Arm-learner search: greedy evaluations against env steps and training CPU, "
                 "goals anywhere (line style: seed)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data", help="the committed logs")
    parser.add_argument("--out", type=Path, default=HERE, help="where the table and figure go")
    options = parser.parse_args(argv)
    data = {}
    lines = ["# The arm-learner search (issue 25)", "",
             "Made by `python figures/arm_search.py` from `figures/data/search_arm_*` and the "
             "planning pilots' fixed-γ runs at the search's γ (`figures/data/pilot_planning_*`, "
             "candidate `default`: today's defaults, which are the search's best candidate). "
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
