"""Run one task's grid of the paper (every discount setting x seeds) on this machine's cores.

    python figures/grid.py tetris                  # PPO on Tetris: Fig. 8, 9, Table 2
    python figures/grid.py arm_episodic            # SAC, episodic arm: Fig. 12, 13, Table 3
    python figures/grid.py arm_continuing          # SAC, continuing arm: Fig. 14, 15, Table 4
    python figures/grid.py tetris arm_episodic arm_continuing  # all three in one queue, seed by
                                                              # seed
    python figures/grid.py arm_continuing tetris --order task  # one queue, the first task's grid
                                                              # first
    python figures/grid.py tetris --print-commands > cmds.txt  # one line per run, from the repo
                                                              # root:
    parallel -j 8 < cmds.txt                                  # GNU parallel, or a job array's lines

Runs go to `runs/grid/<task>/<env>__<mode>__s<seed>/`. Before anything runs, every existing run
folder is checked against the grid: its args.json must hold the grid's arguments for that run (and
this version of the agent's), else the grid stops with one line saying which and why. A run counts
as finished when it has `final.json` and ran to the grid's budget; a run with a checkpoint and a
smaller budget is resumed to the grid's (`--resume --total-steps`), so stopping and restarting the
grid loses at most the few minutes since each run's last checkpoint, and a larger budget extends a
grid. A run with a larger budget than the grid's is refused. Each run uses one torch thread;
`--jobs` runs at a time (default: the core count).

Logs reach `figures/data/<task>/`, where `make_figures.py` reads them, only through `--collect`
(`episodes.csv.gz`, `updates.csv.gz`, `evals.csv`, `args.json`, `made_by.json`: the code revision,
CPU and versions of each process, `final.json`, and `process_cpu.csv`: the CPU and wall time of
each process grid.py ran for the run; checkpoints stay under `runs/`). Tetris grids commit
`train.csv` instead of their games: a row per 10 updates with the games' count, mean and max of
each measure (figures/compact.py): the earlier 3M-placement grid went from 16 MB to 4 MB.
`--collect` refuses to replace a committed run made with other arguments or another budget unless
`--force` is given.
"""

import argparse
import contextlib
import gzip
import json
import os
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from tqdm import tqdm

import compact  # this folder: the compact logs of long runs

ROOT = Path(__file__).resolve().parents[1]
# The arm's earlier scale (beta 0.15, noise 0.03 rad, the end pose checked only), which every arm
# grid before the default scale's search ran on, and those grids' hindsight rule (an arrival's copy
# paired with the goal the arm was sent to): spelt out, as every value below that a default has
# changed since, so that the committed runs stay what their grid's command makes
EARLIER_SCALE = {"beta": 0.15, "noise_std": 0.03, "swept_check": False}
SENT = ["--her-arrival-goal", "sent"]


def earlier_scale(**more):
    """--env-kwargs of the earlier scale, with more env arguments."""
    return ["--env-kwargs", json.dumps({**more, **EARLIER_SCALE})]


