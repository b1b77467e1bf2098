"""PPO with two critics and the adaptive discount factor (Kim et al., Sensors 2022, Algorithm A1).

    python ppo_adg.py --gamma adaptive --seed 1          # Algorithm A1 on Tetris-v0
    python ppo_adg.py --gamma 0.9 --env-id CartPole-v1 --num-envs 4 --num-minibatches 4   # plain PPO, fixed gamma
    python ppo_adg.py --gamma increasing                 # the Eq. 23 baseline

CleanRL-style: arguments, equations, networks, envs, run folder, then Algorithm A1's loop; `python play.py RUN` watches.
"""
import argparse
import contextlib
import csv
import dataclasses
import functools
import json
import math
import os
import signal
import sys
import time
import typing

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from tqdm import tqdm

AGENT = "ppo_adg"
RESUME_OVERRIDES = ("total_steps", "checkpoint_minutes", "progress", "torch_threads", "device")  # --resume may change


def arg(default, help):
    return dataclasses.field(default=default, metadata={"help": help})


@dataclasses.dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A1), 'increasing' (Eq. 23) or a fixed discount in (0, 1)")
    seed: int = arg(1, "seed of torch, numpy and the envs")
    env_id: str = arg("Tetris-v0", "Gymnasium id with a Discrete action space")
    total_steps: int | None = arg(2_000_000, "env steps over all envs, rounded up to whole updates (resume: the run's)")
    num_envs: int = arg(64, "parallel envs (the paper's parallel agents)")
    num_steps: int = arg(128, "rollout length per env and update (T of Eq. 18)")
    lr: float = arg(1e-3, "Adam learning rate (actor and critics)")
    update_epochs: int = arg(4, "passes over each rollout")
    num_minibatches: int = arg(16, "minibatches per pass")
    clip_coef: float = arg(0.2, "PPO clip epsilon of Eq. 16")
    ent_coef: float = arg(0.01, "entropy bonus")
    vf_coef: float = arg(0.5, "weight of the critic losses")
    max_grad_norm: float = arg(0.5, "gradient-norm clip, per network")
    gae_lambda: float = arg(1.0, "1.0 is Eq. 18 exactly; < 1 uses GAE(lambda)")
    critic_target: str = arg("td", "'td': Eq. 17's r + gamma_i V(s'); 'mc' (ablation): A1 line 5's G_t(gamma_i)")
    net: str = arg("auto", "'columns' (Tetris: Conv1d across the board's columns), 'mlp', 'auto': columns on Tetris")
    hidden: str = arg("64,64", "channels (columns) or hidden layer sizes (mlp) of the actor and of each critic")
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: the start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: the cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)")
    max_episode_steps: int | None = arg(None, "time limit per game/episode (None: the env's; Tetris has none)")
    eval_every: int = arg(1_000_000, "env steps between greedy evaluations (0: none)")
    eval_episodes: int = arg(50, "games (episodes) per evaluation, on boards seeded apart from training")
    eval_max_steps: int = arg(10_000, "cap on an evaluation game's length")
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, SIGTERM and the end)")
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)")
    device: str = arg("cpu", "'cpu', or 'cuda' for a GPU (results differ from cpu's in the last digits)")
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
    for name, choices in (("critic_target", "td mc"), ("net", "auto columns mlp"), ("device", "cpu cuda")):
        if getattr(args, name) not in choices.split():
            raise UserError(f"--{name.replace('_', '-')} must be one of {choices}, got {getattr(args, name)!r}")
    if args.device == "cuda" and not torch.cuda.is_available():
        raise UserError(f"--device cuda: torch sees no CUDA device (this torch is {torch.__version__})")
    if not all(h.strip().isdigit() and int(h) > 0 for h in str(args.hidden).split(",")):
        raise UserError(f"--hidden must be comma-separated positive integers like 64,64, got {args.hidden!r}")
    if args.total_steps is None and not args.resume:
        raise UserError("--total-steps must be given for a new run")
    for name in ("total_steps num_envs num_steps update_epochs num_minibatches max_episode_steps lr clip_coef vf_coef "
                 "max_grad_norm c eval_episodes eval_max_steps checkpoint_minutes torch_threads").split():
        value = getattr(args, name)
        if value is not None and not 0 < value < math.inf:  # also for nan; None: the env's limit, the run's budget
            raise UserError(f"--{name.replace('_', '-')} must be > 0, got {value}")
    if (args.num_envs * args.num_steps) % args.num_minibatches:
        raise UserError("--num-envs * --num-steps must be divisible by --num-minibatches")
    if not (args.ent_coef >= 0 and args.eval_every >= 0 and 0 <= args.gae_lambda <= 1):
        raise UserError("need --ent-coef >= 0, --eval-every >= 0 and 0 <= --gae-lambda <= 1")
    if not 0 < args.gamma1_init <= args.gamma2_init < 1:
        raise UserError("need 0 < --gamma1-init <= --gamma2-init < 1")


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


