"""Run management shared by ppo_adg.py and sac_adg.py: arguments, the run folder, the clocks.

Nothing here is part of the paper's method; the agents call it by name so that their training
loops read as Algorithm A1 and A2 do. An agent uses it in this order (ppo_adg.train and
sac_adg.train do):

    @dataclass
    class Args:                                   # each flag's constraint where it is declared
        lr: float = arg(1e-3, "Adam learning rate", positive=True)
        net: str = arg("auto", "...", choices=("auto", "columns", "mlp"))
    run = RunFolder(args, AGENT, LoopState, check_relations, LOG_COLUMNS)
    args = run.args                               # the arguments in force (a resume: the run's)
    seed_torch(args.seed, args.torch_threads)     # one thread, deterministic kernels, the seed
    ...                                           # envs, nets, optimizer, the loop's state
    run.start(state, total_steps, envs, optimizer=optimizer, **nets)  # logs, clock, bar
    with run.catch_stop_signals():
        while ... and not run.stop_requested:
            ...                                   # the algorithm
            run.log("episodes", global_step=..., episode_return=...)  # a row, by column name
            run.log("updates", ..., sps=run.steps_per_second(state.global_step))
            run.end_iteration(state, steps, finished, status, evaluate)  # eval, bar, checkpoint
    return run.finish(state)

It holds:

- `UserError` and `run_main`: a bad input is one line on stderr and exit status 2;
- `arg`, `parse_args` and `check_fields`: an agent's `Args` dataclass becomes its command line,
  each field declaring what its values must be (`positive`, `at_least`, `at_most`, `choices`,
  `check`, with the shared checks `check_sizes`, `check_device` and `check_env_kwargs`); the
  agent's own check keeps only what relates two flags;
- `RunFolder`: the folder of one run (args.json, the CSV logs, checkpoint.pt, final.json), a new
  run or a resumed one, the Ctrl-C / SIGTERM handling that stops a run at a checkpoint, and the
  chores of each iteration (`log`, `steps_per_second`, `end_iteration`: the evaluation schedule,
  the progress bar, the checkpoints);
- `made_by_now`: what is making a run (code revision, CPU, versions), for the run's made_by.json;
- `Stopwatch`: the run's training time, evaluations left out;
- `evaluation_due`: when the greedy evaluations run;
- `seed_torch`: the torch settings that make a run reproducible;
- `sac_args_as_today`: an older sac_adg.py run's arguments under today's defaults (play.py and
  figures/ read old runs with it).
"""
import argparse
import contextlib
import csv
import dataclasses
import json
import math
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
from tqdm import tqdm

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
# differed from it), "cpu", "cpu_kernels" (the instruction set torch's CPU kernels use: two CPUs
# of one model name may differ, e.g. AVX2 against AVX512), "python", "torch", "numpy" and "date"
# (UTC); "unknown" what could not
# be found (no git checkout), "not recorded" a first session made before the record existed.
MADE_BY = "made_by.json"
MADE_BY_FIELDS = ("commit", "tree_changed", "cpu", "cpu_kernels", "python", "torch", "numpy",
                  "date")
GIT_TIMEOUT_S = 10  # a hung git (a network file system, a lock) must not hold up the run


class UserError(ValueError):
    """Bad input (an argument, a checkpoint, a run folder): run_main prints one line, exits 2."""


def arg(default, help, positive=False, at_least=None, at_most=None, choices=None, check=None):
    """A field of an agent's Args: its default, its --help text, and what its values must be,
    checked by check_fields when a run starts:

    positive: a number > 0; at_least, at_most: bounds, inclusive (a bounded value must also be
    finite); choices: the
    values allowed; check: a function of the value that raises UserError when it is bad (e.g.
    parse_gamma). None passes them: it is the value of a field whose default is None (e.g.
    'the env's limit'), and on --resume a flag not given ('the run's own value')."""
    constraints = {"positive": positive, "at_least": at_least, "at_most": at_most,
                   "choices": choices, "check": check}
    return dataclasses.field(default=default, metadata={"help": help, **constraints})