WORKSPACE = earlier_scale(observation="workspace")
JOINTS = earlier_scale(observation="joints")
# The learner before the search, as flags: the paper's replay (no hindsight copies), 100k rows
PAPER_REPLAY = ["--her-relabels", "0", "--buffer-size", "100000"]
# The learner of the first pilots: the paper's replay, the joints observation, goals at most
# 1.0 rad away (then the env's default)
FIRST_LEARNER = [*PAPER_REPLAY, *SENT]
# Candidates of the arm-learner search (issue 25), each spelt out in full against the
# sac_adg.py and arm_env.py defaults (HER 4 copies, 1M rows, workspace observation), so that the
# committed runs stay reproducible: base is the learner before the search.
ARM_CANDIDATES = {
    "base": [*JOINTS, *PAPER_REPLAY],
    "ws256auto": [*WORKSPACE, "--hidden", "256,256", "--batch-size", "256", "--autotune-alpha",
                  *PAPER_REPLAY],
    "ws": [*WORKSPACE, *PAPER_REPLAY],
    "wsauto": [*WORKSPACE, "--autotune-alpha", *PAPER_REPLAY],
    "auto": [*JOINTS, "--autotune-alpha", *PAPER_REPLAY],
    "utd2": [*JOINTS, "--gradient-steps", "2", *PAPER_REPLAY],
    # goal relabelling (a departure, docs/departures.md): 4 hindsight copies per transition, so
    # D holds 5 rows per env step
    "wsautoher": [*WORKSPACE, "--autotune-alpha", "--her-relabels", "4", "--buffer-size",
                  "1000000"],
    # the same with the paper's constant alpha: is the tuned temperature needed?
    "wsher": [*WORKSPACE, "--her-relabels", "4", "--buffer-size", "1000000"],
    # issue 25 item 5: an elbow stop below the collision-free fold (|q2| >= 1.81), an env option
    "wsher_elbow": [*earlier_scale(observation="workspace", elbow_limit=1.7),
                    "--her-relabels", "4", "--buffer-size", "1000000"],
    # continuing arm: a slower target (tau 0.001), against the critic's overestimation through
    # the chain of goals (figures/arm_probe_continuing.md: V 56.8 where the return is -0.001)
    "wsher_slow": [*WORKSPACE, "--her-relabels", "4", "--buffer-size", "1000000",
                   "--tau", "0.001"],
    # continuing arm: the critics' learning rate of common SAC code (3e-4), against the same
    # overestimation (the search's learners run 5 replay rows per env step at 1e-3)
    "wsher_qlr": [*WORKSPACE, "--her-relabels", "4", "--buffer-size", "1000000",
                  "--q-lr", "0.0003"],
    # continuing arm: training episodes cut at 200 steps (bootstrapped), evaluations unchanged;
    # at gamma 0.98 against the replay filling with one parked arm's 5,000 steps
    # (arm_probe_continuing.md); it was the continuing default until the search on the default
    # scale
    "wsher_t200": [*WORKSPACE, "--her-relabels", "4", "--buffer-size", "1000000",
                   "--max-episode-steps", "200"],
}
# The entropy weight every SAC grid below ran with (sac_adg.py's default when they ran): spelt
# out in the searches' and the earlier pilots' grids, so that their committed runs stay what they
# were (a candidate's own --alpha comes later on the command line and wins)
EARLIER_ALPHA = ["--alpha", "0.005"]
# The default scale (figures/arm_scale.md: beta with the planner's median path nearest 6 steps,
# noise 0.2 beta), spelt out so that the search's runs stay what they were if the env's defaults
# change
SCALE37 = {"observation": "workspace", "beta": 0.8, "noise_std": 0.16}


def scale37(**more):
    """--env-kwargs of the issue 37 scale, with more env arguments."""
    return ["--env-kwargs", json.dumps({**SCALE37, **more})]


# Candidates of the learner search on that scale (figures/arm_search37.md): the first search's
# wsher on this scale with the hindsight fix, and the open values that set the entropy horizon
# (alpha) and the price of a collision (the penalty); on the continuing arm also whole 5,000-step
# training episodes, the 200-step cut's ablation
ARM37_CANDIDATES = {
    "fix": scale37(),
    "fix_a001": [*scale37(), "--alpha", "0.001"],
    "fix_auto": [*scale37(), "--autotune-alpha"],
    "fix_pen3": scale37(collision_penalty=3.0),
}
ARM37_CONTINUING = {**ARM37_CANDIDATES,
                    # the continuing default until this search: training episodes cut at 200
                    # steps
                    "fix": [*scale37(), "--max-episode-steps", "200"],
                    "fix_nocut": [*scale37(), "--max-episode-steps", "5000"]}
