"""The learner search on the arm's default scale (beta = 0.8): its table, its goals and its curves.

    python figures/arm_search37.py [--data figures/data] [--out figures]

Reads the committed runs of `grid.py search37_arm_episodic` and `search37_arm_continuing`
(figures/data/search37_arm_*/, one folder per candidate, gamma and seed) and the reference
controllers' rows on the same evaluation episodes (figures/references.py). Writes
`arm_search37.md` and `fig_arm_search37.png`. A run's score at an evaluation is its greedy
success ratio (episodic) or paths per 5,000-step episode (continuing); its eval score is the mean
of its evaluations in the last 20% of its steps; core-minutes are evals.csv's train_cpu_s.

The goals, fixed before the search ran, checked per candidate:
* continuing: the best fixed gamma's eval score >= 25% of the planner's on the same episodes,
  and gamma = 0.75 at least 10x the straight line on both seeds;
* episodic: the best >= 0.85 success, and gamma = 0.5 above the straight line;
* every seed takes off (arm_search.took_off) in the first third of its budget;
(A `_nocut` candidate, whole training episodes on the continuing arm, shares the episodic runs of
the candidate without the suffix: the cut never acted on the episodic arm.)
* within 60 core-minutes of training per run, at most 1.5x the earlier learner's cost per env
  step (the earlier search's runs of its chosen learner, the defaults when this search began:
  wsher (episodic) and wsher_t200 (continuing) at gamma 0.98, on the same kind of machine).
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import arm_search  # noqa: E402  (this folder: loading runs, took_off, at_minutes)
import compact  # noqa: E402  (read_csv: a log's rows, gzipped or not)
import grid  # noqa: E402
from logs import reference_scores  # noqa: E402

HERE = Path(__file__).resolve().parent
TASKS = {"search37_arm_episodic": ("goal_reached", "success ratio (greedy)", "episodic arm"),
         "search37_arm_continuing": ("paths", "paths per episode (greedy)", "continuing arm")}
# the earlier learner on the earlier scale: its runs' CPU per env step is 1x
TODAY = {"search37_arm_episodic": ("search_arm_episodic", ("wsher", "0.98")),
         "search37_arm_continuing": ("search_arm_continuing", ("wsher_t200", "0.98"))}
MARKS = (15, 60)
PLANNER_SHARE = 0.25  # continuing: the best fixed gamma's share of the planner's paths
STRAIGHT_TIMES = 10.0  # continuing: gamma 0.75 against the straight line
EPISODIC_BEST = 0.85
MAX_MINUTES = 60.0
MAX_COST = 1.5
SEEDS = 2  # per candidate and setting


def band_share(score, floor, ceiling):
    """Where a score lies between the floor (0) and the ceiling (1)."""
    if floor is None or ceiling is None or ceiling <= floor:
        return None
    return (score - floor) / (ceiling - floor)


def today_cost(data, task):
    """Training CPU seconds per env step of the earlier learner's runs on the earlier scale."""
    folder, key = TODAY[task]
    runs = arm_search.load(data / folder, TASKS[task][0]).get(key, {})
    costs = [arm_search.cost_per_step(evals) for evals in runs.values()]
    if not costs:
        return None
    return float(np.mean(costs))


