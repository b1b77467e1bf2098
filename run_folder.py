"""Run management shared by ppo_adg.py and sac_adg.py: arguments, the run folder, the clocks.

Nothing here is part of the paper's method; the agents call it by name so that their training
loops read as Algorithm A1 and A2 do. It holds:

- `UserError` and `run_main`: a bad input is one line on stderr and exit status 2;
- `arg` and `parse_args`: an agent's `Args` dataclass becomes its command line;
- `RunFolder`: the folder of one run (args.json, the CSV logs, checkpoint.pt, final.json), a new
  run or a resumed one, and the Ctrl-C / SIGTERM handling that stops a run at a checkpoint;
- `made_by_now`: what is making a run (code revision, CPU, versions), for the run's made_by.json;
- `Stopwatch`: the run's training time, evaluations left out;
- `evaluation_due`: when the greedy evaluations run;
- `sac_args_as_today`: an older sac_adg.py run's arguments under today's defaults (play.py and
  figures/ read old runs with it).
"""
import argparse
import contextlib
import csv
import dataclasses
import json
import os
import pickle
import platform
import shlex
import signal
import subprocess
import sys
import time
import typing

import numpy
import torch

# The flags a resume may change: how long to run and how, never what the run computes.
RESUME_MAY_CHANGE = ("total_steps", "checkpoint_minutes", "progress", "torch_threads", "device")
# The agents' code: ppo_adg.py and sac_adg.py live beside this file, so its git checkout is theirs
CODE_DIR = os.path.dirname(os.path.abspath(__file__))
# What made a run, in its folder beside args.json (which holds the agent's Args and nothing else,
# since figures/grid.py compares its keys with the plan's). A JSON object:
#   {"resumed": false while only the first process ran, true once a resume appended a session,
#    "sessions": [{"started_at_step": 0, <what made it>},
#                 {"resumed_at_step": 12345, <what made it>}, ...]}
# <what made it>: "commit" (git HEAD of CODE_DIR's checkout), "tree_changed" (a tracked file
# differed from it), "cpu", "python", "torch", "numpy" and "date" (UTC); "unknown" what could not
# be found (no git checkout), "not recorded" a first session made before the record existed.
MADE_BY = "made_by.json"
MADE_BY_FIELDS = ("commit", "tree_changed", "cpu", "python", "torch", "numpy", "date")
GIT_TIMEOUT_S = 10  # a hung git (a network file system, a lock) must not hold up the run


class UserError(ValueError):
    """Bad input (an argument, a checkpoint, a run folder): run_main prints one line, exits 2."""


def arg(default, help):
    """A field of an agent's Args: its default and its --help text."""
    return dataclasses.field(default=default, metadata={"help": help})


def flag(name):
    """The command-line flag of an Args field: total_steps -> --total-steps."""
    return "--" + name.replace("_", "-")


def parse_gamma(text):
    """--gamma's value: 'adaptive', 'increasing' or a float strictly inside (0, 1)."""
    if text in ("adaptive", "increasing"):
        return text
    with contextlib.suppress(TypeError, ValueError):
        if 0.0 < float(text) < 1.0:  # nan fails too
            return float(text)
    raise UserError(f"--gamma must be 'adaptive', 'increasing' or a float in (0, 1), got {text!r}")


def parse_args(args_class, argv=None, description=""):
    """An Args from the command line; a bad flag is one line and exit status 2.

    With --resume, every flag not given is None: the run's own value, read from its checkpoint
    by RunFolder, which also refuses a given flag that would change the run."""
    parser = argparse.ArgumentParser(description=description, allow_abbrev=False,
                                     argument_default=argparse.SUPPRESS)
    parser.error = lambda message: parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    for field in dataclasses.fields(args_class):
        help_text = f"{field.metadata['help']} (default: {field.default})"
        if field.type is bool:
            parser.add_argument(flag(field.name), action=argparse.BooleanOptionalAction,
                                help=help_text)
        else:
            value_type = (typing.get_args(field.type) or [field.type])[0]  # `int | None`: int
            parser.add_argument(flag(field.name), type=value_type, help=help_text)
    if argv is None:
        argv = sys.argv[1:]
    given = vars(parser.parse_args(list(argv)))
    values = {}
    for field in dataclasses.fields(args_class):
        if field.name in given:
            values[field.name] = given[field.name]
        elif given.get("resume"):
            values[field.name] = None  # the run's own value
        else:
            values[field.name] = field.default
    values["resume"] = given.get("resume", False)
    return args_class(**values)  # checked when the run starts (RunFolder)