# continuing runs end at a collision, so the eval score counts paths until the first collision:
# the candidates beyond fix_nocut keep its whole training episodes
WHOLE_EPISODES = ["--max-episode-steps", "5000"]
ARM37_CONTINUING.update({
    "fix_nocut_a001": [*scale37(), *WHOLE_EPISODES, "--alpha", "0.001"],
    "fix_nocut_auto": [*scale37(), *WHOLE_EPISODES, "--autotune-alpha"],
    "fix_nocut_pen3": [*scale37(collision_penalty=3.0), *WHOLE_EPISODES],
    # added after the candidates above had run: the paper's constant alpha (Eq. 19) at the value
    # the tuned alpha ended at in both its gamma 0.99 runs (0.016 and 0.015), since the tuned one
    # met the goal the default missed and tuning alpha departs from the paper's constant
    "fix_nocut_a0015": [*scale37(), *WHOLE_EPISODES, "--alpha", "0.015"],
})
# its episodic runs (the training cut acts on the continuing arm only)
ARM37_CANDIDATES["fix_a0015"] = [*scale37(), "--alpha", "0.015"]
# the MLP learner of the Tetris grids made before the learner search (their args.json: 16 envs,
# 4 minibatches, a 128,128 tanh MLP), spelt out: ppo_adg.py's default is the column network
MLP_LEARNER = ["--net", "mlp", "--hidden", "128,128", "--num-envs", "16", "--num-minibatches", "4"]
# Per-run budgets chosen by the pilots (figures/pilot.md, docs/experiments.md): the episodic arm
# 75k, where every started pilot run is flat; the continuing arm 300k, the pilot's length (the
# increasing schedule is not flat within it); Tetris 9M (never flat within its 10M pilot), what
# the 25 core-hour cap of the grids' first plan allowed (figures/earlier/plans.md).
GRIDS = {
    "tetris": dict(agent="ppo_adg.py", env="Tetris-v0", total_steps=9_000_000,
                   gammas=["adaptive", "increasing", "0.5", "0.7", "0.9", "0.99"], compact=True,
                   # 4 evaluations (200 games) in a run's last 20%: at 7.5M, 8M, 8.5M and 9M steps
                   args=["--eval-every", "500000"]),
    # the arm grids: sac_adg.py's defaults (the default scale, beta 0.8; goals anywhere, as the
    # paper draws them), budgets from the pilot (figures/pilot.md, pilot37_*): the episodic arm
    # where every started pilot run is flat, the continuing arm the pilot's longest (the
    # increasing schedule is not flat within it). The grids on the earlier scale (beta 0.15) are
    # kept under figures/data/earlier/short_steps/; no task here remakes them
    "arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=75_000,
                         gammas=["adaptive", "increasing", "0.5", "0.7", "0.8", "0.98"],
                         # 50 start/goal pairs, 3 evaluations (150 episodes) in a run's last 20%:
                         # at 65k, 70k and 75k steps
                         args=["--eval-every", "5000", "--eval-episodes", "50"]),
    "arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0", total_steps=300_000,
                           gammas=["adaptive", "increasing", "0.5", "0.75", "0.85", "0.9", "0.99"],
                           # the pilot's evaluations: 10 whole 5,000-step episodes every 25k
                           # steps, 3 of them in a run's last 20% (250k, 275k, 300k)
                           args=["--eval-every", "25000", "--eval-episodes", "10",
                                 "--eval-max-steps", "5000"]),
    # Eq. 17 critics (ppo_adg.py's default --critic-target td) with the earlier MLP learner: the
    # adaptive row of Table 2 again, and the c sweep; the earlier `tetris` grid and `ppo_csweep` ran
    # with the T-step target
    "tetris_adaptive": dict(agent="ppo_adg.py", env="Tetris-v0", total_steps=3_000_000,
                            gammas=["adaptive"], args=MLP_LEARNER),
    "tetris_csweep": dict(agent="ppo_adg.py", env="Tetris-v0", total_steps=1_500_000,
                          gammas=["adaptive"], args=MLP_LEARNER,
                          variants={f"c{c}": ["--c", c]
                                    for c in ("0.001", "0.003", "0.01", "0.03")}),
    # the pilot that chooses each grid's budget (one seed: adaptive, the best and the worst fixed
    # gamma of the earlier grid, with evaluations along the way), and the episodic arm with
    # goals anywhere
    "pilot_tetris": dict(agent="ppo_adg.py", env="Tetris-v0", total_steps=30_000_000,
                         gammas=["adaptive", "0.9", "0.5"], compact=True),
    "pilot_arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                               gammas=["adaptive", "0.7", "0.98"],
                               args=[*FIRST_LEARNER, *EARLIER_ALPHA,
                                     *earlier_scale(observation="joints", max_goal_distance=1.0)]),
    "pilot_arm_wide_goals": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                                 gammas=["0.98", "0.7"], args=[*FIRST_LEARNER, *EARLIER_ALPHA],
                                 variants={"wide": earlier_scale(observation="joints",
                                                                 max_goal_distance=None)}),
    "pilot_arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                 total_steps=300_000, gammas=["adaptive", "0.75", "0.99"],
                                 args=[*FIRST_LEARNER, *EARLIER_ALPHA,
                                       *earlier_scale(observation="joints",
                                                      max_goal_distance=1.0)]),
    # the pilot of the arm grids' rerun (issue 26): the planning learner (the arm-learner search's
    # wsher, on the earlier scale), goals anywhere, the search's evaluations; the 0.98 episodic
    # run is the search's wsher seed 1 (the same command), which pilot.py borrows
    "pilot_planning_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                                    gammas=["adaptive", "0.7", "0.98"],
                                    args=["--eval-every", "10000", "--eval-episodes", "50",
                                          *EARLIER_ALPHA, *SENT, *earlier_scale()]),
    # the same on the continuing arm, with the search's best continuing candidate, wsher_t200's
    # 200-step training cut, and 5,000-step evaluations
    "pilot_planning_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                      total_steps=300_000, gammas=["adaptive", "0.75", "0.99"],
                                      args=["--eval-every", "25000", "--eval-episodes", "10",
                                            "--eval-max-steps", "5000", *EARLIER_ALPHA, *SENT,
                                            *earlier_scale(), "--max-episode-steps", "200"]),
    # the search for an arm learner that plans (issue 25), goals anywhere (the env's default):
    # a candidate is a set of sac_adg.py flags; figures/arm_search.py tabulates them
    "search_arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                                # 0.99: issue 25's check of the best candidate (--gammas 0.99)
                                gammas=["0.98", "0.99"], variants=ARM_CANDIDATES,
                                args=["--eval-every", "10000", "--eval-episodes", "50",
                                      *EARLIER_ALPHA, *SENT]),
    "search_arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                  # 0.9, 0.98: does a longer horizon help the continuing learner?
                                  total_steps=300_000, gammas=["0.75", "0.9", "0.98", "0.99"],
                                  variants=ARM_CANDIDATES,
                                  # whole 5,000-step training episodes (the default), as the
                                  # search ran; wsher_t200 cuts them at 200
                                  args=["--eval-every", "25000", "--eval-episodes", "10",
                                        "--eval-max-steps", "5000", *EARLIER_ALPHA, *SENT]),
    # the pilot of the arm grids on the paper's regime (issue 37): sac_adg.py's defaults (the
    # scale and learner the search chose: its fix_a0015 / fix_nocut_a0015, the constant alpha
    # 0.015 and whole training episodes), one seed, the search's evaluations; pilot.py borrows
    # the settings the search ran with the same learner (episodic 0.98 and 0.5, continuing 0.75
    # and 0.99: seed 1 of fix_a0015 / fix_nocut_a0015)
    "pilot37_arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                                 gammas=["adaptive", "0.5", "0.8", "0.98"],
                                 args=["--eval-every", "25000", "--eval-episodes", "50"]),
    "pilot37_arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                   total_steps=300_000,
                                   gammas=["adaptive", "increasing", "0.5", "0.75", "0.9", "0.99"],
                                   args=["--eval-every", "25000", "--eval-episodes", "10",
                                         "--eval-max-steps", "5000"]),
    # the same pilot with the learner before the search's alpha candidates (alpha 0.005, the
    # search's fix / fix_nocut), which pilot.py borrows for episodic 0.98 and 0.5 and
    # continuing 0.75, 0.9 and 0.99
    "pilot37_a0005_arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0",
                                       total_steps=300_000,
                                       gammas=["adaptive", "0.5", "0.8", "0.98"],
                                       args=["--eval-every", "25000", "--eval-episodes", "50",
                                             *EARLIER_ALPHA]),
    "pilot37_a0005_arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                         total_steps=300_000,
                                         gammas=["adaptive", "increasing", "0.5", "0.75", "0.9",
                                                 "0.99"],
                                         args=["--eval-every", "25000", "--eval-episodes", "10",
                                               "--eval-max-steps", "5000", *EARLIER_ALPHA]),
    # the learner search on the issue 37 scale (figures/arm_search37.py tabulates it): main
    # settings 0.98 (episodic) and 0.75 (continuing) for every candidate; 0.5 (episodic), 0.9 and
    # 0.99 (continuing: the grid's high settings, which price a collision's lost future the most)
    # for the candidates chosen there
    "search37_arm_episodic": dict(agent="sac_adg.py", env="PlanarArm-v0", total_steps=300_000,
                                  gammas=["0.98", "0.5"], variants=ARM37_CANDIDATES,
                                  args=["--eval-every", "25000", "--eval-episodes", "50",
                                        *EARLIER_ALPHA]),
    "search37_arm_continuing": dict(agent="sac_adg.py", env="PlanarArmContinuing-v0",
                                    total_steps=300_000, gammas=["0.75", "0.9", "0.99"],
                                    variants=ARM37_CONTINUING,
                                    args=["--eval-every", "25000", "--eval-episodes", "10",
                                          "--eval-max-steps", "5000", *EARLIER_ALPHA]),
}
# copied as they are, compact or not; made_by.json: the code revision, CPU and versions of
# each process of the run (run_folder.py)
SMALL_FILES = compact.KEEP
LOGS = ("episodes.csv", "updates.csv")  # committed gzipped: a 3M-step Tetris run logs ~80k games
COMPACT_EVERY = 10  # updates per train.csv row of a grid with compact=True
# what may differ between a run's args.json and the grid's plan without making it another run
FREE = ("total_steps", "run_dir", "runs_root", "resume", "progress", "torch_threads",
        "checkpoint_minutes", "device")


