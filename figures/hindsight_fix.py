"""The hindsight-copy fix alone (issue 37, item 1): the continuing arm before and after it.

    python figures/hindsight_fix.py [--data figures/data] [--out figures]   # hindsight_fix.md

Before: the arm-learner search's runs `wsher_t200` (gamma 0.98, seeds 1 and 2, the earlier scale,
copies whose arrivals are followed by the goal the arm was sent to), committed in
figures/data/search_arm_continuing/. After: the same command on the code with the fix
(commit bd18a90: arrivals followed by a goal drawn as the env draws one, no colliding goals),
committed in figures/data/hindsight_fix/. Both ran on the same 2-core AMD EPYC kind of machine.
The score at a budget B is the mean of the evaluations (10 greedy episodes of 5,000 steps each)
in the last 20% of B. The critic against the return is read from the probes of the run folders'
checkpoints (figures/arm_probe.py): figures/arm_probe_continuing.md before, and
figures/hindsight_fix_probe.md after.
"""
import argparse
import csv
import re
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BEFORE = "search_arm_continuing"  # task folders under --data
AFTER = "hindsight_fix"
BUDGET = 150_000
SEEDS = (1, 2)


def evaluations(run):
    """{step: mean paths per episode} of a run's evals.csv."""
    by_step = {}
    with open(run / "evals.csv", newline="") as f:
        for row in csv.DictReader(f):
            by_step.setdefault(int(row["global_step"]), []).append(float(row["paths"]))
    return {step: float(np.mean(paths)) for step, paths in sorted(by_step.items())}


def score(evals, budget):
    """Mean of the evaluations in the last 20% of the budget."""
    last = [paths for step, paths in evals.items() if 0.8 * budget < step <= budget]
    return float(np.mean(last))


def probe_rows(path):
    """{run name: (trained steps, mean V, mean discounted return)} of a probe's first table."""
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 10 and re.fullmatch(r"[\d,]+", cells[1]):
            rows[cells[0]] = (int(cells[1].replace(",", "")), float(cells[4]), float(cells[5]))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data", help="the committed logs")
    parser.add_argument("--out", type=Path, default=HERE, help="where hindsight_fix.md goes")
    options = parser.parse_args(argv)
    before_probe = probe_rows(HERE / "arm_probe_continuing.md")
    after_probe = probe_rows(HERE / "hindsight_fix_probe.md")
    lines = ["# The hindsight-copy fix alone", "",
             "Made by `python figures/hindsight_fix.py` (the sources are in its docstring). "
             "Continuing arm, gamma = 0.98, the earlier scale (beta 0.15), the learner of "
             "the time (hindsight copies, workspace observation, 200-step training episodes); "
             "the only change is the copies. Score: paths per 5,000-step greedy episode, mean "
             f"of the evaluations in the last 20% of {BUDGET:,} steps. V against the "
             "discounted return: the probe's mean V_psi1 over 20,000 steps of the sampled "
             "policy against the discounted return it collected there.", "",
             "| seed | copies | evaluations (paths per episode at 25k, 50k, ...) | score at 150k "
             "| probe at (steps) | mean V | mean discounted return | V − return |",
             "|---|---|---|---|---|---|---|---|"]
    for seed in SEEDS:
        before_name = f"PlanarArmContinuing-v0__fixed0.98__wsher_t200__s{seed}"
        after_folder = options.data / AFTER / f"PlanarArmContinuing-v0__fixed0.98__fix__s{seed}"
        before_folder = options.data / BEFORE / before_name
        runs = {"before (sent goal)": (before_folder, before_probe, before_name),
                "after (drawn goal)": (after_folder, after_probe, f"after__s{seed}")}
        for kind, (run, probe, name) in runs.items():
            evals = evaluations(run)
            curve = ", ".join(f"{paths:.1f}" for step, paths in evals.items() if step <= BUDGET)
            steps, value, ret = probe[name]
            lines.append(f"| {seed} | {kind} | {curve} | {score(evals, BUDGET):.2f} | "
                         f"{steps:,} | {value:.2f} | {ret:.2f} | {value - ret:+.2f} |")
    lines.append("")
    (options.out / "hindsight_fix.md").write_text("\n".join(lines) + "\n")
    print(f"hindsight fix: {options.out / 'hindsight_fix.md'}")


if __name__ == "__main__":
    main()
