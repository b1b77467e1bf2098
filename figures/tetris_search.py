"""The search for a Tetris learner that leaves the 3-lines plateau: its table and its curves.

    python figures/tetris_search.py [--data figures/data/tetris_search] [--out figures]

Reads one compact run folder per candidate and seed (`<candidate>__s<seed>/` with args.json,
evals.csv and train.csv, made by `figures/compact.py`) and writes `tetris_search.md` (the table
docs/agents.md quotes) and `fig_tetris_search.png` (greedy lines per game against core-minutes for
every candidate; greedy and training lines against env steps for the chosen default).
Core-minutes are the process CPU time the run spent training (evaluations excluded), from
evals.csv's train_cpu_s.
`make_figures.py` calls `main` too, so one command rebuilds every figure.
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from compact import read_csv  # noqa: E402  (this folder)

HERE = Path(__file__).resolve().parent
BASELINE = "mlp"  # ppo_adg.py's defaults before this search: its cost per placement is 1x
DEFAULT = "columns"  # the candidate that became ppo_adg.py's default
# name: what differs from ppo_adg.py's defaults before the search (gamma = 0.9 unless named)
CANDIDATES = {
    "mlp": "MLP 128-128 (tanh), 16 envs x 128 steps, 4 minibatches, lr 1e-3 (the MLP learner of "
           "the earlier grids)",
    "columns": "ColumnNet 64-64 (Conv1d across columns, rotation x slot head), 64 envs x 128 "
               "steps, 16 minibatches, lr 1e-3 (ppo_adg.py's default)",
    "columns_lr3e-4": "as columns, lr 3e-4",
    "columns_g0.99": "as columns, gamma = 0.99 (the check at 0.99)",
    "default_adaptive": "as columns, gamma adaptive (the main job's settings and seed, run on to "
                        "2.4M)",
}
MARKS = (15, 60)  # core-minutes at which the table reads each run


def load(folder):
    """{candidate: {seed: {"args", "evals": [(step, cpu_min, mean greedy lines, games)],
    "train": rows}}}."""
    runs = {}
    for run in (sorted(p for p in Path(folder).iterdir() if p.is_dir())
                if Path(folder).is_dir() else []):
        if "__s" not in run.name or not all((run / n).exists()
                                            for n in ("args.json", "evals.csv", "train.csv")):
            print(f"tetris search: {run} is not a compact run folder (compact.py), skipped")
            continue
        candidate, seed = run.name.rsplit("__s", 1)
        by_step = {}
        for r in read_csv(run / "evals.csv"):
            by_step.setdefault(int(r["global_step"]), []).append(
                (float(r["train_cpu_s"]) / 60, int(r["lines"])))
        evals = [(step, max(c for c, _ in games), float(np.mean([n for _, n in games])),
                  len(games))
                 for step, games in sorted(by_step.items())]
        runs.setdefault(candidate, {})[int(seed)] = {
            "args": json.loads((run / "args.json").read_text()),
            "evals": evals, "train": read_csv(run / "train.csv")}
    return runs


def at_minutes(evals, minutes):
    """The last evaluation at most `minutes` core-minutes into the run: (lines, step), or None if
    the run stopped more than 10% short of it (a row of a run stopped early reads '-')."""
    before = [e for e in evals if e[1] <= minutes]
    if not before or evals[-1][1] < 0.9 * minutes:
        return None
    return before[-1][2], before[-1][0]


def training_lines(run, step, span=500_000):
    """Mean lines per training game (sampled actions) over the `span` placements up to `step`."""
    blocks = [r for r in run["train"]
              if step - span < float(r["global_step"]) <= step and r["lines_mean"]]
    games = sum(float(r["games"]) for r in blocks)
    return (sum(float(r["games"]) * float(r["lines_mean"]) for r in blocks) / games if games
            else float("nan"))


def cost_per_placement(run):
    """Training CPU seconds per env step over the whole run."""
    step, cpu_min = run["evals"][-1][0], run["evals"][-1][1]
    return 60 * cpu_min / step


def table(runs):
    base = (np.mean([cost_per_placement(r) for r in runs.get(BASELINE, {}).values()])
            if BASELINE in runs else None)
    lines = ["# The Tetris learner search (greedy lines per game)", "",
             "Every run: ppo_adg.py on Tetris-v0, one torch thread, Eq. 17 critics, Eq. 18 "
             "advantages (lambda = 1);",
             "greedy evaluation of 50 games every --eval-every placements (1M; 0.5M for "
             "default_adaptive, see each",
             "run's args.json) on boards seeded apart from training. Core-minutes: the",
             "run's own CPU time spent training. Cells: mean over seeds (each seed), at the last "
             "evaluation within",
             "that many core-minutes; '-' where the run stopped earlier. Cost: CPU seconds per "
             "placement against",
             f"the MLP learner's ({BASELINE}), from the same logs.", "",
             "Training: lines per game of the training games (sampled actions) over the 500k "
             "placements before",
             "the same evaluation.", "",
             "| candidate | seeds | cost per placement | "
             + " | ".join(f"greedy lines at {m} core-min" for m in MARKS)
             + " | training lines at 60 core-min | best greedy (core-min) |",
             "|---|---|---|" + "---|" * (len(MARKS) + 2)]
    for name in [c for c in CANDIDATES if c in runs] + sorted(set(runs) - set(CANDIDATES)):
        seeds = runs[name]
        cost = np.mean([cost_per_placement(r) for r in seeds.values()])
        cells = []
        for m in MARKS:
            got = [at_minutes(r["evals"], m) for r in seeds.values()]
            got = [g[0] for g in got if g]
            cells.append(f"{np.mean(got):.1f} ({', '.join(f'{g:.1f}' for g in got)})" if got
                         else "-")
        at_end = [(at_minutes(r["evals"], MARKS[-1]), r) for r in seeds.values()]
        trained = [training_lines(r, got[1]) for got, r in at_end if got]
        cells.append(f"{np.mean(trained):.1f} ({', '.join(f'{t:.1f}' for t in trained)})"
                     if trained else "-")
        best = max((e[2], e[1]) for r in seeds.values() for e in r["evals"])
        cost_cell = f"{cost / base:.2f}x" if base else "-"
        lines.append(f"| {name}: {CANDIDATES.get(name, '')} | {len(seeds)} | {cost_cell} | "
                     + " | ".join(cells)
                     + f" | {best[0]:.1f} ({best[1]:.0f}) |")
    return "\n".join(lines) + "\n"


def figure(runs, out):
    """Left: greedy lines against core-minutes, every candidate and seed. Right: the default's
    greedy and training lines against placements (its core-minutes grow in proportion to them, so
    a third panel against core-minutes would repeat this one)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 5.6), layout="constrained")
    colours = dict(zip(CANDIDATES, plt.cm.tab10.colors))
    for name, seeds in runs.items():
        for i, run in enumerate(seeds.values()):
            ev = np.array([(e[1], e[2]) for e in run["evals"]])
            a.plot(ev[:, 0], ev[:, 1], color=colours.get(name, "grey"), lw=1.2,
                   label=name if i == 0 else None)
    a.axhline(26, color="grey", ls=":", lw=1, label="goal: 26 (the paper's lowest average)")
    a.set(xlabel="core-minutes of training", ylabel="greedy lines per game (50 games)",
          title="Every candidate, every seed (γ = 0.9 unless named)")
    # below the panel: in its upper left corner it sat on the columns run's peak
    a.legend(fontsize=8.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
             frameon=False)
    if DEFAULT not in runs:
        b.text(0.5, 0.5, f"no run of {DEFAULT} yet", ha="center", transform=b.transAxes)
    for i, (seed, run) in enumerate(sorted(runs.get(DEFAULT, {}).items())):
        # placements, core-minutes, greedy lines
        ev = np.array([(e[0], e[1], e[2]) for e in run["evals"]])
        tr = np.array([(float(r["global_step"]), float(r["lines_mean"]))
                       for r in run["train"] if r["lines_mean"]])
        style = dict(ls="-" if i == 0 else "--")
        b.plot(ev[:, 0] / 1e6, ev[:, 2], color="tab:orange", marker=".",
               label=f"greedy, seed {seed}", **style)
        b.plot(tr[:, 0] / 1e6, tr[:, 1], color="tab:blue", lw=1,
               label=f"training, seed {seed}", **style)
    b.set(xlabel="placements (millions)", ylabel="lines per game",
          title=f"The default ({DEFAULT}) against placements")
    if DEFAULT in runs:
        b.legend(fontsize=8.5, loc="upper left")
    # a caption of the figure's width, in 8.5 pt: at 7 pt on a 12.5-inch figure it printed at 5
    fig.supxlabel("Training (sampled actions): mean over the games that ended in each block of "
                  "10 updates (compact.py's train.csv; 81,920 placements at 64 envs);\ngreedy: "
                  "mean of 50 games per evaluation. No other smoothing.", fontsize=8.5)
    fig.savefig(out / "fig_tetris_search.png", dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data" / "tetris_search")
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args(argv)
    runs = load(args.data)
    if not runs:
        print(f"tetris search: no runs under {args.data}, skipped")
        return
    (args.out / "tetris_search.md").write_text(table(runs))
    figure(runs, args.out)
    print(f"tetris search: {sum(len(s) for s in runs.values())} runs -> tetris_search.md, "
          "fig_tetris_search.png")


if __name__ == "__main__":
    main()