def check_fields(args):
    """Raise UserError naming the first field of args whose value breaks what its arg()
    declares. A new run (not --resume) also needs every field whose default is not None."""
    for field in dataclasses.fields(args):
        value = getattr(args, field.name)
        meta = field.metadata
        if value is None:
            if field.default is not None and not args.resume:
                raise UserError(f"{flag(field.name)} must be given for a new run")
            continue
        bounds = (meta.get("at_least"), meta.get("at_most"))
        bounded = meta.get("positive") or bounds != (None, None)
        if bounded and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise UserError(f"{flag(field.name)} must be a number, got {value!r}")
        if meta.get("positive") and not 0 < value < math.inf:  # nan fails too
            raise UserError(f"{flag(field.name)} must be > 0, got {value}")
        if meta.get("at_least") is not None and not value >= meta["at_least"]:
            raise UserError(f"{flag(field.name)} must be >= {meta['at_least']}, got {value}")
        if meta.get("at_most") is not None and not value <= meta["at_most"]:
            raise UserError(f"{flag(field.name)} must be <= {meta['at_most']}, got {value}")
        if bounded and not math.isfinite(value):  # e.g. --eval-every inf from Python
            raise UserError(f"{flag(field.name)} must be finite, got {value}")
        if meta.get("choices") is not None and value not in meta["choices"]:
            raise UserError(f"{flag(field.name)} must be one of {', '.join(meta['choices'])}, "
                            f"got {value!r}")
        if meta.get("check") is not None:
            meta["check"](value)


def check_sizes(text):
    """--hidden's value: comma-separated positive integers like 64,64."""
    sizes = str(text).split(",")
    if not all(size.strip().isdigit() and int(size) > 0 for size in sizes):
        raise UserError(f"--hidden must be comma-separated positive integers like 64,64, "
                        f"got {text!r}")


def check_device(device):
    """--device cuda needs a CUDA device that torch sees."""
    if device == "cuda" and not torch.cuda.is_available():
        raise UserError(f"--device cuda: torch sees no CUDA device (torch {torch.__version__})")