def run_folder_name(args, defaults):
    """RUNS_ROOT/<env>__<adaptive|increasing|fixed<gamma>>__s<seed>, or --run-dir if given.
    defaults: an Args with the default values, for the flags a resume did not give."""
    if args.run_dir is not None:
        return args.run_dir
    located = {}
    for name in ("runs_root", "env_id", "gamma", "seed"):
        located[name] = getattr(args, name)
        if located[name] is None:
            located[name] = getattr(defaults, name)
    gamma = parse_gamma(located["gamma"])
    if isinstance(gamma, str):
        mode = gamma
    else:
        mode = f"fixed{gamma!r}"
    return os.path.join(located["runs_root"], f"{located['env_id']}__{mode}__s{located['seed']}")


def check_writable(folder):
    """UserError unless `folder` exists as a folder or could be made; makes nothing."""
    path = os.path.abspath(folder)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    if not os.path.isdir(path):
        raise UserError(f"--run-dir {folder}: {path} is not a folder, so the run folder cannot be "
                        f"made there")
    if not os.access(path, os.W_OK):
        raise UserError(f"--run-dir {folder}: {path} is not writable")


def git_output(words, folder):
    """git's stdout for `git <words>` run in folder, stripped; None if git is missing, fails or
    hangs: what made a run is recorded where it can be, and never stops it."""
    try:
        done = subprocess.run(["git", *words], cwd=folder, capture_output=True, text=True,
                              timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.SubprocessError):
        return None
    if done.returncode != 0:
        return None
    return done.stdout.strip()


def code_revision(folder):
    """(commit, tree_changed) of the git checkout holding folder: its HEAD, and whether a tracked
    file differs from it (untracked files are not counted: runs/ and scratch files live in the
    tree). ("unknown", "unknown") outside a checkout or without git."""
    commit = git_output(["rev-parse", "HEAD"], folder)
    if not commit:
        return "unknown", "unknown"
    # --no-optional-locks: runs starting side by side do not fight over the index's lock
    status = git_output(["--no-optional-locks", "status", "--porcelain", "--untracked-files=no"],
                        folder)
    if status is None:
        return commit, "unknown"
    return commit, status != ""


def cpu_model():
    """The CPU's model name: /proc/cpuinfo's "model name" (Linux on x86), else what platform
    knows, else 'unknown'."""
    with contextlib.suppress(OSError, ValueError):  # no /proc (macOS, Windows), or unreadable
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    return platform.processor() or platform.machine() or "unknown"


