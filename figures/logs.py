"""Reading the committed run logs: a run's CSVs and args.json, a task's runs by setting and seed,
their evaluations and CPU times, and the adaptive runs the coin-flip test replays.

A run folder holds args.json, updates.csv[.gz], episodes.csv[.gz] (or a compact run's train.csv,
figures/compact.py), evals.csv, final.json once finished, process_cpu.csv where grid.py ran it, and
made_by.json (the code revision, CPU and versions of each process) where run_folder.py wrote one.
"""

import csv
import gzip
import json
from pathlib import Path

import numpy as np

import grid  # this folder: which arguments make two runs different runs
from tasks import label, seed_count  # this folder


def read_csv(path):
    """Columns of a CSV (or .csv.gz) as float arrays; empty cells are NaN, True/False (evals.csv's
    capped) 1/0."""
    with (gzip.open(path, "rt") if path.suffix == ".gz" else open(path)) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    value = {"": np.nan, None: np.nan, "True": 1.0, "False": 0.0}
    return {k: np.array([value[r[k]] if r[k] in value else float(r[k]) for r in rows])
            for k in rows[0]}


def read_training(run):
    """A run's training episodes as columns plus `weight`: from episodes.csv[.gz], one row per
    episode (weight 1); from a compact run's train.csv (figures/compact.py), one row per block of
    10 updates that ended a game, each measure the block's mean (`<m>_max` its max), weight its
    games. None if the run has neither."""
    for name in ("episodes.csv", "episodes.csv.gz"):
        if (run / name).exists():
            episodes = read_csv(run / name)
            return (dict(episodes, weight=np.ones(len(episodes["global_step"])))
                    if episodes else None)
    if not (run / "train.csv").exists():
        return None
    blocks = read_csv(run / "train.csv")
    played = blocks["games"] > 0
    columns = dict(global_step=blocks["global_step"][played], weight=blocks["games"][played])
    for key in blocks:
        # an episode measure (adv1_mean is not)
        if key.endswith("_mean") and key[:-5] + "_max" in blocks:
            columns[key[:-5]] = blocks[key][played]
            columns[key[:-5] + "_max"] = blocks[key[:-5] + "_max"][played]
    return columns


def load_task(folder):
    """({setting: {seed: (episodes, updates)}}, {setting: seeds without final.json}, {setting:
    critic targets of its ppo_adg.py runs, from args.json: none there before issue 11, i.e. 'mc'})
    for every run folder under `folder`; episodes as read_training gives them."""
    runs, unfinished, critics, made_with = {}, {}, {}, {}
    for run in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        updates = next((run / n for n in ("updates.csv", "updates.csv.gz") if (run / n).exists()),
                       None)
        if (run / "args.json").exists() and updates:
            run_args = json.loads((run / "args.json").read_text())
            setting, seed = run_setting(run_args)
            check_same_runs(folder.name, setting, made_with.setdefault(setting, run_args),
                            run_args)
            if "num_minibatches" in run_args:  # a ppo_adg.py run
                critics.setdefault(setting, set()).add(run_args.get("critic_target", "mc"))
            episodes, updates = read_training(run), read_csv(updates)
            if episodes and updates:
                runs.setdefault(setting, {})[seed] = (episodes, updates)
                unfinished.setdefault(setting, set())
                if not (run / "final.json").exists():
                    unfinished[setting].add(seed)
    return runs, unfinished, critics


# what seeds of one setting may differ in
SEED_ONLY = ["seed"] + [k for k in grid.FREE if k != "total_steps"]


def check_same_runs(task, setting, first, other):
    """Stop with one line if two seeds of one setting ran with other arguments (a budget, a flag) or
    another version of the agent (other argument names): their curves would not be one setting's."""
    changed = grid.differences(first, other, free=SEED_ONLY)
    if changed == ["version"]:
        raise SystemExit(f"make_figures.py: error: {task}, {label(setting)}: seeds "
                         f"{first['seed']} and {other['seed']} ran with different versions of the "
                         "agent; rerun or move one away")
    if changed:
        raise SystemExit(f"make_figures.py: error: {task}, {label(setting)}: seeds "
                         f"{first['seed']} and {other['seed']} ran with different "
                         f"{', '.join(changed)}; rerun or move one away")


