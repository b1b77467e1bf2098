"""Make the paper's figures and tables from committed run logs (no training here).

    python figures/make_figures.py [--data DIR --out DIR] [--episode-axis] [--readme [PATH ...]]
                                   [--verbose]

Reads `DATA/<task>/<run>/{episodes,updates}.csv[.gz]` for the three tasks (folders `tetris`,
`arm_episodic`, `arm_continuing`; each run's setting and seed come from its `args.json`, so folder
names do not matter) and writes:

- fig02_toy_continuing.png, fig03_toy_uncertain.png: the paper's toy examples, exact formulas;
- fig08_tetris_lines.png, fig12_arm_success.png, fig14_continuing_paths.png: each task's measure
  against its steps (placements, env steps), a panel per setting: each seed faint, the mean over
  seeds with a 95% bootstrap band (resampling seeds, clipped at the measure's bounds), and a
  panel of each seed's training-table score beside each setting's mean and bootstrap CI;
- fig08/12/14_*_eval.png: the greedy evaluations, a panel per setting: mean over seeds, its 95%
  t band over the eval score's window clipped at the measure's bounds, and a panel of each
  seed's eval score beside each setting's mean and t CI (as the eval tables);
- fig09/13/15_*_gamma.png: gamma against training steps (log axis), every seed thin and the mean
  bold;
- fig_null_meeting.png: each task's meeting points against a coin-flip replay of Eq. 12;
- fig_move_order.png: Eq. 12's moves in the order they came (gamma2 down or gamma1 up), a strip
  per seed;
- tables.md: Tables 2-4, ours (mean ± 95% CI over seeds, per-seed values) beside the paper's, then
  the claims, the meeting points, what the grids cost and what made their runs (each run's
  made_by.json: code revisions, CPUs), the coin-flip table, the order of the moves, the meeting
  point against c, and SAC's delta;
- tetris_search.md, fig_tetris_search.png: the Tetris learner search (figures/tetris_search.py);
- pilot.md, fig_pilot.png: the pilot that chose the grids' budgets (figures/pilot.py);
- arm_search.md, fig_arm_search.png: the arm-learner search (figures/arm_search.py);
- hindsight_fix.md: the hindsight-copy fix alone (figures/hindsight_fix.py);
- arm_scale.md: the arm's default scale (beta, noise), from its measured rows (figures/arm_scale.py);
- arm_search37.md, fig_arm_search37.png: the learner search on that scale
  (figures/arm_search37.py).
A task with no runs is skipped with a note. DATA other than figures/data needs --out, so that the
committed figures keep the committed logs' results. The console gets a line per group of files
written; --verbose adds the final γ1 of each finished adaptive run (also in the tables).

A setting has one colour and line style in every figure (plots.py: GAMMA_COLORS, style).

This script puts together the modules beside it: logs.py reads the runs, stats.py holds the
intervals, run scores and the coin-flip null model, plots.py draws the figures, tables.py writes
the tables (and their copies in README.md and docs/), claims.py checks the paper's claims, toy.py
holds the toy examples and tasks.py the tasks' names, settings and the paper's numbers.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import pilot  # this folder, as the imports below: the pilot's table and figure
import tetris_search  # the Tetris learner search's table and figure
import arm_search  # the arm-learner search's table and figure
import arm_scale  # the arm's default scale (beta, noise)
import arm_search37  # the learner search on that scale
import hindsight_fix  # the hindsight-copy fix alone
from claims import claim_rows, claims_brief, claims_table
from logs import (COIN_FLIP_GROUPS, REFERENCES, adaptive_groups, drawn_runs, episode_ends,
                  final_gamma1, load_evals, load_task, non_training_share, read_references,
                  training_ends)
from plots import (coin_flip_figure, curve_figure, eval_figure, gamma_figure, meeting_figure,
                   move_order_figure)
from stats import (EVAL_LAST, TOOK_OFF, best_mean, coin_flip_groups, eval_scores,
                   eval_scores_by_seed, move_order_groups)
from tables import (COPY, LAST_FRACTION, coin_flip_table, cost_table, csweep_table, delta_table,
                    documents, episode_ends_table, eval_table, meeting_table, move_order_table,
                    provenance_table, sync_readme, take_off_table, training_table)
from tasks import TASKS, label, setting_order
from toy import crossover_gamma, toy_figures

HERE = Path(__file__).resolve().parent
COMMITTED_DATA, COMMITTED_OUT = HERE / "data", HERE  # the defaults of --data and --out
# The grids replaced by later ones, kept as their record: (folder under DATA and under OUT, the
# title of its tables.md, what code they ran)
EARLIER = [
    ("earlier", "Tables 2-4 of the earlier grids",
     "the grids of the code before the Tetris learner search (the tanh MLP learner) and before "
     "SAC's δ of issue 11, at 3M placements and 60k steps."),
    ("earlier/near_goals", "Tables 3-4 of the near-goal arm grids",
     "the arm grids of the SAC learner before the arm-learner search (no hindsight copies, the "
     "joints observation, whole 5,000-step continuing episodes), with goals at most 1.0 rad "
     "away (`max_goal_distance=1.0`), 90k (episodic) and 150k (continuing) steps, evaluations "
     "cut at 1,000 steps; issue 26 reran them with the planning learner and the paper's goals."),
    ("earlier/short_steps", "Tables 3-4 of the arm grids on the earlier scale",
     "the arm grids of the planning learner on the earlier scale (β 0.15 rad, noise std 0.03, "
     "the end pose checked only), with the paper's goals anywhere in reach, hindsight copies "
     "whose arrivals keep the goal the arm was sent to (`--her-arrival-goal sent`), continuing "
     "training episodes cut at 200 steps, α 0.005, 150k steps a run; the grids on the default "
     "scale replaced them."),
]


def grid_outputs(task, folder, out, episode_axis=False, td_adaptive=None):
    """One task's figures (measure, evals, gamma) from the runs under `folder` into `out`; returns
    its tables as text ('' if it has no runs), (eval scores, final gamma1) for the claims table
    (None if no run finished) and the paths of the figures it wrote. td_adaptive: the earlier
    Tetris grid's folder of Eq. 17 adaptive runs, drawn beside its T-step (mc) adaptive row."""
    runs, unfinished, critics = load_task(folder)
    if td_adaptive is not None:
        td = load_task(td_adaptive)
        if "adaptive" in td[0]:
            # runs, unfinished, critic targets
            for ours, theirs in zip((runs, unfinished, critics), td):
                if "adaptive" in ours:
                    ours["adaptive_mc"] = ours.pop("adaptive")
                ours["adaptive_td"] = theirs["adaptive"]
    if not runs:
        return "", None, []
    out.mkdir(parents=True, exist_ok=True)
    drawn, counts = drawn_runs(runs, unfinished)
    written = [curve_figure(task, drawn, out, counts=counts)]
    evals, finished = load_evals(folder, task), load_evals(folder, task, finished_only=True)
    # the one task whose runs take off at widely different steps: its figure and table mark when
    took_off = (TOOK_OFF * best_mean(eval_scores(finished))
                if task == "arm_continuing" and finished else None)
    first = next((r for r in sorted(folder.iterdir()) if (r / "evals.csv").exists()), None)
    run_args = json.loads((first / "args.json").read_text()) if first else {}
    episodes, cap = run_args.get("eval_episodes"), run_args.get("eval_max_steps")
    training_cut = run_args.get("max_episode_steps")  # None: the env's own time limit
    references = read_references(folder, task)  # the arm's floor and ceiling (references.py)
    if evals:
        running = {setting: set(by_seed) - set(finished.get(setting, {}))
                   for setting, by_seed in evals.items()}
        drawn_evals, eval_counts = drawn_runs(evals, running)
        written.append(eval_figure(task, drawn_evals, out, counts=eval_counts, cap=cap,
                                   took_off=took_off, references=references))
    if episode_axis:
        written.append(curve_figure(task, drawn, out, episode_axis=True, counts=counts))
    written.append(gamma_figure(task, drawn, out))
    finals = final_gamma1(runs)
    shares = [x for x in (non_training_share(run) for run in sorted(folder.iterdir())
                          if folder.is_dir()) if x is not None]
    left_out = sum(map(len, evals.values())) - sum(map(len, finished.values()))
    text = training_table(task, drawn, finals, counts, critics)
    if finished:
        text += "\n" + eval_table(task, finished, shares, left_out, episodes, cap, references,
                                 training_cut=training_cut)
        if took_off is not None:
            straight_line = references.get(REFERENCES["straight_line"]) if references else None
            floor = np.mean(list(straight_line.values())) if straight_line else None
            text += "\n" + take_off_table(finished, took_off, floor)
            text += "\n" + episode_ends_table(episode_ends(folder, EVAL_LAST), cap,
                                               training_ends(runs, unfinished, LAST_FRACTION))
    # the claims compare finished runs only
    finished_finals = {k: {seed: g for seed, g in by_seed.items() if seed in finished.get(k, {})}
                       for k, by_seed in finals.items()}
    return text, (eval_scores_by_seed(finished), finished_finals) if finished else None, written