def made_by_now():
    """What is making a run now, for made_by.json: the code's revision (CODE_DIR's checkout), the
    CPU model (float kernels differ between CPU families, so a run drifts from its first update on
    another one), the Python, torch and numpy versions and the date (UTC)."""
    commit, tree_changed = code_revision(CODE_DIR)
    return {"commit": commit, "tree_changed": tree_changed, "cpu": cpu_model(),
            "python": platform.python_version(), "torch": str(torch.__version__),
            "numpy": numpy.__version__, "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def read_made_by(path):
    """A run folder's made_by.json; a run made before it existed (or an unreadable one) gets a
    first session whose every field is 'not recorded'."""
    record = None
    with contextlib.suppress(OSError, ValueError):  # missing, or not JSON
        with open(path) as f:
            record = json.load(f)
    if isinstance(record, dict) and isinstance(record.get("sessions"), list):
        return record
    unknown = dict.fromkeys(MADE_BY_FIELDS, "not recorded")
    return {"resumed": False, "sessions": [{"started_at_step": 0, **unknown}]}


class RunFolder:
    """The folder of one run: args.json, made_by.json, a CSV per log, checkpoint.pt, final.json.

    A new run needs a folder without a checkpoint (logs without one are a run cut off before its
    first checkpoint: it starts over). A resume loads the checkpoint, takes the run's own
    arguments, and refuses a flag that would change what the run computes."""

    def __init__(self, args, agent, state_class, check_args, log_columns):
        """agent: 'ppo_adg' or 'sac_adg'; state_class: the agent's LoopState; check_args: the
        agent's argument check; log_columns: {log name: its CSV header}."""
        self.agent = agent
        self.state_class = state_class
        self.log_columns = log_columns
        self.logs = {}
        self.checkpoint = None
        self.stop_requested = []  # the signals received (Ctrl-C, SIGTERM)
        self.saved_at = time.monotonic()
        defaults = type(args)()
        if not args.resume:
            check_args(args)
        self.dir = run_folder_name(args, defaults)
        self.path = os.path.join(self.dir, "checkpoint.pt")
        if args.resume:
            args = self.resumed_args(args, check_args)
        elif os.path.exists(self.path):
            raise UserError(f"{self.dir} already holds a run: pass --resume, or another --run-dir")
        else:
            check_writable(self.dir)
        self.args = dataclasses.replace(args, run_dir=self.dir)

    @property
    def resuming(self):
        return self.checkpoint is not None

    def resumed_args(self, given, check_args):
        """The run's own Args from its checkpoint, with the flags a resume may change."""
        if not os.path.isfile(self.path):
            raise UserError(f"--resume: no checkpoint at {self.path}")
        checkpoint = torch.load(self.path, "cpu", weights_only=False)  # our own pickle: trusted
        same_args = set(checkpoint.get("args", {})) == {f.name for f in dataclasses.fields(given)}
        same_state = set(checkpoint.get("state", {})) == set(self.state_class.__dataclass_fields__)
        if checkpoint.get("agent") != self.agent or not same_args or not same_state:
            raise UserError(f"--resume: {self.path} is not a checkpoint of this version of "
                            f"{self.agent}.py")
        saved = checkpoint["args"]
        for name, value in vars(given).items():
            found_the_folder = name in ("resume", "run_dir", "runs_root")
            if value is None or name in RESUME_MAY_CHANGE or found_the_folder:
                continue
            if name == "gamma":  # --gamma 0.90 is the run's 0.9
                same = parse_gamma(value) == parse_gamma(saved[name])
            else:
                same = value == saved[name]
            if not same:
                may = ", ".join(flag(n) for n in RESUME_MAY_CHANGE)
                raise UserError(f"--resume continues the run in {self.dir} as it was made "
                                f"({flag(name)} {saved[name]}), so it cannot take {flag(name)} "
                                f"{value}; a resume may change only {may}")
        merged = dict(saved)
        for name in RESUME_MAY_CHANGE:
            if getattr(given, name) is not None:
                merged[name] = getattr(given, name)
        args = type(given)(**merged)
        steps_done = checkpoint["state"]["global_step"]
        if args.total_steps <= steps_done:
            raise UserError(f"--resume: the run in {self.dir} has already run {steps_done:,} steps "
                            f"(--total-steps {args.total_steps}); pass --total-steps above "
                            f"{steps_done} to extend it")
        args = dataclasses.replace(args, resume=True)
        check_args(args)
        self.checkpoint = checkpoint
        return args

    def open_logs(self):
        """Make the folder, write args.json and made_by.json, open the logs; a resume cuts each
        log back to its size at the checkpoint. Returns {log name: csv writer}."""
        os.makedirs(self.dir, exist_ok=True)
        with open(os.path.join(self.dir, "args.json"), "w") as f:
            json.dump(dataclasses.asdict(self.args), f, indent=2)
        self.write_made_by()
        with contextlib.suppress(FileNotFoundError):  # unfinished until the loop ends
            os.remove(os.path.join(self.dir, "final.json"))
        writers = {}
        for name, columns in self.log_columns.items():
            path = os.path.join(self.dir, name + ".csv")
            if self.resuming:
                file = open(path, "r+", newline="", buffering=1)  # line-buffered: rows on disk
                file.truncate(self.checkpoint["log_sizes"][name])  # rows after the checkpoint
                file.seek(self.checkpoint["log_sizes"][name])
            else:
                file = open(path, "w", newline="", buffering=1)
                csv.writer(file).writerow(columns)
            self.logs[name] = file
            writers[name] = csv.writer(file)
        return writers

    def write_made_by(self):
        """made_by.json (MADE_BY above): a new run's first session, or a resume's appended to the
        run's record, with the step it resumed from; the record then says the run was resumed."""
        path = os.path.join(self.dir, MADE_BY)
        if self.resuming:
            record = read_made_by(path)
            record["resumed"] = True
            resumed_at = self.checkpoint["state"]["global_step"]
            record["sessions"].append({"resumed_at_step": resumed_at, **made_by_now()})
        else:
            record = {"resumed": False, "sessions": [{"started_at_step": 0, **made_by_now()}]}
        with open(path, "w") as f:
            json.dump(record, f, indent=2)

    def saved_env(self):
        """A resume: the env as the checkpoint saved it, mid-episode (its RNG too)."""
        return pickle.loads(self.checkpoint["env"])

    def load_checkpoint(self, **parts):
        """A resume: each part (nets, optimizer) gets its state_dict back, torch its RNG;
        returns the loop state."""
        for name, part in parts.items():
            part.load_state_dict(self.checkpoint[name])
        torch.set_rng_state(self.checkpoint["torch_rng"])
        return self.state_class(**self.checkpoint["state"])

    def checkpoint_due(self, finished):
        """Save now? At the end, at a stop signal, and every --checkpoint-minutes."""
        minutes = (time.monotonic() - self.saved_at) / 60
        return finished or bool(self.stop_requested) or minutes > self.args.checkpoint_minutes

    def save_checkpoint(self, state, env, **parts):
        """parts: the nets and the optimizer, saved by state_dict(); the env is pickled whole."""
        checkpoint = {"agent": self.agent, "args": dataclasses.asdict(self.args),
                      "state": vars(state), "env": pickle.dumps(env),
                      "log_sizes": {name: file.tell() for name, file in self.logs.items()},
                      "torch_rng": torch.get_rng_state()}
        for name, part in parts.items():
            checkpoint[name] = part.state_dict()
        torch.save(checkpoint, self.path + ".tmp")
        os.replace(self.path + ".tmp", self.path)  # a kill mid-save never breaks the checkpoint
        self.saved_at = time.monotonic()

    @contextlib.contextmanager
    def catch_stop_signals(self):
        """Ctrl-C or SIGTERM: the loop stops after its current step (stop_requested), a second
        one stops at once; the handlers before are put back afterwards."""
        def on_signal(signum, frame):
            if self.stop_requested:
                raise SystemExit(128 + signum)
            self.stop_requested.append(signum)

        old_int = signal.signal(signal.SIGINT, on_signal)
        old_term = signal.signal(signal.SIGTERM, on_signal)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)

    def finish(self, state, last_eval=""):
        """Close the logs. Stopped by a signal: say how to resume and exit 128 + signal (130 for
        Ctrl-C, 143 for SIGTERM). Finished: write final.json, print one line, return it."""
        for file in self.logs.values():
            file.close()
        if self.stop_requested:
            command = shlex.join(["python", f"{self.agent}.py", "--resume", "--run-dir", self.dir])
            print(f"interrupted: checkpoint at step {state.global_step} in {self.dir}; continue "
                  f"with: {command}", file=sys.stderr)
            raise SystemExit(128 + self.stop_requested[0])
        final = dict(total_steps=state.global_step, updates=state.update, gamma1=state.gamma1,
                     gamma2=state.gamma2, met_update=state.met_update, met_step=state.met_step,
                     wall_time_s=round(state.wall_time, 2))
        with open(os.path.join(self.dir, "final.json"), "w") as f:
            json.dump(final, f, indent=2)
        summary = f"finished {self.dir}: {state.global_step:,} steps, gamma1 {state.gamma1:.4f}"
        if state.met_update is not None:
            summary += f" (met gamma2 at update {state.met_update})"
        elif self.args.gamma == "adaptive":
            summary += " (did not meet gamma2)"
        if last_eval:
            summary += f", last evaluation {last_eval}"
        print(summary)
        return final


