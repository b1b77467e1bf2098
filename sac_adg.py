"""SAC with the adaptive discount factor (Kim et al., Sensors 2022, section 4.3, Algorithm A2).

    python sac_adg.py --gamma adaptive --seed 1          # Algorithm A2 on PlanarArm-v0
    python sac_adg.py --gamma 0.98 --seed 1              # fixed discount
    python sac_adg.py --gamma increasing --seed 1        # the Eq. 23 baseline

The paper's value-network SAC (Haarnoja et al. 2018) on ppo_adg.py's skeleton; `python play.py RUN` renders a run.
"""
import argparse
import contextlib
import copy
import csv
import dataclasses
import json
import math
import os
import pickle
import signal
import sys
import time
import typing
from collections import deque
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

AGENT = "sac_adg"
RESUME_OVERRIDES = ("total_steps", "checkpoint_minutes", "progress", "torch_threads", "device")  # --resume may set
ARM_IDS = ("PlanarArm-v0", "PlanarArmContinuing-v0")


def arg(default, help):
    return field(default=default, metadata={"help": help})


@dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A2), 'increasing' (Eq. 23) or a fixed discount in (0, 1)")
    seed: int = arg(1, "seed of torch, numpy and the env")
    env_id: str = arg("PlanarArm-v0", "Gymnasium id with a Box action space")
    total_steps: int | None = arg(60_000, "env steps (= gradient steps after learning starts; resume: the run's)")
    learning_starts: int = arg(2_000, "uniform-random steps that fill the buffer before updates")
    buffer_size: int = arg(100_000, "replay capacity (transitions)")
    batch_size: int = arg(128, "transitions per gradient step")
    hidden: str = arg("128,128", "hidden layer sizes of every net, comma-separated")
    policy_lr: float = arg(3e-4, "Adam learning rate of the policy")
    q_lr: float = arg(1e-3, "Adam learning rate of the V and Q nets")
    alpha: float = arg(0.005, "entropy weight (a constant, as in the paper)")
    twin_q: bool = arg(True, "two Q nets per discount, their minimum used (Haarnoja et al. 2018)")
    tau: float = arg(0.005, "Polyak rate of the target V nets")
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: the start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: the cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)")
    adapt_every: int = arg(100, "gradient steps per adaptation interval (Eq. 12/23, updates.csv)")
    max_episode_steps: int | None = arg(None, "time limit per episode (None: the env's)")
    env_kwargs: str = arg("{}", "more env arguments as JSON, e.g. '{\"noise_std\": 0.1}' (see arm_env.ArmEnv)")
    eval_every: int = arg(5_000, "env steps between greedy evaluations, and one at the end (0: none)")
    eval_episodes: int = arg(10, "episodes per evaluation (the paper's 10 test episodes), seeded apart from training")
    eval_max_steps: int = arg(1_000, "cap on an evaluation episode's length (or the env's time limit, if shorter)")
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, SIGTERM and the end)")
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)")
    device: str = arg("cpu", "'cpu' or 'cuda': where the nets and their tensors live")
    progress: bool = arg(True, "a tqdm progress bar")


class UserError(ValueError):
    """Bad input (an argument, a checkpoint, a run folder): main() prints one line and exits 2."""


def parse_gamma(text):
    """--gamma's value: 'adaptive', 'increasing' or a float strictly inside (0, 1)."""
    if text in ("adaptive", "increasing"):
        return text
    with contextlib.suppress(TypeError, ValueError):
        if 0.0 < float(text) < 1.0:  # nan fails too
            return float(text)
    raise UserError(f"--gamma must be 'adaptive', 'increasing' or a float in (0, 1), got {text!r}")