class GridError(Exception):
    """A run folder or committed log that the grid must not touch: main() prints one line,
    exits 2."""


def mode_name(gamma):
    """The agents' folder name for a setting: adaptive, increasing or fixed<gamma>."""
    return gamma if gamma in ("adaptive", "increasing") else f"fixed{float(gamma)!r}"


def rel(path):
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def plan(task, seeds, total_steps, runs_root, device="cpu", gammas=None, variants=None):
    """One (run folder, command) per setting and seed; commands run from the repository root.
    gammas, variants: only these of the task's settings and variants (None: all of them)."""
    grid = GRIDS[task]
    runs = []
    for seed in seeds:  # seed-major: a grid cut short still has every setting at its first seeds
        for gamma in grid["gammas"]:
            if gammas is not None and gamma not in gammas:
                continue
            for variant, extra in grid.get("variants", {"": []}).items():
                if variants is not None and variant not in variants:
                    continue
                name = (f"{grid['env']}__{mode_name(gamma)}"
                        f"{'__' + variant if variant else ''}__s{seed}")
                cmd = ["python", grid["agent"], "--gamma", gamma, "--seed", str(seed),
                       "--env-id", grid["env"],
                       "--total-steps", str(total_steps or grid["total_steps"]),
                       "--run-dir", rel(runs_root / task / name),
                       "--torch-threads", "1", "--no-progress",
                       *grid.get("args", []), *extra]
                # a device does not make another run (FREE): the same folders, resumable
                if device != "cpu":
                    cmd += ["--device", device]
                runs.append((runs_root / task / name, cmd))
    return runs