def run_rows(task, runs, refs, finished, base_cost):
    """The table's rows, and per (candidate, gamma, seed) the numbers the goals read."""
    budget = grid.GRIDS[task]["total_steps"]
    lines = [f"### {TASKS[task][2]} ({TASKS[task][1]})", "",
             "| candidate | γ | seed | at 15 core-min | at 60 core-min | last (steps, core-min) "
             "| eval score | share of the floor-to-ceiling band | took off (step, core-min) "
             "| CPU per step vs the earlier learner's |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    numbers = {}
    order = list(grid.GRIDS[task]["variants"])
    for key in sorted(runs, key=lambda k: (order.index(k[0]), k[1])):
        candidate, gamma = key
        for seed, evals in sorted(runs[key].items()):
            if not evals:  # started, not yet evaluated
                continue
            step, minutes, score = evals[-1]
            done = (candidate, gamma, seed) in finished
            floor = refs["straight_line"].get(seed)
            ceiling = refs["grid_planner"].get(seed)
            eval_score = arm_search.last_fifth(evals)
            share = band_share(eval_score, floor, ceiling)
            off = arm_search.took_off(evals, floor)
            off_text = "not yet"
            if floor is None:
                off_text = "– (no floor logged)"
            if off:
                off_text = f"{off[0]:,}, {off[1]:.0f}"
            cost = "–"
            if base_cost:
                cost = f"{arm_search.cost_per_step(evals) / base_cost:.2f}×"
            stopped = ""
            if not done:
                stopped = ", running"
            share_text = "–"
            if share is not None:
                share_text = f"{100 * share:.1f}%"
            lines.append(f"| {candidate} | {gamma} | {seed} | "
                         f"{arm_search.fmt(arm_search.at_minutes(evals, MARKS[0], done))} | "
                         f"{arm_search.fmt(arm_search.at_minutes(evals, MARKS[1], done))} | "
                         f"{score:.2f} ({step:,}{stopped}, {minutes:.0f}) | {eval_score:.2f} | "
                         f"{share_text} | {off_text} | {cost} |")
            relative_cost = None
            if base_cost:
                relative_cost = arm_search.cost_per_step(evals) / base_cost
            numbers[candidate, gamma, seed] = {
                "score": eval_score, "floor": floor, "ceiling": ceiling, "done": done,
                "took_off_early": bool(off) and off[0] <= budget / 3,
                "minutes": minutes, "cost": relative_cost}
    for controller, label in (("straight_line", "straight line (floor)"),
                              ("grid_planner", "grid planner (ceiling)")):
        for seed, score in sorted(refs[controller].items()):
            lines.append(f"| {label} | – | {seed} | | | | {score:.2f} | | | |")
    return lines, numbers


def verdict(ok):
    if ok is None:
        return "–"
    if ok:
        return "yes"
    return "no"


def goals(numbers):
    """{candidate: {goal: True / False / None (not all its runs there and finished yet)}}.
    Only finished runs count."""
    numbers = {task: {k: n for k, n in runs.items() if n["done"]}
               for task, runs in numbers.items()}
    episodic = numbers["search37_arm_episodic"]
    continuing = numbers["search37_arm_continuing"]
    candidates = list(dict.fromkeys([k[0] for k in (*episodic, *continuing)]))
    table = {}
    for candidate in candidates:
        # the training cut acts on the continuing arm only: a _nocut candidate's episodic runs
        # are those of the candidate without it
        episodic_name = candidate.replace("_nocut", "")
        names = {"search37_arm_continuing": candidate, "search37_arm_episodic": episodic_name}
        mine = {task: {k: v for k, v in numbers[task].items() if k[0] == names[task]}
                for task in numbers}
        row = {}
        cont = mine["search37_arm_continuing"]
        epi = mine["search37_arm_episodic"]
        by_gamma = {}
        for (_, gamma, _seed), n in cont.items():
            by_gamma.setdefault(gamma, []).append(n)
        # a setting counts once both seeds have finished
        by_gamma = {g: ns for g, ns in by_gamma.items() if len(ns) >= SEEDS}
        best = None
        if by_gamma:
            best = max(by_gamma.values(), key=lambda ns: np.mean([n["score"] for n in ns]))
        row["continuing: best fixed γ ≥ 25% of the planner"] = None
        if best and all(n["ceiling"] for n in best):
            row["continuing: best fixed γ ≥ 25% of the planner"] = (
                np.mean([n["score"] for n in best]) >= PLANNER_SHARE
                * np.mean([n["ceiling"] for n in best]))
        at_075 = by_gamma.get("0.75", [])
        row["continuing: γ = 0.75 ≥ 10× the straight line, both seeds"] = None
        # a floor of 0 paths would make any score 10x it: the floor must have completed some
        if len(at_075) >= SEEDS and all(n["floor"] for n in at_075):
            row["continuing: γ = 0.75 ≥ 10× the straight line, both seeds"] = all(
                n["score"] >= STRAIGHT_TIMES * n["floor"] for n in at_075)
        epi_by_gamma = {}
        for (_, gamma, _seed), n in epi.items():
            epi_by_gamma.setdefault(gamma, []).append(n)
        epi_by_gamma = {g: ns for g, ns in epi_by_gamma.items() if len(ns) >= SEEDS}
        row["episodic: best ≥ 0.85"] = None
        if epi_by_gamma:
            row["episodic: best ≥ 0.85"] = max(
                np.mean([n["score"] for n in ns]) for ns in epi_by_gamma.values()) >= EPISODIC_BEST
        at_05 = epi_by_gamma.get("0.5", [])
        row["episodic: γ = 0.5 above the straight line"] = None
        if at_05 and all(n["floor"] is not None for n in at_05):
            row["episodic: γ = 0.5 above the straight line"] = all(
                n["score"] > n["floor"] for n in at_05)
        every = [*cont.values(), *epi.values()]
        row["every seed took off in its first third"] = None
        row["≤ 60 core-min, ≤ 1.5× the earlier learner's cost per step"] = None
        if every:
            row["every seed took off in its first third"] = all(n["took_off_early"]
                                                                 for n in every)
            costs = [n["cost"] for n in every if n["cost"] is not None]
            row["≤ 60 core-min, ≤ 1.5× the earlier learner's cost per step"] = (
                all(n["minutes"] <= MAX_MINUTES for n in every)
                and bool(costs) and max(costs) <= MAX_COST)
        table[candidate] = row
    return table


def path_endings(folder):
    """What ends the continuing paths, per run: over training's last third (the sampled policy)
    and over the evaluations in the last 20% of steps (greedy), the paths completed, the share of
    attempted paths (completed, or cut by a collision) that a collision cut, and the steps per
    completed path. Reads episodes.csv[.gz] and evals.csv; the reference controllers' rows their
    evaluation episodes (references/, the same episodes as the runs' evaluations)."""
    lines = ["### What ends the continuing paths", "",
             "Per attempted path (a completed one, or the one a collision cut), the share a "
             "collision ended, and the steps per completed path: in training's last third (the "
             "policy as it trains, sampled actions) and in the evaluations of the eval score "
             "(greedy). A collision ends the episode, so the paths per evaluation episode are "
             "about 1 / the greedy collision share.", "",
             "| run | training: paths | training: collision per path | training: steps per path "
             "| greedy: episodes | greedy: ending in a collision | greedy: collision per path "
             "| greedy: steps per path |",
             "|---|---|---|---|---|---|---|---|"]
    runs = sorted(run for run in Path(folder).iterdir()
                  if "__s" in run.name and (run / "episodes.csv.gz").exists())
    for run in runs:
        episodes = compact.read_csv(run / "episodes.csv")
        last_step = max(int(row["global_step"]) for row in episodes)
        late = [row for row in episodes if int(row["global_step"]) > 2 * last_step / 3]
        train = path_counts(late)
        by_step = arm_search.read_evals(run)
        eval_steps = [step for step in by_step if step >= 0.8 * max(by_step)]
        greedy_rows = [row for step in eval_steps for row in by_step[step]]
        greedy = path_counts(greedy_rows)
        lines.append(f"| {run.name} | {train[0]} | {train[1]:.1%} | {train[2]:.1f} "
                     f"| {len(greedy_rows)} | {greedy[3]:.0%} | {greedy[1]:.1%} "
                     f"| {greedy[2]:.1f} |")
    for reference in sorted((Path(folder) / "references").glob("*.csv")):
        rows = compact.read_csv(reference)
        counts = path_counts(rows)
        name = reference.stem.replace("__s", ", seed ").replace("_", " ")
        lines.append(f"| {name} | | | | {len(rows)} | {counts[3]:.0%} | {counts[1]:.1%} "
                     f"| {counts[2]:.1f} |")
    return lines + [""]


def path_counts(rows):
    """(completed paths, collision share per attempted path, steps per completed path, share of
    the episodes ending in a collision) of episode rows (episodes.csv or evals.csv)."""
    paths = sum(int(row["paths"]) for row in rows)
    collisions = sum(int(row["collision"]) for row in rows)
    steps = sum(int(row["length"]) for row in rows)
    attempted = max(paths + collisions, 1)
    return paths, collisions / attempted, steps / max(paths, 1), collisions / max(len(rows), 1)


def figure(data, out):
    """Greedy score against core-minutes of training, a column per task, its legend below it
    (off the curves). Sized to read at page width."""
    fig, axes = plt.subplots(1, len(TASKS), figsize=(10.5, 6.2), squeeze=False,
                             layout="constrained")
    for column, (task, (measure, ylabel, title)) in enumerate(TASKS.items()):
        runs, refs = data[task]
        ax = axes[0][column]
        colours = dict(zip(runs, plt.get_cmap("tab10").colors * 2))
        for (candidate, gamma), by_seed in runs.items():
            for seed, evals in sorted(by_seed.items()):
                ax.plot([e[1] for e in evals], [e[2] for e in evals],
                        color=colours[candidate, gamma], linestyle=("-", "--", ":")[(seed - 1) % 3],
                        marker=".", label=f"{candidate} γ {gamma} s{seed}")
        for controller, style in (("straight_line", ":"), ("grid_planner", "--")):
            if refs[controller]:
                ax.axhline(np.mean(list(refs[controller].values())), color="k", linestyle=style,
                           linewidth=1, label=controller.replace("_", " ") + " (mean of seeds)")
        ax.set_title(title, fontsize=10.5)
        ax.set_xlabel("core-minutes of training")
        ax.set_ylabel(ylabel)
        if measure == "paths":
            ax.set_yscale("symlog", linthresh=1)
        if ax.get_legend_handles_labels()[0]:
            # below the panel: inside, a 6 pt legend sat on the continuing arm's curves
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8.5,
                      frameon=False)
        else:
            ax.text(0.5, 0.5, "no runs yet", ha="center", transform=ax.transAxes)
    fig.suptitle("Learner search on the default scale (β = 0.8): greedy evaluations against training CPU "
                 "(line style: seed)", fontsize=11)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data", help="the committed logs")
    parser.add_argument("--out", type=Path, default=HERE, help="where the table and figure go")
    options = parser.parse_args(argv)
    lines = ["# The learner search on the default scale", "",
             "Made by `python figures/arm_search37.py` from `figures/data/search37_arm_*` "
             "(the goals and the reading are in its docstring; the candidates' flags in "
             "`figures/grid.py`, ARM37_CANDIDATES). The reference rows play the same "
             "evaluation episodes (figures/references.py). \"running\": the run had not "
             "finished its budget when its logs were collected. At 15 or 60 core-min: the "
             "last evaluation by then (a run that finished its budget sooner: its last). "
             "CPU per step vs the earlier learner's: "
             "whole runs against the earlier search's runs of its chosen learner (wsher "
             "episodic, wsher_t200 continuing, γ = 0.98, the earlier scale), which ran "
             "under other loads and on another machine of the same kind (side by side, "
             "4,000-step processes, the new scale with the fix took 1.11× the CPU of that "
             "learner on the earlier scale: docs/agents.md).", "",
             "![The search's curves](fig_arm_search37.png)", ""]
    data = {}
    numbers = {}
    for task, (measure, _, _) in TASKS.items():
        runs = arm_search.load(options.data / task, measure)
        refs = reference_scores(options.data / task, measure)
        finished = arm_search.finished_runs(options.data / task)
        rows, numbers[task] = run_rows(task, runs, refs, finished,
                                       today_cost(options.data, task))
        data[task] = (runs, refs)
        lines += rows + [""]
    continuing = options.data / "search37_arm_continuing"
    if continuing.is_dir():
        lines += path_endings(continuing)
    table = goals(numbers)
    if table:
        names = list(next(iter(table.values())))
        lines += ["### The goals, per candidate (– where its runs are not all there)", "",
                  "| candidate | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for candidate, row in table.items():
            lines.append(f"| {candidate} | "
                         + " | ".join(verdict(row[name]) for name in names) + " |")
        lines.append("")
    (options.out / "arm_search37.md").write_text("\n".join(lines))
    figure(data, options.out / "fig_arm_search37.png")
    print(f"arm search 37: {options.out / 'arm_search37.md'}, "
          f"{options.out / 'fig_arm_search37.png'}")


if __name__ == "__main__":
    main()