def run_setting(args):
    """(setting, seed) of a run from its args.json: setting 'adaptive', 'increasing' or
    'fixed<gamma>'."""
    gamma = args["gamma"]
    return ((gamma if gamma in ("adaptive", "increasing") else f"fixed{float(gamma)!r}"),
            int(args["seed"]))


EVAL_MEASURE = {"tetris": "lines", "arm_episodic": "goal_reached", "arm_continuing": "paths"}


def run_evals(run, task):
    """(global steps, mean of the task's measure over each evaluation's episodes) from a run's
    evals.csv (the agents' greedy evaluations), or None if it has none."""
    rows = read_csv(run / "evals.csv") if (run / "evals.csv").exists() else {}
    if not rows:
        return None
    steps = np.unique(rows["global_step"])
    return steps, np.array([rows[EVAL_MEASURE[task]][rows["global_step"] == s].mean()
                            for s in steps])


def load_evals(folder, task, finished_only=False):
    """{setting: {seed: (global steps, eval means)}} from every run under `folder` with an evals.csv
    (finished_only: with a final.json too)."""
    evals = {}
    for run in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        usable = ((run / "args.json").exists() and (run / "final.json").exists()
                  or not finished_only)
        found = run_evals(run, task) if usable and (run / "args.json").exists() else None
        if found:
            setting, seed = run_setting(json.loads((run / "args.json").read_text()))
            evals.setdefault(setting, {})[seed] = found
    return evals


REFERENCES = {"straight_line": "straight line (floor, no learning)",
              "grid_planner": "grid planner (ceiling, no learning)"}


def reference_scores(folder, measure):
    """{controller: {seed: score}} of the arm's reference controllers, the score the mean of
    `measure` over the seed's evaluation episodes (figures/references.py writes them under
    <task folder>/references/); a controller with no file maps to {}."""
    scores = {}
    for controller in REFERENCES:
        scores[controller] = {}
        for path in sorted(Path(folder, "references").glob(f"{controller}__s*.csv")):
            seed = int(path.stem.rsplit("__s", 1)[1])
            scores[controller][seed] = float(read_csv(path)[measure].mean())
    return scores


def read_references(folder, task):
    """{label: {seed: score}} of the reference controllers that have logs, for the eval tables."""
    found = {}
    for controller, by_seed in reference_scores(folder, EVAL_MEASURE[task]).items():
        if by_seed:
            found[REFERENCES[controller]] = by_seed
    return found


def episode_ends(folder, last_share):
    """How the evaluation episodes end: {setting: [episodes, collided, ran to the step cap, env
    steps, paths]} summed over every finished run's evaluation episodes in its last `last_share`
    of env steps (the eval score's window), then the same over each reference controller's
    episodes (figures/references.py), keyed by its label."""
    ends = {}
    for run in sorted(p for p in folder.iterdir() if p.is_dir()):
        if not ((run / "final.json").exists() and (run / "evals.csv").exists()):
            continue
        log = read_csv(run / "evals.csv")
        if not all(column in log for column in ("collision", "capped", "length", "paths")):
            continue  # no per-episode columns to count
        inside = log["global_step"] > (1 - last_share) * log["global_step"][-1]
        setting = run_setting(json.loads((run / "args.json").read_text()))[0]
        total = ends.setdefault(setting, [0, 0, 0, 0, 0])
        for i, column in enumerate(("collision", "capped", "length", "paths"), 1):
            total[i] += int(log[column][inside].sum())
        total[0] += int(inside.sum())
    for controller, name in REFERENCES.items():
        for path in sorted(Path(folder, "references").glob(f"{controller}__s*.csv")):
            log = read_csv(path)
            if not log:
                continue
            total = ends.setdefault(name, [0, 0, 0, 0, 0])
            total[0] += len(log["episode"])
            for i, column in enumerate(("collision", "capped", "length", "paths"), 1):
                total[i] += int(log[column].sum())
    return ends