def steps_done(run_dir):
    """Global step of the run's last logged update (0 if none): read from the file's end."""
    path = run_dir / "updates.csv"
    try:
        with open(path, "rb") as f:
            f.seek(max(0, path.stat().st_size - 4096))
            last = f.read().decode(errors="ignore").strip().splitlines()[-1]
        return int(float(last.split(",")[0]))
    except (OSError, IndexError, ValueError):
        return 0


def root_module(name):
    """A module of the repository root (an agent, run_folder), imported by name."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return __import__(name)


def planned_args(cmd):
    """The agent's own Args for a planned command line (its defaults filled in), as a dict."""
    agent = root_module(Path(cmd[1]).stem)
    return vars(agent.parse_args(cmd[2:]))


def saved_args(run_dir):
    """A run folder's args.json; a sac_adg run's as today's flags state it
    (run_folder.sac_args_as_today), so that a run made before a default changed still matches a
    plan that spells the old value out."""
    saved = json.loads((Path(run_dir) / "args.json").read_text())
    if "policy_lr" in saved:  # sac_adg.py's
        return root_module("run_folder").sac_args_as_today(saved)
    return saved


def differences(run_args, planned, free=FREE):
    """Names of the arguments outside `free` on which two runs' args.json (or a run's and the plan)
    differ; ['version'] if the agent's arguments themselves changed between them. logs.py uses it
    too (make_figures.py's reading of a task's runs), with the seed free and the budget not."""
    if set(run_args) != set(planned):
        return ["version"]
    return [k for k in planned if k not in free and not same_value(k, run_args[k], planned[k])]


def same_value(name, a, b):
    """Whether two values of an argument are the same: --env-kwargs as the JSON objects they
    spell (the order of their keys says nothing), every other argument as it is."""
    if name == "env_kwargs" and isinstance(a, str) and isinstance(b, str):
        return json.loads(a) == json.loads(b)
    return a == b


def run_state(run_dir, cmd):
    """'new', 'resume' or 'finished' for a planned run; GridError if the folder holds another
    run."""
    if not (run_dir / "args.json").exists() or not (run_dir / "checkpoint.pt").exists():
        return "new"  # cut off before its first checkpoint (or never started): start over
    run_args, planned = saved_args(run_dir), planned_args(cmd)
    changed = differences(run_args, planned)
    if changed:
        what = ("another version of the agent" if changed == ["version"]
                else f"other {', '.join(changed)}")
        raise GridError(f"{rel(run_dir)} holds a run with {what} than this grid's: move it away, "
                        "or run the grid it belongs to")
    if run_args["total_steps"] > planned["total_steps"]:
        raise GridError(f"{rel(run_dir)} ran to {run_args['total_steps']:,} steps, more than this "
                        f"grid's {planned['total_steps']:,}: pass --total-steps "
                        f"{run_args['total_steps']} or move it away")
    finished = ((run_dir / "final.json").exists()
                and run_args["total_steps"] == planned["total_steps"])
    return "finished" if finished else "resume"