def check_args(args):
    """Raise UserError naming the first bad argument, so a run never starts on one."""
    parse_gamma(args.gamma)
    if not all(h.strip().isdigit() and int(h) > 0 for h in str(args.hidden).split(",")):
        raise UserError(f"--hidden must be comma-separated positive integers like 128,128, got {args.hidden!r}")
    if args.total_steps is None and not args.resume:
        raise UserError("--total-steps must be given for a new run")
    for name in ("total_steps", "learning_starts", "buffer_size", "batch_size", "adapt_every", "max_episode_steps",
                 "torch_threads", "policy_lr", "q_lr", "c", "checkpoint_minutes", "eval_episodes", "eval_max_steps"):
        value = getattr(args, name)
        if value is not None and not 0 < value < math.inf:  # also for nan; None: the env's limit, the run's budget
            raise UserError(f"--{name.replace('_', '-')} must be > 0, got {value}")
    if not (args.alpha >= 0 and 0 <= args.eval_every < math.inf and 0 < args.tau <= 1
            and 0 < args.gamma1_init <= args.gamma2_init < 1):
        raise UserError("need --alpha >= 0, --eval-every >= 0, 0 < --tau <= 1, 0 < --gamma1-init <= --gamma2-init < 1")
    if args.device not in ("cpu", "cuda") or args.device == "cuda" and not torch.cuda.is_available():
        raise UserError(f"--device must be cpu or cuda, got {args.device!r}" if args.device != "cuda" else
                        f"--device cuda: torch sees no CUDA device (this torch build: {torch.__version__})")
    with contextlib.suppress(ValueError):  # not JSON: the error below
        if isinstance(json.loads(args.env_kwargs), dict):
            return
    raise UserError(f"--env-kwargs must be a JSON object like '{{\"noise_std\": 0.1}}', got {args.env_kwargs!r}")