# ---- the adaptive discount factor: Eq. 12, 13, 23 and the advantage of Eq. 18 ----------------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t damps Eq. 12's step while the TD error moves a lot;
    delta: batch mean of critic 1's squared one-step TD errors before the update, floored at eps; sigma = 1 at first."""
    return 1.0 if delta_prev is None else 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12: by c / sigma, move gamma1 up if mean A(gamma1) < mean A(gamma2), gamma2 down if greater; nothing if
    the means are equal or gamma1 == gamma2. A step stops at the other discount: they meet, adaptation is over."""
    if gamma1 >= gamma2 or adv1_mean == adv2_mean:
        return gamma1, gamma2
    if adv1_mean < adv2_mean:
        return min(gamma1 + c / sigma, gamma2), gamma2
    return gamma1, max(gamma2 - c / sigma, gamma1)


def increase_discount(gamma, final=0.99):
    """Eq. 23, the 'progressively increasing' baseline: gamma_{k+1} = 1 - 0.98 (1 - gamma_k) <= final."""
    return min(1.0 - 0.98 * (1.0 - gamma), final)


def advantages(rewards, values, last_value, terminated, gamma, lam=1.0):
    """Eq. 18 on a (T, N) rollout: A_t(gamma) = r_{t+1} + ... + gamma^{T-1-t} V(s_T) - V(s_t), last_value (N,) = V(s_T),
    as float64. terminated[t, n]: step t ended env n's game, no bootstrap across it (train() also marks time-limit cuts,
    gamma V(final obs) added to their reward). lam = 1: Eq. 18; lam < 1: GAE(lambda), lam = 0 the one-step TD error."""
    rewards, values = np.asarray(rewards, np.float64), np.asarray(values, np.float64)
    notdone, adv = 1.0 - np.asarray(terminated, np.float64), np.zeros_like(values)
    next_value, running = np.asarray(last_value, np.float64), 0.0
    for t in reversed(range(len(rewards))):
        td = rewards[t] + gamma * notdone[t] * next_value - values[t]
        running = td + gamma * lam * notdone[t] * running
        adv[t], next_value = running, values[t]
    return adv


def mlp(in_dim, hidden, out_dim, out_gain):
    linears = [nn.Linear(a, b) for a, b in zip([in_dim, *hidden], [*hidden, out_dim])]
    for linear in linears:  # CleanRL's init
        nn.init.orthogonal_(linear.weight, out_gain if linear is linears[-1] else np.sqrt(2))
        nn.init.zeros_(linear.bias)
    hidden_layers = [m for linear in linears[:-1] for m in (linear, nn.Tanh())]  # each hidden layer, then its tanh
    return nn.Sequential(nn.Flatten(), *hidden_layers, linears[-1])


class ColumnNet(nn.Module):
    """Tetris's (2, rows, cols) images: Conv1d layers (kernel 3, ReLU, `widths`) across columns, a column's cells its
    channels, the piece's features added to each column's first; actor: slot s's 4 rotations from columns s, s + 1."""

    def __init__(self, obs_shape, widths, out_dim, out_gain):
        super().__init__()
        _, rows, cols = obs_shape
        self.board, self.piece = nn.Conv1d(rows, widths[0], 3, padding=1), nn.Linear(rows * cols, widths[0])
        convs = [nn.Conv1d(a, b, 3, padding=1) for a, b in zip(widths, widths[1:])]
        self.body = nn.Sequential(*[m for conv in convs for m in (conv, nn.ReLU())])
        self.head = nn.Conv1d(widths[-1], 4, 2) if out_dim > 1 else nn.Linear(widths[-1] * cols, 1)
        for layer in self.modules():  # CleanRL's init, as mlp()
            if isinstance(layer, (nn.Linear, nn.Conv1d)):
                nn.init.orthogonal_(layer.weight, out_gain if layer is self.head else np.sqrt(2))
                nn.init.zeros_(layer.bias)

    def forward(self, x):  # (B, 2, rows, cols) -> (B, 36) logits (9 * rotation + slot, as tetris.py) or (B, 1) values
        h = self.body(torch.relu(self.board(x[:, 0]) + self.piece(x[:, 1].flatten(1))[:, :, None]))
        return self.head(h).flatten(1) if isinstance(self.head, nn.Conv1d) else self.head(h.flatten(1))