def committed_state(committed, cmd):
    """'finished' if the committed copy of a planned run (figures/data/<task>/<run>) holds a
    final.json and the plan's arguments and budget, else None: --skip-committed, a grid finished
    on a fresh clone."""
    if not (committed / "final.json").exists() or not (committed / "args.json").exists():
        return None
    run_args, planned = saved_args(committed), planned_args(cmd)
    same = not differences(run_args, planned) and run_args["total_steps"] == planned["total_steps"]
    return "finished" if same else None


def check_collect(run_dir, target, force):
    """GridError if collecting run_dir into target would replace a committed run made with other
    arguments or another budget (unless force)."""
    if force or not (target / "args.json").exists() or not (run_dir / "args.json").exists():
        return
    committed, ours = (saved_args(d) for d in (target, run_dir))
    changed = differences(committed, ours, free=[k for k in FREE if k != "total_steps"])
    if changed:
        raise GridError(f"{rel(target)} holds a committed run with other {', '.join(changed)} than "
                        f"{rel(run_dir)}: pass --force to replace it")


def collect(run_dir, target, compact_logs=False):
    """Copy a run's logs into target: small files as they are, the logs gzipped; with compact_logs
    (a long PPO run: ~250k games at 10M placements) episodes.csv becomes train.csv, its games
    averaged per 10 updates (figures/compact.py)."""
    if compact_logs:  # into a fresh folder first, so a failure leaves the committed run as it was
        fresh = target.with_name(target.name + ".collecting")
        shutil.rmtree(fresh, ignore_errors=True)
        try:
            compact.compact_run(run_dir, fresh, every=COMPACT_EVERY, unfinished=True)
        except compact.CompactError as e:
            shutil.rmtree(fresh, ignore_errors=True)
            raise GridError(str(e)) from None
        shutil.rmtree(target, ignore_errors=True)
        fresh.rename(target)
        return
    target.mkdir(parents=True, exist_ok=True)
    for name in SMALL_FILES:
        if (run_dir / name).exists():
            shutil.copy2(run_dir / name, target / name)
    for name in LOGS:
        if (run_dir / name).exists():
            with (open(run_dir / name, "rb") as src,
                  gzip.GzipFile(target / (name + ".gz"), "wb", mtime=0) as dst):
                shutil.copyfileobj(src, dst)