def check_env_kwargs(text):
    """--env-kwargs' value: a JSON object (the env checks its own arguments when it is made)."""
    try:
        env_kwargs = json.loads(text)
    except (TypeError, ValueError):
        env_kwargs = None
    if not isinstance(env_kwargs, dict):
        raise UserError(f"--env-kwargs must be a JSON object like '{{\"noise_std\": 0.1}}', "
                        f"got {text!r}")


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
    CPU model and the instruction set torch's kernels use on it (float kernels differ between
    them, so a run drifts from its first update on another CPU), the Python, torch and numpy
    versions and the date (UTC)."""
    commit, tree_changed = code_revision(CODE_DIR)
    return {"commit": commit, "tree_changed": tree_changed, "cpu": cpu_model(),
            "cpu_kernels": torch.backends.cpu.get_cpu_capability(),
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
    arguments, and refuses a flag that would change what the run computes. `run.args` are the
    arguments in force, resolved here and nowhere else: a new run's as given (each checked
    against its arg() and by the agent's check), a resume's the run's own with the flags a
    resume may change (RESUME_MAY_CHANGE); --run-dir is filled in either way.

    Each iteration of the training loop then needs two or three calls: `log` for each row,
    `steps_per_second` for updates.csv's sps, and `end_iteration` for the rest (the greedy
    evaluation when due, the progress bar, the checkpoint when due); `start` begins them."""

    def __init__(self, args, agent, state_class, check_args=None, log_columns=None):
        """agent: 'ppo_adg' or 'sac_adg'; state_class: the agent's LoopState; check_args: the
        agent's checks that relate two flags (each flag's own constraint is its arg()'s, checked
        first by check_fields); log_columns: {log name: its CSV header}."""
        self.agent = agent
        self.state_class = state_class
        self.log_columns = log_columns or {}
        self.agent_check = check_args
        self.logs = {}
        self.writers = {}
        self.checkpoint = None
        self.stop_requested = []  # the signals received (Ctrl-C, SIGTERM)
        self.saved_at = time.monotonic()
        self.clock = None  # start() sets these: the Stopwatch, the progress bar, what is saved
        self.bar = None
        self.env = None
        self.parts = {}
        self.logged_at = (0, 0.0)  # (global_step, clock.wall()) at the last steps_per_second
        self.last_sps = 0.0
        self.last_eval = ""
        defaults = type(args)()
        if not args.resume:
            self.check_args(args)
        self.dir = run_folder_name(args, defaults)
        self.path = os.path.join(self.dir, "checkpoint.pt")
        if args.resume:
            args = self.resumed_args(args)
        elif os.path.exists(self.path):
            raise UserError(f"{self.dir} already holds a run: pass --resume, or another --run-dir")
        else:
            check_writable(self.dir)
        self.args = dataclasses.replace(args, run_dir=self.dir)

    @property
    def resuming(self):
        return self.checkpoint is not None

    def check_args(self, args):
        """Every flag against its arg() (check_fields), then the agent's own check."""
        check_fields(args)
        if self.agent_check is not None:
            self.agent_check(args)

    def resumed_args(self, given):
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
        self.check_args(args)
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
        self.writers = writers
        return writers

    def log(self, name, **values):
        """One row of log `name`, given by column: log("updates", global_step=8192, ...). The
        columns and their order are log_columns[name]; a column not given is left empty (e.g.
        critic 2's while it does not train); a name that is no column is an error."""
        columns = self.log_columns[name]
        unknown = set(values) - set(columns)
        if unknown:
            raise KeyError(f"{name}.csv has no column {', '.join(sorted(unknown))}")
        row = []
        for column in columns:
            row.append(values.get(column, ""))
        self.writers[name].writerow(row)

    def start(self, state, total_steps, env, bar_seconds=0.1, **parts):
        """Before the loop: open the logs (open_logs), start the clock from the state's times (a
        resume goes on from the checkpoint's) and the progress bar (--progress; redrawn at most
        every bar_seconds) at the state's step, of total_steps; env and parts (by name: the nets,
        the optimizers, anything with state_dict() and load_state_dict()) are what each
        checkpoint saves, with the state."""
        self.open_logs()
        self.clock = Stopwatch(state.wall_time, state.cpu_time)
        self.logged_at = (state.global_step, self.clock.wall())
        self.bar = tqdm(total=total_steps, initial=state.global_step, unit="step",
                        disable=not self.args.progress, mininterval=bar_seconds)
        self.env = env
        self.parts = parts

    def steps_per_second(self, global_step):
        """Env steps per second of training since the last call (the first: since start),
        rounded to 0.1: updates.csv's sps."""
        steps_before, wall_before = self.logged_at
        now = self.clock.wall()
        self.logged_at = (global_step, now)
        self.last_sps = round((global_step - steps_before) / max(now - wall_before, 1e-9), 1)
        return self.last_sps

    def end_iteration(self, state, steps, finished, status="", evaluate=None):
        """After an iteration that took the run `steps` env steps on, to state.global_step:

        - evaluate when due (evaluation_due: each multiple of --eval-every passed, and the
          finished run's last iteration), with the clock paused; evaluate() returns evals.csv's
          rows (dicts, global_step and train_cpu_s left to this) and a summary in words, shown
          on the progress bar and in the line a finished run prints;
        - move the progress bar by `steps`, its text the last sps and `status`;
        - save a checkpoint when due (checkpoint_due), the clock's times in the state."""
        steps_now = state.global_step
        if evaluate is not None and evaluation_due(steps_now - steps, steps_now,
                                                   self.args.eval_every, finished):
            with self.clock.paused():
                rows, self.last_eval = evaluate()
            train_cpu_s = round(self.clock.cpu(), 1)
            for row in rows:
                self.log("evals", global_step=steps_now, **row, train_cpu_s=train_cpu_s)
            self.bar.set_postfix_str(f"last evaluation {self.last_eval}", refresh=False)
        self.bar.set_description(f"sps {self.last_sps:.0f} {status}", refresh=False)
        self.bar.update(steps)
        if self.checkpoint_due(finished):
            state.wall_time = self.clock.wall()
            state.cpu_time = self.clock.cpu()
            self.save_checkpoint(state, self.env, **self.parts)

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
        """A resume: each part (nets, optimizers, ...) gets its state_dict back, torch its RNG;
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
        """parts: the nets, the optimizers, ..., saved by state_dict(); the env is pickled whole."""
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

    def finish(self, state, last_eval=None):
        """Close the progress bar and the logs. Stopped by a signal: say how to resume and exit
        128 + signal (130 for Ctrl-C, 143 for SIGTERM). Finished: write final.json, print one
        line (last_eval: the last evaluation in words; None: end_iteration's), return it."""
        if self.bar is not None:
            self.bar.close()
        if last_eval is None:
            last_eval = self.last_eval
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


def seed_torch(seed, threads):
    """A reproducible run: `threads` intra-op threads, deterministic kernels (cuBLAS's too, on a
    GPU), torch's RNG seeded."""
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)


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
    earlier scale: beta 0.15, noise_std 0.03, collisions checked at q_{t+1} only. Runs made
    before --gradient-steps and --autotune-alpha took one gradient step per env step at the
    constant alpha."""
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
    # runs made before these flags took one gradient step per env step at the constant alpha
    values.setdefault("gradient_steps", 1)
    values.setdefault("autotune_alpha", False)
    values["env_kwargs"] = json.dumps(env_kwargs)
    return values