def make_net(args, obs_shape, out_dim):
    """The actor (out_dim = number of actions; CleanRL's near-uniform first policy) or a critic (out_dim = 1)."""
    hidden, out_gain = [int(h) for h in args.hidden.split(",")], 1.0 if out_dim == 1 else 0.01
    if args.net == "mlp" or (args.net == "auto" and args.env_id != "Tetris-v0"):
        return mlp(int(np.prod(obs_shape)), hidden, out_dim, out_gain)
    if len(obs_shape) != 3 or obs_shape[0] != 2 or out_dim not in (1, 4 * (obs_shape[2] - 1)):
        raise UserError(f"--net columns needs Tetris-v0's observation and actions, not {obs_shape} and {out_dim}")
    return ColumnNet(obs_shape, hidden, out_dim, out_gain)


def make_envs(env_id, num_envs, max_episode_steps=None):
    """Tetris-v0: its batched vector env; any other id: a SyncVectorEnv that, like it, autoresets in the same
    step (the obs after a game over is the next game's, its last in info["final_obs"]). Both pickle whole."""
    if env_id == "Tetris-v0":
        import tetris
        return tetris.TetrisVectorEnv(num_envs, max_episode_steps)
    if env_id not in gym.registry:
        raise UserError(f"--env-id: no registered Gymnasium env {env_id!r}")
    make_env = functools.partial(gym.make, env_id, max_episode_steps=max_episode_steps)  # None: the env's own limit
    envs = gym.vector.SyncVectorEnv([make_env] * num_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        envs.close()
        raise UserError(f"ppo_adg.py needs a Discrete action space, {env_id} has {envs.single_action_space}")
    return envs


# ---- run management: folder, logs, checkpoints, signals, final.json ------------------------------
EPISODE_COLUMNS = ["global_step", "episode_return", "lines", "length"]
UPDATE_COLUMNS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv_gamma1", "adv_gamma2",
                  "adv1_mean", "adv2_mean", "policy_loss", "value_loss1", "value_loss2", "entropy", "approx_kl", "sps"]
EVAL_COLUMNS = ["global_step", "episode", "episode_return", "lines", "length", "capped", "train_cpu_s"]
EVAL_SEED = 1_000_000  # evaluation game k is seeded seed + EVAL_SEED + k: never a training board