def reap(proc, run_dir, started, wait=False):
    """proc's return code if it ended (None if not; wait: until it ends). An ended run's process CPU
    time (the children's rusage just before and after this one is reaped: waitpid reaps only it),
    wall time and the step it started from go to run_dir/process_cpu.csv, a row per process; a run
    whose first row starts at step 0 has every process timed, and 1 - its last train_cpu_s
    (evals.csv) / the rows' CPU sum is the share of its CPU that was not training. started:
    (monotonic time, step)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    code = proc.wait() if wait else proc.poll()
    if code is not None:
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        path = run_dir / "process_cpu.csv"
        with open(path, "a") as f:
            f.write(("" if path.exists() and path.stat().st_size
                     else "returncode,cpu_s,wall_s,start_step\n")
                    + f"{code},{cpu:.1f},{time.monotonic() - started[0]:.1f},{started[1]}\n")
    return code


def stop_runs(running, started):
    """Ctrl-C to each running process (it saves a checkpoint and ends), then reap and time each.
    os.kill, not Popen.send_signal: that first polls, and so reaps a process that has just ended
    without timing it (reap() would then log it at 0 s); an ended, unreaped process keeps its pid,
    so the signal cannot reach another process."""
    for proc, _ in running.values():
        os.kill(proc.pid, signal.SIGINT)
    for run_dir, (proc, log) in running.items():
        reap(proc, run_dir, started[run_dir], wait=True)
        log.close()


def catch_stop_signals():
    """(caught, previous): a list that Ctrl-C (SIGINT) and SIGTERM append their signal numbers to,
    in place of Python's KeyboardInterrupt and of ending the process (grid.py's loop checks it),
    and the handlers they replace (restore_signals puts them back)."""
    caught = []
    previous = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}

    def ask_to_stop(signum, frame):
        caught.append(signum)

    for number in previous:
        signal.signal(number, ask_to_stop)
    return caught, previous


def restore_signals(previous):
    """Put back the handlers that catch_stop_signals replaced."""
    for number, handler in previous.items():
        signal.signal(number, handler)


def argument_parser():
    """grid.py's command line."""
    parser = argparse.ArgumentParser(
        description="Run the grids of discount settings x seeds of one or more tasks.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("tasks", nargs="+", choices=sorted(GRIDS), metavar="TASK",
                        help=f"one or more of: {', '.join(sorted(GRIDS))}")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 1..N per setting")
    parser.add_argument("--first-seed", type=int, default=1,
                        help="start at this seed (seeds FIRST..N), e.g. to share a grid's seeds "
                             "between two queues")
    parser.add_argument("--gammas", nargs="+", metavar="GAMMA",
                        help="only these settings of the tasks' grids (default: all), e.g. "
                             "adaptive 0.7")
    parser.add_argument("--variants", nargs="+", metavar="VARIANT",
                        help="only these variants of the tasks' grids (default: all), e.g. "
                             "wsauto")
    parser.add_argument("--total-steps", type=int, default=0,
                        help="per-run budget (default: each task's own)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="runs at a time")
    parser.add_argument("--runs-root", type=Path, default=ROOT / "runs" / "grid",
                        help="where the run folders go")
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"],
                        help="the agents' --device")
    parser.add_argument("--order", default="seed", choices=["seed", "task"],
                        help="several tasks: queue seed by seed across them, or task by task in "
                             "the order given")
    parser.add_argument("--print-commands", action="store_true",
                        help="print one command line per run, run nothing")
    parser.add_argument("--collect", action="store_true",
                        help="copy the logs of every run so far (finished or not) to "
                             "figures/data/<task>, run nothing")
    parser.add_argument("--force", action="store_true",
                        help="--collect: replace committed runs made otherwise")
    parser.add_argument("--data-root", type=Path, default=ROOT / "figures" / "data",
                        help="the committed logs: where --collect copies to, what "
                             "--skip-committed reads")
    parser.add_argument("--skip-committed", action="store_true",
                        help="count a run as finished when --data-root holds its final.json at "
                             "the grid's budget and arguments (finish a grid on a machine "
                             "without its runs/ folder)")
    return parser


def collect_command(args, parser, tasks):
    """The command that collects this grid's runs when they are done: its tasks, and those of
    --seeds, --gammas, --total-steps, --runs-root and --data-root that were given (not their
    defaults), as one shell line to run from the repository root."""
    words = ["python", "figures/grid.py", *tasks]
    if args.seeds != parser.get_default("seeds"):
        words += ["--seeds", str(args.seeds)]
    if args.first_seed != parser.get_default("first_seed"):
        words += ["--first-seed", str(args.first_seed)]
    if args.gammas:
        words += ["--gammas", *args.gammas]
    if args.variants:
        words += ["--variants", *args.variants]
    if args.total_steps != parser.get_default("total_steps"):
        words += ["--total-steps", str(args.total_steps)]
    for option, folder in (("--runs-root", args.runs_root), ("--data-root", args.data_root)):
        if Path(folder).resolve() != parser.get_default(option[2:].replace("-", "_")).resolve():
            words += [option, rel(folder)]
    return shlex.join(words + ["--collect"])


def main(argv=None):
    parser = argument_parser()
    args = parser.parse_args(argv)
    try:
        run_grid(args, parser)
    except GridError as e:
        print(f"grid.py: error: {e}", file=sys.stderr)
        sys.exit(2)


def check_known(parser, option, given, a_kind, kinds, tasks, known):
    """One error line for names in `given` (an option's values) that no task of the run knows."""
    unknown = [name for name in given or [] if name not in known]
    if unknown:
        parser.error(f"{option}: {', '.join(unknown)} is not {a_kind} of {', '.join(tasks)} "
                     f"({kinds}: {', '.join(sorted(known)) or 'none'})")