def final_gamma_lines(grid, finals):
    """'  <grid>, <setting>: s1 0.9271, s2 0.8947, ...' for each adaptive setting of `finals`
    ({setting: {seed: final γ1}}), the --verbose detail."""
    lines = []
    for setting in sorted(finals, key=setting_order):
        if setting.startswith("adaptive") and finals[setting]:
            seeds = ", ".join(f"s{seed} {gamma:.4f}" for seed, gamma in finals[setting].items())
            lines.append(f"  {grid}, {label(setting)}: {seeds}")
    return lines


def refuse(message):
    """Stop before anything is written: one line on stderr, exit status 2."""
    print(f"make_figures.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def shown(paths, root):
    """'a.png, b.png': the paths written, relative to `root`."""
    return ", ".join(str(path.relative_to(root)) for path in paths)


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Make the paper's figures and tables from committed run logs.")
    parser.add_argument("--data", type=Path,
                        help="folder with one sub-folder per task (default: figures/data; any "
                             "other folder needs --out)")
    parser.add_argument("--out", type=Path,
                        help="where the PNGs and tables.md go (default: figures/)")
    parser.add_argument("--episode-axis", action="store_true",
                        help="also draw Figures 8, 12, 14 against training episodes, as the paper "
                             "(*_episodes.png)")
    parser.add_argument("--verbose", action="store_true",
                        help="also print the final γ1 of each finished adaptive run of the grids")
    parser.add_argument("--readme", type=Path, nargs="*", default=None, metavar="PATH",
                        help="then refresh the marked copies of tables.md and pilot.md sections "
                             "in these files (default: the repository's README.md and docs/*.md)")
    args = parser.parse_args(argv)
    data = COMMITTED_DATA if args.data is None else args.data
    out = COMMITTED_OUT if args.out is None else args.out
    if not data.is_dir():
        refuse(f"--data {data}: no such folder")
    if args.out is None and data.resolve() != COMMITTED_DATA.resolve():
        refuse(f"--data {data} needs --out, so the committed figures are not overwritten with "
               "its results")
    if args.readme is not None and out.resolve() != COMMITTED_OUT.resolve():
        refuse("--readme copies the tables from figures/ itself, so it goes with the default "
               "--out")
    out.mkdir(parents=True, exist_ok=True)
    print(f"make_figures.py: from {data} into {out}")
    written = toy_figures(out)
    print(f"toy examples: {shown(written, out)} (crossover γ = {crossover_gamma():.6f}, "
          f"closed form {(5 ** 0.5 - 1) / 2:.6f})")
    tables = ["# Tables 2-4: ours beside the paper's\n\nMade by `python figures/make_figures.py` "
              "from the logs under `figures/data/`.\n"]
    results = {}
    details = []
    for task in TASKS:
        text, results[task], written = grid_outputs(task, data / task, out, args.episode_axis)
        tables += [text] if text else []
        print(f"{task}: {shown(written, out)}" if written
              else f"{task}: no runs under {data / task}, skipped")
        if results[task]:
            details += final_gamma_lines(task, results[task][1])
    checked = {task: found for task, found in results.items() if found}
    # the arm's floor, the straight line on each seed's evaluation episodes: no verdicts where
    # no setting rises above it
    floors = {}
    for task in checked:
        floor = read_references(data / task, task).get(REFERENCES["straight_line"])
        if floor:
            floors[task] = floor
    rows, skipped = claim_rows(checked, floors)  # the bootstraps behind both tables, once
    tables += [claims_table(rows, skipped), claims_brief(rows), meeting_table(results),
               cost_table(data), provenance_table(data)]
    written = meeting_figure(results, out)
    if written:
        print(f"eval score against the meeting point: {shown([written], out)}")
    for folder, title, what in EARLIER:
        earlier, earlier_tasks, earlier_figures = [], [], 0
        for task in TASKS:
            td_adaptive = None
            if task == "tetris" and folder == "earlier":
                td_adaptive = data / "tetris_adaptive"
            text, _, written = grid_outputs(task, data / folder / task, out / folder,
                                            args.episode_axis, td_adaptive)
            earlier.append(text)
            earlier_tasks += [task] if written else []
            earlier_figures += len(written)
        if any(earlier):
            (out / folder / "tables.md").write_text("\n".join(
                [f"# {title}", "", "Made by `python figures/make_figures.py` from "
                 f"`figures/data/{folder}/`: {what}", "", *earlier]))
            print(f"{folder} grids ({', '.join(earlier_tasks)}): {earlier_figures} figures and "
                  f"tables.md under {folder}/")
    groups = adaptive_groups(data)
    flips, orders = coin_flip_groups(groups), move_order_groups(groups)
    if flips:  # one panel per task: its grid where it has one, else its earlier runs
        written = [coin_flip_figure(flips, out), move_order_figure(orders, out)]
        print(f"coin-flip test, {len(flips)} groups of adaptive runs: "
              f"{shown([path for path in written if path], out)}")
    grids = {title for title, _, folder in COIN_FLIP_GROUPS if folder in TASKS}
    # tables.md: the grids first
    for which, ours in ((" (the grids)", True), (" (earlier runs)", False)):
        these_flips = [g for g in flips if (g[0] in grids) == ours]
        these_orders = [g for g in orders if (g[0] in grids) == ours]
        tables += [coin_flip_table(these_flips, which)] if these_flips else []
        tables += [move_order_table(these_orders, which)] if these_orders else []
    tables += [csweep_table(data), delta_table(data / "sac_delta")]
    text = "\n".join(t for t in tables if t)
    (out / "tables.md").write_text(text)
    sections = sum(line.startswith("### ") for line in text.splitlines())
    print(f"tables.md: {sections} sections")
    tetris_search.main(["--data", str(data / "tetris_search"), "--out", str(out)])
    pilot.main(["--data", str(data), "--out", str(out)])
    arm_search.main(["--data", str(data), "--out", str(out)])
    # the scale's and the learner search's tables, where their logs are
    if (data / "hindsight_fix").is_dir() and (data / "search_arm_continuing").is_dir():
        hindsight_fix.main(["--data", str(data), "--out", str(out)])
    scale_rows = sorted(str(p) for p in (data / "arm_scale").glob("*.json"))
    if scale_rows:
        arm_scale.main(["--from-json", *scale_rows, "--out", str(out / "arm_scale")])
    if any((data / task).is_dir() for task in arm_search37.TASKS):
        arm_search37.main(["--data", str(data), "--out", str(out)])
    if args.verbose and details:
        print("final γ1 of each finished adaptive run of the grids (the earlier grids': "
              "earlier/tables.md):")
        for line in details:
            print(line)
    if args.readme is not None:
        for path in args.readme or documents(HERE.parent):
            try:
                text = path.read_text()
                synced = sync_readme(text, HERE.parent)
                if synced != text:
                    path.write_text(synced)
            except (OSError, ValueError) as error:
                raise SystemExit(f"make_figures.py: --readme: {path}: {error}")
            if COPY.search(text):
                print(f"{path}: refreshed its {len(COPY.findall(text))} copies of tables.md "
                      "and pilot.md sections")


if __name__ == "__main__":
    main()