@dataclasses.dataclass
class LoopState:
    """Everything the training loop carries from one update to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    np_rng: np.random.Generator  # minibatch order
    next_obs: np.ndarray
    episode: np.ndarray  # (N, 3): return, lines and length of each env's game in progress
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    met_update: int | None = None  # the update at which gamma1 met gamma2
    met_step: int | None = None
    update: int = 0
    global_step: int = 0
    wall_time: float = 0.0  # seconds spent training, over all sessions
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

    def save_checkpoint(self, state, envs, **parts):
        """parts: the nets and the optimizer, each saved by its state_dict(); the envs pickle whole, mid-game."""
        torch.save({"agent": AGENT, "args": dataclasses.asdict(self.args), "state": vars(state), "envs": envs,
                    "log_sizes": {name: file.tell() for name, file in self.logs.items()},
                    "torch_rng": torch.get_rng_state(), **{name: part.state_dict() for name, part in parts.items()}},
                   self.path + ".tmp")
        os.replace(self.path + ".tmp", self.path)  # a kill mid-save never leaves a broken checkpoint

    def load_checkpoint(self, **parts):
        """Resume: each part's state_dict and torch's RNG put back in place; returns the loop state."""
        for name, part in parts.items():
            part.load_state_dict(self.checkpoint[name])
        torch.set_rng_state(self.checkpoint["torch_rng"])
        return LoopState(**self.checkpoint["state"])

    @contextlib.contextmanager
    def stop_signals(self):
        """Ctrl-C or SIGTERM: stop after the current update (yields the signals received), a second one at once."""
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


# ---- training: Algorithm A1 ---------------------------------------------------------------------
def ppo_update(actor, critics, optimizer, rollout, np_rng, args):
    """A1 line 15: update_epochs passes of minibatch PPO on a rollout (obs, actions, log-probs, A(gamma1), [critic
    targets]), minimising Eq. 16's clipped loss - entropy bonus + critic squared errors; returns the losses' means."""
    b_obs, b_act, b_logp, b_adv, b_targets = rollout
    batch_size, mb_size, losses = len(b_act), len(b_act) // args.num_minibatches, []
    for _epoch in range(args.update_epochs):
        perm = torch.as_tensor(np_rng.permutation(batch_size), device=b_act.device)
        for idx in perm.split(mb_size):
            obs = b_obs[idx]
            logp_all = torch.log_softmax(actor(obs), -1)
            logratio = logp_all.gather(1, b_act[idx, None]).squeeze(1) - b_logp[idx]
            ratio = logratio.exp()
            entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
            adv = (b_adv[idx] - b_adv[idx].mean()) / (b_adv[idx].std() + 1e-8)  # normalised per minibatch
            policy_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
            value_losses = [0.5 * ((c(obs).squeeze(-1) - g[idx]) ** 2).mean() for c, g in zip(critics, b_targets)]
            loss = policy_loss - args.ent_coef * entropy + args.vf_coef * sum(value_losses)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            for net in [actor] + critics:
                nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
            optimizer.step()
            approx_kl = ((ratio - 1) - logratio).mean()  # Schulman's k3 estimator
            losses.append([t.item() for t in (policy_loss, *value_losses, entropy, approx_kl)])
    means = np.mean(losses, axis=0).tolist()  # updates.csv's policy_loss, value_loss1, value_loss2, entropy, approx_kl
    return means if len(critics) == 2 else means[:2] + [""] + means[2:]  # "": no critic 2 (any more)


def add_step(episode, reward, done, info):
    """Add a vector step to `episode`, each env's (return, lines, length) so far (lines: Tetris's info["lines"], from
    final_info on a game's last step, where autoreset zeroes it); returns [(env, row)] of the ended games, zeroed."""
    lines, final = info.get("lines", np.zeros(len(done), np.int64)), info.get("final_info", {})
    lines = np.where(done, final["lines"], lines) if "lines" in final else lines
    episode += np.stack([reward, lines, np.ones(len(done))], axis=1)
    ended = [(i, (float(episode[i, 0]), int(episode[i, 1]), int(episode[i, 2]))) for i in np.flatnonzero(done)]
    episode[done] = 0.0
    return ended


@torch.no_grad()
def evaluate(actor, args):
    """(return, lines, length, capped) of eval_episodes greedy games, one per env, on boards seeded apart from training,
    cut at eval_max_steps (or --max-episode-steps or the env's limit, if shorter); uses none of training's RNGs."""
    limits = [args.eval_max_steps, args.max_episode_steps, gym.spec(args.env_id).max_episode_steps]
    with contextlib.closing(make_envs(args.env_id, args.eval_episodes, min(x for x in limits if x))) as envs:
        obs, episode, games = envs.reset(seed=args.seed + EVAL_SEED)[0], np.zeros((args.eval_episodes, 3)), {}
        while len(games) < args.eval_episodes:
            action = actor(torch.as_tensor(obs, dtype=torch.float32, device=args.device)).argmax(-1).cpu().numpy()
            obs, reward, terminated, truncated, info = envs.step(action)
            for i, game in add_step(episode, reward, terminated | truncated, info):
                games.setdefault(i, (*game, bool(truncated[i] and not terminated[i])))  # only its first game counts
    return [games[i] for i in range(args.eval_episodes)]