def parse_args(argv=None):
    """Args from the command line; a bad flag is one line and exit status 2, not a usage block."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False,  # see --total-steps
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.error = lambda message: parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    for f in dataclasses.fields(Args):
        kind = {"action": argparse.BooleanOptionalAction} if f.type is bool else \
            {"type": (typing.get_args(f.type) or [f.type])[0]}  # `int | None` parses as int
        parser.add_argument("--" + f.name.replace("_", "-"), default=f.default, help=f.metadata["help"], **kind)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = Args(**vars(parser.parse_args(argv)))
    if args.resume and not any(a.split("=")[0] == "--total-steps" for a in argv):
        args.total_steps = None  # keep the run's own budget
    return args  # checked by check_args when the run starts


# ---- the adaptive discount factor: the same three rules as ppo_adg.py, and Eq. 20's target ------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t (1 at first, delta floored at eps) damps Eq. 12's
    step while the TD error moves a lot; delta: V_psi1's squared TD error, mean over the interval's batches."""
    return 1.0 if delta_prev is None else 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12: by c / sigma, gamma1 up if mean A(gamma1) < mean A(gamma2), gamma2 down if greater, nothing if equal
    or met. A step never crosses the other discount: the two meet, and adaptation is over for good."""
    if gamma1 >= gamma2 or adv1_mean == adv2_mean:
        return gamma1, gamma2
    if adv1_mean < adv2_mean:
        return min(gamma1 + c / sigma, gamma2), gamma2
    return gamma1, max(gamma2 - c / sigma, gamma1)


def increase_discount(gamma, final=0.99):
    """Eq. 23, the 'progressively increasing' baseline: gamma_{k+1} = 1 - 0.98 (1 - gamma_k) <= final."""
    return min(1.0 - 0.98 * (1.0 - gamma), final)


def soft_q_target(reward, terminated, v_next, gammas):
    """Eq. 20: r + gamma_i V'_psi_i(s') per set i (v_next: K x B); a collision (terminal) cuts it, a time limit not."""
    return reward + gammas * (1.0 - terminated) * v_next


# ---- networks ----------------------------------------------------------------------------------
class Critics(nn.Module):
    """K ReLU MLPs n_in -> hidden -> 1 (a gamma_i and twin each), stacked: one batched matmul runs all K."""

    def __init__(self, k, n_in, hidden):
        super().__init__()
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for a, b in zip([n_in, *hidden], [*hidden, 1]):
            bound = 1.0 / math.sqrt(a)  # nn.Linear's default init
            self.weights.append(nn.Parameter(torch.empty(k, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(k, 1, b).uniform_(-bound, bound)))

    def forward(self, x, k, detach=False):
        """x: B x n_in -> k x B from the first k nets (the sets still training); detach: Eq. 21 moves pi, not Q."""
        h = x.expand(k, -1, -1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b[:k].detach(), h, w[:k].detach()) if detach else torch.baddbmm(b[:k], h, w[:k])
            h = F.relu(h) if i < len(self.weights) - 1 else h
        return h.squeeze(-1)


class Actor(nn.Module):
    """pi_phi: a Gaussian squashed by tanh into the action box; its log-std kept in [-5, 2]."""

    def __init__(self, n_obs, n_act, hidden, low, high):
        super().__init__()
        layers = [m for a, b in zip([n_obs, *hidden], hidden) for m in (nn.Linear(a, b), nn.ReLU())]
        self.net = nn.Sequential(*layers, nn.Linear(hidden[-1], 2 * n_act))
        self.register_buffer("scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
        self.register_buffer("bias", torch.tensor((high + low) / 2.0, dtype=torch.float32))

    def dist(self, obs):
        mean, log_std = self.net(obs).chunk(2, -1)
        return mean, -5.0 + 0.5 * (2.0 - -5.0) * (torch.tanh(log_std) + 1)

    def log_prob(self, mean, log_std, u=None, action=None):
        """log pi(a|s) of a = tanh(u) * scale + bias, given u or a (change of variables)."""
        if u is None:
            u = torch.atanh(((action - self.bias) / self.scale).clamp(-1 + 1e-6, 1 - 1e-6))
        gauss = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        squash = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u)) + torch.log(self.scale)
        return (gauss - squash).sum(-1)

    def sample(self, obs):
        mean, log_std = self.dist(obs)
        u = mean + log_std.exp() * torch.randn_like(mean)  # reparameterised, so Eq. 21 has a gradient
        return torch.tanh(u) * self.scale + self.bias, self.log_prob(mean, log_std, u), mean, log_std

    def act(self, obs, deterministic=False):  # one env action from a NumPy observation; deterministic: no RNG
        with torch.no_grad():
            mean, log_std = self.dist(torch.as_tensor(obs, dtype=torch.float32, device=self.scale.device)[None])
            u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
            return (torch.tanh(u) * self.scale + self.bias)[0].cpu().numpy()


def make_env(args, render_mode=None):
    """The env of --env-id, made with --max-episode-steps and --env-kwargs when given."""
    if args.env_id in ARM_IDS:
        import arm_env  # noqa: F401  (registers the arm ids)
    kwargs = json.loads(args.env_kwargs)
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    try:
        env = gym.make(args.env_id, render_mode=render_mode, **kwargs)
    except (ValueError, TypeError, gym.error.Error) as e:  # the env's own message, e.g. an unknown argument
        raise UserError(f"cannot make env {args.env_id!r}: {e}") from None
    if not isinstance(env.action_space, gym.spaces.Box):
        raise UserError(f"sac_adg.py needs a continuous (Box) action space, {args.env_id} has {env.action_space}")
    return env


# ---- run management: folder, logs, checkpoints, signals, final.json ------------------------------
EPISODE_COLUMNS = ["global_step", "episode_return", "length", "goal_reached", "collision", "paths"]
UPDATE_COLUMNS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv_gamma1", "adv_gamma2",
                  "adv1_mean", "adv2_mean", "q_loss1", "q_loss2", "v_loss1", "v_loss2", "policy_loss", "sps"]
EVAL_COLUMNS = ["global_step", "episode", "episode_return", "goal_reached", "collision", "paths", "length", "capped",
                "train_cpu_s"]
EVAL_SEED = 1_000_000  # evaluation episode k is seeded seed + EVAL_SEED + k: never a training episode


@dataclass
class LoopState:
    """Everything the training loop carries from one step to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    np_rng: np.random.Generator  # warm-up actions and batch indices
    obs: np.ndarray
    replay: np.ndarray  # one float32 row per transition: obs | action | reward | terminated | next_obs
    ep_return: float = 0.0  # of the episode in progress
    ep_length: int = 0
    ep_goal: bool = False
    recent: deque = field(default_factory=lambda: deque(maxlen=100))  # (goal reached, paths) of the last episodes
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    delta_sum: float = 0.0  # of the batch deltas in the current adaptation interval
    met_update: int | None = None  # the gradient step at which gamma1 met gamma2
    met_step: int | None = None
    update: int = 0
    global_step: int = 0
    wall_time: float = 0.0  # seconds spent training, over all sessions (evaluations excluded)
    cpu_time: float = 0.0  # CPU seconds of the process spent training (evaluations excluded)