class Stopwatch:
    """The run's training time, wall-clock and process CPU seconds, summed over its sessions;
    `paused()` leaves a block out (the evaluations)."""

    def __init__(self, wall_s=0.0, cpu_s=0.0):
        self.restart(wall_s, cpu_s)

    def restart(self, wall_s, cpu_s):
        """Go on from these totals, counting from now."""
        self.wall_before = wall_s
        self.cpu_before = cpu_s
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()

    def wall(self):
        return self.wall_before + time.monotonic() - self.wall_start

    def cpu(self):
        return self.cpu_before + time.process_time() - self.cpu_start

    @contextlib.contextmanager
    def paused(self):
        wall = self.wall()
        cpu = self.cpu()
        try:
            yield
        finally:
            self.restart(wall, cpu)


def evaluation_due(steps_before, steps_now, eval_every, last):
    """Evaluate after a step that passed a multiple of eval_every, and after the last one."""
    if eval_every == 0:
        return False
    return last or steps_now // eval_every > steps_before // eval_every


def run_main(train, parse_args, agent, argv=None):
    """An agent's main(): train(parse_args(argv)); a UserError is one line and exit status 2."""
    try:
        return train(parse_args(argv))
    except UserError as e:
        print(f"{agent}.py: error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C before the loop (in it: catch_stop_signals)
        sys.exit(130)


# the arm's scale of the runs made before issue 37: the env's beta and noise_std defaults of then,
# collisions checked at q_{t+1} only
EARLIER_ARM_SCALE = {"beta": 0.15, "noise_std": 0.03, "swept_check": False}


def sac_args_as_today(saved):
    """A sac_adg run's args.json as today's flags would state it: what older runs took from
    defaults that have changed since is spelt out. Runs made before the paper's goal sampler became
    the env's default (their args.json has no gradient_steps) drew goals at most 1.0 rad away;
    runs made before the arm-learner search (no her_relabels) stored no hindsight copies and saw
    the joints observation. (A continuing-arm run that left max_episode_steps unset trained, as
    today's does, on the env's 5,000-step episodes; runs made while training episodes were cut at
    200 steps, issue 25 to issue 37, state 200.) Runs made before
    issue 37 (no her_arrival_goal) made the hindsight copies that chain arrivals, on the arm's
    earlier scale: beta 0.15, noise_std 0.03, collisions checked at q_{t+1} only."""
    values = dict(saved)
    env_kwargs = json.loads(saved["env_kwargs"])
    arm = saved["env_id"] in ("PlanarArm-v0", "PlanarArmContinuing-v0")
    if "her_arrival_goal" not in saved:
        values["her_arrival_goal"] = "sent"
    if "her_arrival_goal" not in saved and arm:
        for name, value in EARLIER_ARM_SCALE.items():
            env_kwargs.setdefault(name, value)
    if "gradient_steps" not in saved:
        env_kwargs.setdefault("max_goal_distance", 1.0)
    if "her_relabels" not in saved:
        values["her_relabels"] = 0
        env_kwargs.setdefault("observation", "joints")
    values["env_kwargs"] = json.dumps(env_kwargs)
    return values