def train(args):
    """Algorithm A1 (adaptive), or PPO with a fixed or Eq. 23 discount; returns final.json's summary."""
    run = RunFolder(args)
    args, mode = run.args, parse_gamma(run.args.gamma)
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")  # deterministic cuBLAS, on a GPU
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    T, N = args.num_steps, args.num_envs
    num_updates = math.ceil(args.total_steps / (T * N))
    envs = run.checkpoint["envs"] if run.checkpoint else make_envs(args.env_id, N, args.max_episode_steps)
    obs_shape, n_actions = envs.single_observation_space.shape, envs.single_action_space.n
    # A1 lines 2 and 1: the networks phi, psi1 (and psi2 while adaptive), then the discounts (in LoopState)
    nets = {name: make_net(args, obs_shape, n_actions if name == "actor" else 1).to(args.device)
            for name in ["actor", "critic1", "critic2"][:3 if mode == "adaptive" else 2]}
    actor, critic1, critic2 = nets["actor"], nets["critic1"], nets.get("critic2")
    optimizer = torch.optim.Adam([p for n in nets.values() for p in n.parameters()], lr=args.lr, eps=1e-5, fused=True)
    if run.checkpoint:
        state = run.load_checkpoint(**nets, optimizer=optimizer)
    else:
        gamma1 = args.gamma1_init if mode in ("adaptive", "increasing") else mode
        state = LoopState(gamma1=gamma1, gamma2=args.gamma2_init if mode == "adaptive" else gamma1,
                          np_rng=np.random.default_rng(args.seed), next_obs=envs.reset(seed=args.seed)[0],
                          episode=np.zeros((N, 3)))
    episodes_csv, updates_csv, evals_csv = run.open_logs()
    obs_buf, act_buf = np.zeros((T, N) + obs_shape, envs.single_observation_space.dtype), np.zeros((T, N), np.int64)
    logp_buf, rew_buf, done_buf = np.zeros((T, N), np.float32), np.zeros((T, N)), np.zeros((T, N), bool)
    val_buf, boot_buf = np.zeros((2, T, N), np.float32), np.zeros((2, T, N), np.float32)
    bar = tqdm(total=num_updates * T * N, initial=state.global_step, unit="step", disable=not args.progress)
    saved_at = time.time()
    def value(critic, obs):  # V(obs) of a batch of observations, as a numpy array (called under no_grad)
        return critic(torch.as_tensor(obs, dtype=torch.float32, device=args.device)).squeeze(-1).cpu().numpy()
    with run.stop_signals() as stopped_by:
        while state.update < num_updates and not stopped_by:
            t0, cpu0 = time.time(), time.process_time()
            state.update += 1
            critics = [critic1, critic2] if critic2 and state.met_update is None else [critic1]  # critic 2 until met
            # ---- A1 line 4: roll out the current policy in the N envs ----
            with torch.no_grad():
                for t in range(T):
                    obs_buf[t] = state.next_obs
                    x = torch.as_tensor(state.next_obs, dtype=torch.float32, device=args.device)  # once for all nets
                    logp_all = torch.log_softmax(actor(x), -1)
                    u = torch.rand(N, 1, device=args.device)  # inverse-CDF sampling: a third of multinomial's cost
                    action = (logp_all.exp().cumsum(-1) < u).sum(-1, keepdim=True).clamp_(max=n_actions - 1)
                    logp_buf[t] = logp_all.gather(1, action).squeeze(1).cpu().numpy()
                    val_buf[:len(critics), t] = [value(critic, x) for critic in critics]
                    act_buf[t] = action = action.squeeze(1).cpu().numpy()
                    state.next_obs, reward, terminated, truncated, info = envs.step(action)
                    rew_buf[t], done_buf[t], boot_buf[:, t] = reward, terminated | truncated, 0.0
                    cut = np.flatnonzero(truncated & ~terminated)
                    if len(cut):  # a time limit is not a game over: bootstrap from V(final obs)
                        for i, critic in enumerate(critics):
                            boot_buf[i, t, cut] = value(critic, np.stack(info["final_obs"][cut]))
                    state.global_step += N
                    for _env, game in add_step(state.episode, reward, done_buf[t], info):
                        episodes_csv.writerow([state.global_step, *game])
                last_values = [value(critic, state.next_obs) for critic in critics]
            # ---- A1 lines 5-6: G_t(gamma_i) and A_t(gamma_i), each critic at its own discount ----
            def adv_of(i, gamma, lam=args.gae_lambda):  # Eq. 18 for critic i + 1 (a cut's bootstrap joins its reward)
                return advantages(rew_buf + gamma * boot_buf[i], val_buf[i], last_values[i], done_buf, gamma, lam)
            adv_gammas, adv1_mean, adv2_mean = ["", ""], "", ""  # compared while two critics train
            if len(critics) == 2:  # raw batch means, and the discounts they are measured at
                adv_gammas = [state.gamma1, state.gamma2]
                adv1_mean, adv2_mean = float(adv_of(0, state.gamma1).mean()), float(adv_of(1, state.gamma2).mean())
            # ---- A1 lines 7-13: move the discounts (Eq. 12; Eq. 23 for the increasing baseline) ----
            if mode == "increasing" and state.update > 1:
                state.gamma1 = state.gamma2 = increase_discount(state.gamma1, args.gamma2_init)  # once per epoch
            delta = float(np.mean(adv_of(0, state.gamma1, lam=0.0) ** 2))  # Eq. 13's delta: critic 1's TD error
            sigma, state.delta_prev = correction(state.delta_prev, delta), delta
            if len(critics) == 2:
                state.gamma1, state.gamma2 = adapt_discounts(state.gamma1, state.gamma2, adv1_mean, adv2_mean,
                                                             sigma, args.c)
                if state.gamma1 == state.gamma2:
                    state.met_update, state.met_step = state.update, state.global_step
                    critics = [critic1]  # met: critic 2 is not trained again
            # ---- A1 lines 14-15: PPO on A(gamma1), with the gamma1 just set ----
            adv1 = adv_of(0, state.gamma1)
            # Eq. 17: each critic regresses on r + gamma_i V_psi_i(s') at its gamma_i as just set (lam = 0:
            # no bootstrap past a game over, V(final obs) past a time-limit cut); 'mc': on G_t(gamma_i).
            lam = 0.0 if args.critic_target == "td" else args.gae_lambda
            def flat(a, dtype=torch.float32):  # (T, N, ...) -> (T * N, ...) on the device
                return torch.as_tensor(a.reshape((T * N,) + a.shape[2:]), dtype=dtype, device=args.device)
            targets = [flat(adv_of(i, (state.gamma1, state.gamma2)[i], lam) + val_buf[i]) for i in range(len(critics))]
            rollout = [flat(obs_buf), flat(act_buf, torch.int64), flat(logp_buf), flat(adv1), targets]
            losses = ppo_update(actor, critics, optimizer, rollout, state.np_rng, args)
            # ---- log (gamma1, gamma2: after this update's step), evaluate, checkpoint ----
            dt = time.time() - t0
            state.wall_time, state.cpu_time = state.wall_time + dt, state.cpu_time + time.process_time() - cpu0
            updates_csv.writerow([state.global_step, state.update, state.gamma1, state.gamma2, sigma, delta,
                                  *adv_gammas, adv1_mean, adv2_mean, *losses, round(T * N / dt, 1)])
            if args.eval_every and (state.global_step % args.eval_every < T * N or state.update == num_updates):
                games = evaluate(actor, args)
                for game, row in enumerate(games):
                    evals_csv.writerow([state.global_step, game, *row, round(state.cpu_time, 1)])
                bar.set_postfix_str(f"greedy lines {np.mean([g[1] for g in games]):.2f}", refresh=False)
            bar.set_description(f"sps {T * N / dt:.0f} gamma1 {state.gamma1:.4f}", refresh=False)
            bar.update(T * N)
            if stopped_by or state.update == num_updates or time.time() > saved_at + 60 * args.checkpoint_minutes:
                run.save_checkpoint(state, envs, **nets, optimizer=optimizer)
                saved_at = time.time()
    bar.close()
    envs.close()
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