class RunFolder:
    """The run folder (args.json, episodes/updates/evals.csv, checkpoint.pt, final.json), checked and found: a new
    run needs a fresh one; a resume loads the checkpoint and its args but RESUME_OVERRIDES (None: the run's own)."""

    def __init__(self, args):
        check_args(args)
        gamma = parse_gamma(args.gamma)  # default folder <env>__<adaptive|increasing|fixed<gamma>>__s<seed>
        mode = gamma if isinstance(gamma, str) else f"fixed{gamma!r}"
        self.dir = args.run_dir or os.path.join(args.runs_root, f"{args.env_id}__{mode}__s{args.seed}")
        self.checkpoint, self.logs, self.path = None, {}, os.path.join(self.dir, "checkpoint.pt")
        if not args.resume and os.path.exists(self.path):  # logs without a checkpoint: a run cut off, start over
            raise UserError(f"{self.dir} already holds a run: pass --resume, or another --run-dir")
        if args.resume and not os.path.isfile(self.path):
            raise UserError(f"--resume: no checkpoint at {self.path}")
        if args.resume:
            self.checkpoint = ck = torch.load(self.path, "cpu", weights_only=False)  # our own pickle: trusted only
            keys = (vars(Args()).keys(), LoopState.__dataclass_fields__.keys())  # older versions differ
            if not isinstance(ck, dict) or ck.get("agent") != AGENT or (ck["args"].keys(), ck["state"].keys()) != keys:
                raise UserError(f"--resume: {self.path} is not a checkpoint of this version of {AGENT}.py")
            args = Args(**{**ck["args"], **{k: getattr(args, k) for k in RESUME_OVERRIDES
                                            if getattr(args, k) is not None}})
        self.args = dataclasses.replace(args, run_dir=self.dir)

    def open_logs(self):
        """Make the folder, args.json and the logs (a resume cuts them to their checkpoint size)."""
        os.makedirs(self.dir, exist_ok=True)
        with open(os.path.join(self.dir, "args.json"), "w") as f:
            json.dump(dataclasses.asdict(self.args), f, indent=2)
        with contextlib.suppress(FileNotFoundError):  # unfinished until the loop ends
            os.remove(os.path.join(self.dir, "final.json"))
        for name, columns in (("episodes", EPISODE_COLUMNS), ("updates", UPDATE_COLUMNS), ("evals", EVAL_COLUMNS)):
            file = self.logs[name] = open(os.path.join(self.dir, name + ".csv"), "r+" if self.checkpoint else "w",
                                          newline="", buffering=1)  # line-buffered: each row is on disk at once
            if self.checkpoint:  # rows written after the checkpoint are cut off
                file.seek(file.truncate(self.checkpoint["log_sizes"][name]))
            else:
                csv.writer(file).writerow(columns)
        return [csv.writer(file) for file in self.logs.values()]  # episodes, updates, evals

    def save_checkpoint(self, state, env, **parts):
        """parts: the nets and the optimizer, each saved by its state_dict()."""
        torch.save({"agent": AGENT, "args": dataclasses.asdict(self.args), "state": vars(state),
                    "log_sizes": {name: file.tell() for name, file in self.logs.items()},
                    "torch_rng": torch.get_rng_state(), "env": pickle.dumps(env),  # mid-episode, np_random too
                    **{name: part.state_dict() for name, part in parts.items()}}, self.path + ".tmp")
        os.replace(self.path + ".tmp", self.path)  # a kill mid-save never leaves a broken checkpoint

    def load_checkpoint(self, **parts):
        """Resume: each part's state_dict and torch's RNG put back in place; returns (loop state, env)."""
        for name, part in parts.items():
            part.load_state_dict(self.checkpoint[name])
        torch.set_rng_state(self.checkpoint["torch_rng"])
        return LoopState(**self.checkpoint["state"]), pickle.loads(self.checkpoint["env"])

    @contextlib.contextmanager
    def stop_signals(self):
        """Ctrl-C or SIGTERM: stop after the current step (yields the signals received), a second one at once."""
        received = []
        def on_signal(signum, frame):
            if received:
                raise SystemExit(128 + signum)
            received.append(signum)
        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield received
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)

    def finish(self, state, stopped_by):
        """Close the logs. Stopped: exit 128 + signal (130 Ctrl-C, 143 SIGTERM); finished: write final.json."""
        for file in self.logs.values():
            file.close()
        if stopped_by:
            print(f"interrupted: checkpoint at step {state.global_step} in {self.dir}; continue with --resume",
                  file=sys.stderr)
            raise SystemExit(128 + stopped_by[0])
        final = dict(total_steps=state.global_step, updates=state.update, gamma1=state.gamma1, gamma2=state.gamma2,
                     met_update=state.met_update, met_step=state.met_step, wall_time_s=round(state.wall_time, 2))
        with open(os.path.join(self.dir, "final.json"), "w") as f:
            json.dump(final, f, indent=2)
        return final