def training_ends(runs, unfinished, last_share):
    """How the training episodes end, beside the evaluation's: {setting: [episodes, collided, env
    steps, paths]} summed over each finished run's last `last_share` of training episodes
    (sampled actions), for the runs that log collisions. runs, unfinished: as load_task gives
    them, so the episode logs it read are not read again."""
    ends = {}
    for setting, by_seed in runs.items():
        for seed, (training, _) in sorted(by_seed.items()):
            if seed in unfinished.get(setting, set()):
                continue
            if not all(column in training for column in ("collision", "length", "paths")):
                continue
            count = len(training["length"])
            last = slice(int((1 - last_share) * count), count)
            total = ends.setdefault(setting, [0, 0, 0, 0])
            total[0] += count - last.start
            total[1] += int(training["collision"][last].sum())
            total[2] += int(training["length"][last].sum())
            total[3] += int(training["paths"][last].sum())
    return ends


def made_by(run):
    """A run's made_by.json (run_folder.py: {"resumed": ..., "sessions": [a dict per process with
    its commit, tree_changed, cpu, ...]}), or None for a run made before it existed."""
    path = run / "made_by.json"
    if not path.exists():
        return None
    return json.loads(path.read_text())


def was_resumed(run):
    """Whether a later process continued the run from a checkpoint: its made_by.json says so, or
    for a run without one (args.json's `resume` was false for some that were), a process of
    grid.py's process_cpu.csv started after step 0. False for a run with neither."""
    record = made_by(run)
    if record is not None:
        return bool(record["resumed"])
    if not (run / "process_cpu.csv").exists():
        return False
    processes = read_csv(run / "process_cpu.csv")
    return "start_step" in processes and bool((processes["start_step"] > 0).any())


def timed_processes(run):
    """The run's process_cpu.csv columns (grid.py: a row per process), or None unless grid.py timed
    every process of the run: its first row starts at step 0, and no process that ran over a
    minute logged no CPU (grid.py, before it stopped its runs with os.kill, could reap a process
    that had just ended untimed and log it at 0 s: Tetris adaptive seed 9)."""
    if not (run / "process_cpu.csv").exists():
        return None
    processes = read_csv(run / "process_cpu.csv")
    if "start_step" not in processes or processes["start_step"][0] != 0:
        return None
    lost = (processes["cpu_s"] <= 0) & (processes["wall_s"] > 60)
    if lost.any():
        return None
    return processes


def non_training_share(run):
    """The share of a finished run's process CPU that was not training: 1 - its last train_cpu_s
    (evals.csv) / the CPU of its processes (timed_processes). Evaluations, start-up, and steps
    redone after a resume from a checkpoint. None without final.json, evaluations or every process
    timed."""
    if not all((run / n).exists() for n in ("final.json", "evals.csv")):
        return None
    evals, processes = read_csv(run / "evals.csv"), timed_processes(run)
    if not evals or processes is None:
        return None
    share = 1 - evals["train_cpu_s"][-1] / processes["cpu_s"].sum()
    if share < 0:
        return None  # less process CPU than training: a process ran outside grid.py, untimed
    return share


def final_gamma1(runs):
    """{setting: {seed: the last logged γ1}}."""
    return {setting: {seed: float(up["gamma1"][-1]) for seed, (_, up) in sorted(by_seed.items())}
            for setting, by_seed in runs.items()}


