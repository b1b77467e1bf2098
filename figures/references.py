"""The arm's reference controllers on the agents' own evaluation episodes, logged for the tables.

    python figures/references.py arm_episodic arm_continuing          # the committed arm grids
    python figures/references.py search_arm_episodic --data figures/data

For every seed of a task's committed runs (figures/data/<task>/<run>/args.json), both controllers
of arm_reference.py (the straight line, the floor; the grid planner, the ceiling) play exactly
that seed's evaluation episodes: the same env arguments, seeds, episode count and step cap as the
runs' evals.csv (all settings of a seed share them). Their rows, as sac_adg.evaluate writes them,
go to figures/data/<task>/references/<controller>__s<seed>.csv, which logs.reference_scores
reads for make_figures.py and arm_search.py; nothing here trains. A seed whose file exists is
skipped (--force redoes it).
"""
import argparse
import csv
import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import arm_reference  # noqa: E402
import run_folder  # noqa: E402
import sac_adg  # noqa: E402

HERE = Path(__file__).resolve().parent
COLUMNS = ["episode", "episode_return", "goal_reached", "collision", "paths", "length", "capped"]


def run_args(saved):
    """sac_adg.Args of a run's args.json, as today's flags would state it
    (run_folder.sac_args_as_today)."""
    names = {field.name for field in dataclasses.fields(sac_adg.Args)}
    values = {k: v for k, v in run_folder.sac_args_as_today(saved).items() if k in names}
    return sac_adg.Args(**values)


def seeds_of(folder):
    """{seed: args of its first run} over the run folders of a task."""
    by_seed = {}
    for run in sorted(Path(folder).iterdir()):
        if not (run / "args.json").exists():
            continue
        saved = json.loads((run / "args.json").read_text())
        by_seed.setdefault(saved["seed"], run_args(saved))
    return by_seed


def write_rows(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([row[column] for column in COLUMNS])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("tasks", nargs="+", help="task folders under --data, e.g. arm_episodic")
    parser.add_argument("--data", type=Path, default=HERE / "data", help="the committed logs")
    parser.add_argument("--force", action="store_true", help="redo seeds already logged")
    options = parser.parse_args(argv)
    for task in options.tasks:
        folder = options.data / task
        if not folder.is_dir():
            parser.exit(2, f"references.py: error: no task folder {folder}\n")
        for seed, args in sorted(seeds_of(folder).items()):
            for controller in arm_reference.CONTROLLERS:
                path = folder / "references" / f"{controller}__s{seed}.csv"
                if path.exists() and not options.force:
                    continue
                rows = arm_reference.evaluate_reference(controller, args)
                write_rows(path, rows)
                summary = arm_reference.summarize(rows)
                print(f"{task} seed {seed} {controller}: success {summary['success']:.2f}, "
                      f"paths {summary['paths']:.2f} per episode ({len(rows)} episodes)")


if __name__ == "__main__":
    main()