# ---- training: Algorithm A2 ---------------------------------------------------------------------
def evaluate(actor, args):
    """evals.csv's rows of eval_episodes greedy episodes (tanh of the mean action), episode k in a fresh env seeded
    seed + EVAL_SEED + k, cut at eval_max_steps or the time limit if shorter; draws no random number of training."""
    limits = [args.eval_max_steps, args.max_episode_steps, gym.spec(args.env_id).max_episode_steps]
    env, rows = make_env(dataclasses.replace(args, max_episode_steps=min(x for x in limits if x))), []
    for k in range(args.eval_episodes):
        obs, ret, length, goal, done = env.reset(seed=args.seed + EVAL_SEED + k)[0], 0.0, 0, False, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(actor.act(obs, deterministic=True))  # tanh(mean)
            ret, length, goal = ret + float(reward), length + 1, goal or bool(info.get("goal_reached", False))
            done = terminated or truncated
        arm = [int(goal), int(info["collision"]), info["paths"]] if "paths" in info else [""] * 3  # as episodes.csv
        rows.append([k, f"{ret:.6g}", *arm, length, bool(truncated and not terminated)])  # capped: cut by the limit
    env.close()
    return rows


def train(args):
    """Algorithm A2 (adaptive), or SAC with a fixed or Eq. 23 discount; returns final.json's summary."""
    run = RunFolder(args)
    args, mode = run.args, parse_gamma(run.args.gamma)
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")  # --device cuda: deterministic cuBLAS (read by it only)
    env = make_env(args)
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low.astype(np.float32), env.action_space.high.astype(np.float32)
    hidden = [int(h) for h in args.hidden.split(",")]
    n_sets, n_q = (2 if mode == "adaptive" else 1), (2 if args.twin_q else 1)  # critic sets, Q nets per set
    # A2 lines 2 and 1: the networks phi, psi_i, theta_i (a critic set per discount), then the discounts
    actor = Actor(n_obs, n_act, hidden, low, high).to(args.device)  # initialised on the CPU, then moved
    qf = Critics(n_sets * n_q, n_obs + n_act, hidden).to(args.device)  # Q_theta_i, n_q per set
    vf = Critics(n_sets, n_obs, hidden).to(args.device)  # V_psi_i
    vf_target = copy.deepcopy(vf).requires_grad_(False)  # V'_psi_i, Polyak-averaged
    nets = {"actor": actor, "qf": qf, "vf": vf, "vf_target": vf_target}
    # One fused Adam: the losses touch disjoint parameters (Eq. 21 reads Q detached), one backward: SAC's joint update
    optimizer = torch.optim.Adam([{"params": actor.parameters(), "lr": args.policy_lr},
                                  {"params": [*qf.parameters(), *vf.parameters()], "lr": args.q_lr}], fused=True)
    if run.checkpoint:
        state, env = run.load_checkpoint(**nets, optimizer=optimizer)
    else:
        gamma1 = args.gamma1_init if mode in ("adaptive", "increasing") else mode
        state = LoopState(gamma1=gamma1, gamma2=args.gamma2_init if mode == "adaptive" else gamma1,
                          np_rng=np.random.default_rng(args.seed), obs=env.reset(seed=args.seed)[0],
                          replay=np.zeros((args.buffer_size, 2 * n_obs + n_act + 2), np.float32))
    episodes_csv, updates_csv, evals_csv = run.open_logs()
    gammas = torch.tensor([[state.gamma1], [state.gamma2]][:1 if state.met_update else n_sets], device=args.device)
    bar = tqdm(total=args.total_steps, initial=state.global_step, unit="step", disable=not args.progress, mininterval=1)
    t_log = t_checkpoint = time.monotonic()
    # the run's training time: the clocks' time since these origins, which each evaluation moves past itself
    step_log, wall_origin, cpu_origin = state.global_step, t_log - state.wall_time, time.process_time() - state.cpu_time
    with run.stop_signals() as stopped_by:
        while state.global_step < args.total_steps and not stopped_by:
            state.global_step = step = state.global_step + 1
            # ---- act (uniform-random until learning starts), store the transition in the replay memory D (5.2) ----
            warmup = step <= args.learning_starts
            action = state.np_rng.uniform(low, high).astype(np.float32) if warmup else actor.act(state.obs)
            next_obs, reward, terminated, truncated, info = env.step(action)
            # the replay memory, row (step - 1) mod size; next_obs is the true final obs, also when truncated
            transition = [state.obs, action, [reward, terminated], next_obs]
            state.replay[(step - 1) % args.buffer_size] = np.concatenate(transition)
            state.ep_return, state.ep_length = state.ep_return + float(reward), state.ep_length + 1
            state.ep_goal, state.obs = state.ep_goal or bool(info.get("goal_reached", False)), next_obs
            if terminated or truncated:
                state.recent.append((state.ep_goal, info.get("paths", np.nan)))  # Table 3 and 4 measures
                arm = [int(state.ep_goal), int(info["collision"]), info["paths"]] if "paths" in info else [""] * 3
                episodes_csv.writerow([step, f"{state.ep_return:.6g}", state.ep_length, *arm])  # arm columns or empty
                state.ep_return, state.ep_length, state.ep_goal, state.obs = 0.0, 0, False, env.reset()[0]
            if step > args.learning_starts:
                state.update += 1
                k = len(gammas)  # critic sets still training: 2 until gamma1 meets gamma2
                # ---- A2 line 4: sample M = batch_size transitions from D, uniformly ----
                rows = state.np_rng.integers(0, min(step, args.buffer_size), args.batch_size)
                batch = torch.from_numpy(state.replay[rows]).to(args.device)
                b_obs, b_act, b_rew, b_term, b_next = batch.split([n_obs, n_act, 1, 1, n_obs], dim=1)
                b_rew, b_term = b_rew.squeeze(1), b_term.squeeze(1)
                a_pi, logp_pi, mean, log_std = actor.sample(b_obs)  # one sample serves Eq. 19 and Eq. 21
                v_next = vf_target(b_next, k)
                q = qf(torch.cat([b_obs, b_act], 1), k * n_q).view(k, n_q, -1)  # set x twin x batch
                # twin Q (Haarnoja et al. 2018): a departure, the min of two Q nets wherever Q is used (README)
                q_pi = qf(torch.cat([b_obs, a_pi], 1), k * n_q, detach=True).view(k, n_q, -1).min(1).values
                v = vf(b_obs, k)
                with torch.no_grad():  # Eq. 13's delta: (r + gamma1 V_psi1(s') - V_psi1(s))^2, over the interval
                    td_target = soft_q_target(b_rew, b_term, vf(b_next, 1)[0], gammas[0])
                    state.delta_sum += (td_target - v[0]).pow(2).mean().item()
                adapt_now = state.update % args.adapt_every == 0  # once per "epoch" of the paper
                if adapt_now:
                    delta, state.delta_sum = state.delta_sum / args.adapt_every, 0.0
                    adv_gammas = [state.gamma1, state.gamma2 if k == 2 else ""]  # before this step
                    # ---- A2 line 5: A(gamma_i) = Q_theta_i - alpha log pi - V_psi_i on the batch (Eq. 22) ----
                    with torch.no_grad():
                        logp_b = actor.log_prob(mean, log_std, action=b_act)  # log pi of the batch's actions
                        adv_means = (q.min(1).values - args.alpha * logp_b - v).mean(1).tolist()
                    # ---- A2 lines 6-12: move the discounts before this step trains with them ----
                    sigma, state.delta_prev = correction(state.delta_prev, delta), delta  # Eq. 13
                    if mode == "increasing":
                        state.gamma1 = state.gamma2 = increase_discount(state.gamma1, args.gamma2_init)  # Eq. 23
                    elif k == 2:
                        state.gamma1, state.gamma2 = adapt_discounts(state.gamma1, state.gamma2, *adv_means,
                                                                     sigma, args.c)  # Eq. 12
                    gammas = torch.tensor([[state.gamma1], [state.gamma2]][:k], device=args.device)
                # ---- A2 lines 13-15: one gradient step of Q_theta_i, pi and V_psi_i (Eqs. 19-21) ----
                q_target = soft_q_target(b_rew, b_term, v_next, gammas)  # Eq. 20
                v_target = (q_pi - args.alpha * logp_pi).detach()  # Eq. 19, a ~ pi
                q_loss = 0.5 * (q - q_target[:, None]).pow(2).mean((1, 2))
                v_loss = 0.5 * (v - v_target).pow(2).mean(1)
                policy_loss = (args.alpha * logp_pi - q_pi[0]).mean()  # Eq. 21, Q_theta1 only
                optimizer.zero_grad(set_to_none=True)
                (q_loss.sum() + v_loss.sum() + policy_loss).backward()
                optimizer.step()
                with torch.no_grad():
                    torch._foreach_lerp_(list(vf_target.parameters()), list(vf.parameters()), args.tau)
                if adapt_now:  # ---- log (gamma1, gamma2: after this interval's step) ----
                    now = time.monotonic()
                    sps, t_log, step_log = (step - step_log) / max(now - t_log, 1e-9), now, step
                    pad = [""] * (2 - k)  # set 2's columns stay empty while it does not train
                    values = adv_means + pad + q_loss.tolist() + pad + v_loss.tolist() + pad + [policy_loss.item()]
                    updates_csv.writerow([step, state.update, repr(state.gamma1), repr(state.gamma2), f"{sigma:.6g}",
                                          f"{delta:.6g}", *(repr(g) if g != "" else "" for g in adv_gammas),
                                          *(v if v == "" else f"{v:.6g}" for v in values), f"{sps:.1f}"])
                    if k == 2 and state.gamma1 == state.gamma2:  # met: set 2 is no longer computed or trained
                        state.met_update, state.met_step, gammas = state.update, step, gammas[:1]
                        tqdm.write(f"gamma1 met gamma2 at {state.gamma1:.4f} (step {step}); set 2 stops training")
                    goals, paths = zip(*state.recent) if state.recent else ([np.nan], [np.nan])
                    bar.set_postfix(sps=f"{sps:.0f}", gamma1=f"{state.gamma1:.3f}", refresh=False,
                                    success=f"{np.mean(goals):.2f}", paths=f"{np.mean(paths):.2f}")
            bar.update(1)
            if args.eval_every and (step % args.eval_every == 0 or step == args.total_steps):  # greedy episodes
                t_eval, state.cpu_time = time.monotonic(), time.process_time() - cpu_origin  # train_cpu_s
                evals_csv.writerows([step, *row, round(state.cpu_time, 1)] for row in evaluate(actor, args))
                dt = time.monotonic() - t_eval  # evaluations are not training time
                wall_origin, t_log, cpu_origin = wall_origin + dt, t_log + dt, time.process_time() - state.cpu_time
            if stopped_by or step == args.total_steps or time.monotonic() - t_checkpoint > 60 * args.checkpoint_minutes:
                state.wall_time, state.cpu_time = time.monotonic() - wall_origin, time.process_time() - cpu_origin
                run.save_checkpoint(state, env, **nets, optimizer=optimizer)
                t_checkpoint = time.monotonic()
    bar.close()
    env.close()
    return run.finish(state, stopped_by)


def main(argv=None):
    try:
        return train(parse_args(argv))
    except UserError as e:
        print(f"{AGENT}.py: error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C before the loop (in it, a second one stops at once: stop_signals)
        sys.exit(130)


if __name__ == "__main__":
    main()