def drawn_runs(by_setting, unfinished):
    """What the figures and training tables show of {setting: {seed: ...}}: each setting's finished
    seeds, as the eval scores use (a running seed would end its curve early, or hold its last value
    to the end, and pull a table's mean towards its shorter run), or its runs so far if none has
    finished; and each setting's seed count for legends and rows, naming what it left out."""
    drawn, counts = {}, {}
    for setting, by_seed in by_setting.items():
        running = set(unfinished.get(setting, ())) & set(by_seed)
        done = {seed: run for seed, run in by_seed.items() if seed not in running}
        if done:
            drawn[setting] = done
            counts[setting] = seed_count(len(done)) + (
                f"; {len(running)} unfinished left out" if running else "")
        else:
            drawn[setting], counts[setting] = by_seed, seed_count(len(by_seed)) + ", unfinished"
    return drawn, counts


def adaptive_runs(folder):
    """Every adaptive run under `folder` as {seed, c, gamma1_init, gamma2_init, updates}; the old c
    sweep (`ppo_csweep`) kept only its gamma trajectories, gammas_c<C>_s<S>.csv, at the defaults."""
    found = []
    for path in sorted(folder.glob("gammas_c*_s*.csv")) if folder.is_dir() else []:
        c, seed = path.stem[len("gammas_c"):].split("_s")
        found.append(dict(seed=int(seed), c=float(c), gamma1_init=0.5, gamma2_init=0.99,
                          total_steps=None, updates=read_csv(path)))
    if not folder.is_dir():
        return found
    for run in ([folder] if (folder / "args.json").exists()
                else sorted(p for p in folder.iterdir() if p.is_dir())):
        updates = next((run / n for n in ("updates.csv", "updates.csv.gz") if (run / n).exists()),
                       None)
        if updates and (run / "args.json").exists():
            args = json.loads((run / "args.json").read_text())
            if args["gamma"] == "adaptive":
                found.append(dict(seed=int(args["seed"]),
                                  c=float(args.get("c", args.get("adapt_step"))),
                                  gamma1_init=args["gamma1_init"], gamma2_init=args["gamma2_init"],
                                  total_steps=args.get("total_steps"), updates=read_csv(updates)))
    return found


COIN_FLIP_GROUPS = [  # (title, task, folder under figures/data): the grids, then the earlier runs
    ("Tetris", "tetris", "tetris"), ("Episodic arm", "arm_episodic", "arm_episodic"),
    ("Continuing arm", "arm_continuing", "arm_continuing"),
    ("Tetris, earlier learner, Eq. 17 critics (td)", "tetris", "tetris_adaptive"),
    ("Tetris, earlier learner, T-step critics (mc)", "tetris", "earlier/tetris"),
    ("Tetris c sweep, td", "tetris", "tetris_csweep"),
    ("Tetris c sweep, mc", "tetris", "ppo_csweep"),
    ("Episodic arm, near goals (before the arm-learner search)", "arm_episodic",
     "earlier/near_goals/arm_episodic"),
    ("Continuing arm, near goals (before the arm-learner search)", "arm_continuing",
     "earlier/near_goals/arm_continuing"),
    ("Episodic arm, earlier scale (β 0.15)", "arm_episodic", "earlier/short_steps/arm_episodic"),
    ("Continuing arm, earlier scale (β 0.15)", "arm_continuing",
     "earlier/short_steps/arm_continuing"),
    ("Episodic arm (earlier δ)", "arm_episodic", "earlier/arm_episodic"),
    ("Continuing arm (earlier δ)", "arm_continuing", "earlier/arm_continuing"),
    ("Episodic arm, the paper's δ (sac_delta)", "arm", "sac_delta/episodic"),
    ("Continuing arm, the paper's δ (sac_delta)", "arm", "sac_delta/continuing")]


def adaptive_groups(data):
    """(title, task, adaptive runs) for every group of COIN_FLIP_GROUPS the committed logs hold,
    each group's logs read once for both the coin-flip and the move-order analyses."""
    groups = [(title, task, adaptive_runs(data / folder))
              for title, task, folder in COIN_FLIP_GROUPS]
    return [(title, task, runs) for title, task, runs in groups if runs]