def run_grid(args, parser):
    if args.seeds < 1 or args.jobs < 1 or args.total_steps < 0:
        parser.error("--seeds and --jobs must be >= 1, --total-steps >= 0")
    if not 1 <= args.first_seed <= args.seeds:
        parser.error(f"--first-seed must be between 1 and --seeds ({args.seeds})")
    seeds = range(args.first_seed, args.seeds + 1)
    tasks = list(dict.fromkeys(args.tasks))  # each once, in the order given
    check_known(parser, "--gammas", args.gammas, "a setting", "settings", tasks,
                {gamma for task in tasks for gamma in GRIDS[task]["gammas"]})
    check_known(parser, "--variants", args.variants, "a variant", "variants", tasks,
                {variant for task in tasks for variant in GRIDS[task].get("variants", {})})
    if args.order == "seed":
        # a queue cut short holds every setting of every task at its first seeds
        runs = [(run_dir, cmd) for seed in seeds for task in tasks
                for run_dir, cmd in plan(task, [seed], args.total_steps, args.runs_root,
                                         args.device, args.gammas, args.variants)]
    else:  # "task": a queue cut short holds the whole grids of the first tasks
        runs = [(run_dir, cmd) for task in tasks
                for run_dir, cmd in plan(task, seeds, args.total_steps,
                                         args.runs_root, args.device, args.gammas, args.variants)]
    budget = {run_dir: args.total_steps or GRIDS[run_dir.parent.name]["total_steps"]
              for run_dir, _ in runs}
    if args.collect:
        present = [run_dir for run_dir, _ in runs
                   if run_dir.exists() and steps_done(run_dir) > 0]  # an update logged
        for run_dir in present:  # every check before any copy: all or nothing
            check_collect(run_dir, args.data_root / run_dir.parent.name / run_dir.name, args.force)
        for run_dir in present:
            task = run_dir.parent.name
            collect(run_dir, args.data_root / task / run_dir.name,
                    GRIDS[task].get("compact", False))
        for task in tasks:
            done = sum(run_dir.parent.name == task for run_dir in present)
            print(f"{task}: collected {done} runs into {rel(args.data_root / task)}")
        return
    # refuses before anything runs
    states = {run_dir: run_state(run_dir, cmd) for run_dir, cmd in runs}
    if args.skip_committed:
        for run_dir, cmd in runs:
            if states[run_dir] == "new":
                states[run_dir] = committed_state(
                    args.data_root / run_dir.parent.name / run_dir.name, cmd) or "new"
    if args.print_commands:  # the runs still to do, each resumed where a checkpoint allows
        with contextlib.suppress(BrokenPipeError):  # piped into head, say
            for run_dir, cmd in runs:
                if states[run_dir] != "finished":
                    print(shlex.join(cmd + (["--resume"] if states[run_dir] == "resume" else [])))
        return
    todo = [(d, c) for d, c in runs if states[d] != "finished"]
    for task in tasks:
        mine = [d for d, _ in runs if d.parent.name == task]
        left = sum(states[d] != "finished" for d in mine)
        print(f"{task}: {len(mine)} runs, {len(mine) - left} finished, {left} to go, "
              f"{budget[mine[0]]:,} steps each")
    print(f"{args.jobs} at a time")
    # Ctrl-C and SIGTERM (also when started in the background, nohup ... &) ask the loop to stop
    # between two passes, never inside reap()
    stop_signals, previous_handlers = catch_stop_signals()
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    running, failed, started = {}, [], {}
    def progress():
        return sum(budget[d] if states[d] == "finished" else min(budget[d], steps_done(d))
                   for d, _ in runs)

    bar = tqdm(total=sum(budget.values()), initial=progress(), unit="step", unit_scale=True,
               smoothing=0.05)
    while (todo or running) and not stop_signals:
        while todo and len(running) < args.jobs:
            run_dir, cmd = todo.pop(0)
            # the command's --total-steps extends it
            resume = ["--resume"] if states[run_dir] == "resume" else []
            # cut off before its first checkpoint: start over
            if not resume and run_dir.exists():
                shutil.rmtree(run_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
            log = open(run_dir / "stdout.log", "a")
            started[run_dir] = (time.monotonic(), steps_done(run_dir))
            running[run_dir] = (subprocess.Popen([sys.executable] + cmd[1:] + resume,
                                                 stdout=log, stderr=subprocess.STDOUT,
                                                 env=env, cwd=ROOT), log)
        time.sleep(5)
        for run_dir, (proc, log) in list(running.items()):
            if reap(proc, run_dir, started[run_dir]) is not None:
                log.close()
                del running[run_dir]
                states[run_dir] = "finished" if proc.returncode == 0 else "failed"
                if proc.returncode != 0:
                    failed.append(run_dir)
        bar.update(progress() - bar.n)
        bar.set_postfix(running=len(running), failed=len(failed))
    if stop_signals:
        print("\nstopping: the runs save a checkpoint; run the same command again to resume")
        stop_runs(running, started)
    restore_signals(previous_handlers)
    bar.close()
    for run_dir in failed:
        print(f"failed: {run_dir} (see its stdout.log)")
    print(f"when the runs are done, copy their logs into {rel(args.data_root)}/ with: "
          f"{collect_command(args, parser, tasks)}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
