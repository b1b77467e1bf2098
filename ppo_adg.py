"""PPO with two critics and the adaptive discount factor (Kim et al., Sensors 2022, Algorithm A1).

    python ppo_adg.py --gamma adaptive --seed 1          # Algorithm A1 on Tetris-v0
    python ppo_adg.py --gamma 0.9 --env-id CartPole-v1   # plain PPO with a fixed discount
    python ppo_adg.py --gamma increasing                 # the Eq. 23 baseline

CleanRL-style: arguments, the four equations, networks, env factory, run management, then the loop in
Algorithm A1's order. Writes runs/<env>__<mode>__s<seed>/; `python play.py RUN` watches a run.
"""
import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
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
from tqdm import tqdm

AGENT = "ppo_adg"
RESUME_OVERRIDES = ("total_steps", "checkpoint_minutes", "progress", "torch_threads")  # a --resume may change


def arg(default, help):
    return field(default=default, metadata={"help": help})


@dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A1), 'increasing' (Eq. 23) or a fixed discount in (0, 1)")
    seed: int = arg(1, "seed of torch, numpy and the envs")
    env_id: str = arg("Tetris-v0", "Gymnasium id with a Discrete action space")
    total_steps: int | None = arg(3_000_000, "env steps over all envs, rounded up to whole updates (resume: the run's)")
    num_envs: int = arg(16, "parallel envs (the paper's parallel agents)")
    num_steps: int = arg(128, "rollout length per env and update (T of Eq. 18)")
    lr: float = arg(1e-3, "Adam learning rate (actor and critics)")
    update_epochs: int = arg(4, "passes over each rollout")
    num_minibatches: int = arg(4, "minibatches per pass")
    clip_coef: float = arg(0.2, "PPO clip epsilon of Eq. 16")
    ent_coef: float = arg(0.01, "entropy bonus")
    vf_coef: float = arg(0.5, "weight of the critic losses")
    max_grad_norm: float = arg(0.5, "gradient-norm clip, per network")
    gae_lambda: float = arg(1.0, "1.0 is Eq. 18 exactly; < 1 uses GAE(lambda)")
    critic_target: str = arg("td", "'td': Eq. 17's r + gamma_i V(s'); 'mc' (ablation): A1 line 5's G_t(gamma_i), or "
                             "the lambda-return with --gae-lambda < 1")
    norm_adv: bool = arg(True, "normalise A(gamma1) per minibatch for the policy loss")
    hidden: str = arg("128,128", "hidden layer sizes of the actor and of each critic, comma-separated")
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: the start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: the cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)")
    max_episode_steps: int | None = arg(None, "time limit per game/episode (None: the env's; Tetris has none)")
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, SIGTERM and the end)")
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)")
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
    if args.critic_target not in ("td", "mc"):
        raise UserError(f"--critic-target must be 'td' or 'mc', got {args.critic_target!r}")
    if not all(h.strip().isdigit() and int(h) > 0 for h in str(args.hidden).split(",")):
        raise UserError(f"--hidden must be comma-separated positive integers like 128,128, got {args.hidden!r}")
    if args.total_steps is None and not args.resume:
        raise UserError("--total-steps must be given for a new run")
    for name in ("total_steps", "num_envs", "num_steps", "update_epochs", "num_minibatches", "max_episode_steps",
                 "torch_threads", "lr", "clip_coef", "vf_coef", "max_grad_norm", "c", "checkpoint_minutes"):
        value = getattr(args, name)
        if value is not None and not 0 < value < math.inf:  # also for nan; None: the env's limit, the run's budget
            raise UserError(f"--{name.replace('_', '-')} must be > 0, got {value}")
    if (args.num_envs * args.num_steps) % args.num_minibatches:
        raise UserError("--num-envs * --num-steps must be divisible by --num-minibatches")
    if not (args.ent_coef >= 0 and 0 <= args.gae_lambda <= 1 and 0 < args.gamma1_init <= args.gamma2_init < 1):
        raise UserError("need --ent-coef >= 0, 0 <= --gae-lambda <= 1 and 0 < --gamma1-init <= --gamma2-init < 1")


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
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t, which damps the step of Eq. 12 while
    the critic's TD error still moves a lot. sigma = 1 on the first update (delta_prev is None);
    delta is floored at eps so sigma stays finite as delta -> 0. Here delta is the batch mean of
    critic 1's squared one-step TD errors on the rollout, measured before the update."""
    if delta_prev is None:
        return 1.0
    return 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12: move gamma1 up when mean A(gamma1) < mean A(gamma2), move gamma2 down when it is
    greater, by c / sigma; do nothing when the means are equal or gamma1 == gamma2. A step that
    would cross the other discount stops at it, so the two meet and adaptation is over for good."""
    if gamma1 >= gamma2 or adv1_mean == adv2_mean:
        return gamma1, gamma2
    step = c / sigma
    if adv1_mean < adv2_mean:
        return min(gamma1 + step, gamma2), gamma2
    return gamma1, max(gamma2 - step, gamma1)


def increase_discount(gamma, final=0.99):
    """Eq. 23, the 'progressively increasing' baseline: gamma_{k+1} = 1 - 0.98 (1 - gamma_k) <= final."""
    return min(1.0 - 0.98 * (1.0 - gamma), final)


def advantages(rewards, values, last_value, terminated, gamma, lam=1.0):
    """Eq. 18 on a (T, N) rollout: A_t(gamma) = r_{t+1} + ... + gamma^{T-1-t} V(s_T) - V(s_t).
    terminated[t, n]: step t ended env n's game, so nothing is bootstrapped across it (the training
    loop also passes time-limit cuts here, with gamma * V(final obs) already added to their reward).
    last_value (N,): V(s_T), the state after the rollout. lam = 1 is Eq. 18 exactly; lam < 1 is
    GAE(lambda), lam = 0 the one-step TD error. Returns a float64 (T, N) array."""
    rewards, values = np.asarray(rewards, np.float64), np.asarray(values, np.float64)
    notdone = 1.0 - np.asarray(terminated, np.float64)
    adv = np.zeros_like(values)
    next_value, running = np.asarray(last_value, np.float64), 0.0
    for t in reversed(range(len(rewards))):
        td = rewards[t] + gamma * notdone[t] * next_value - values[t]
        running = td + gamma * lam * notdone[t] * running
        adv[t], next_value = running, values[t]
    return adv


# ---- networks: separate MLPs for the actor and for each critic (the paper's phi, psi1, psi2) ----
def mlp(in_dim, hidden, out_dim, out_gain):
    layers, width = [nn.Flatten()], in_dim
    for h in hidden:
        layers += [nn.Linear(width, h), nn.Tanh()]
        width = h
    layers.append(nn.Linear(width, out_dim))
    for i, layer in enumerate(m for m in layers if isinstance(m, nn.Linear)):  # CleanRL's init
        nn.init.orthogonal_(layer.weight, out_gain if i == len(hidden) else np.sqrt(2))
        nn.init.zeros_(layer.bias)
    return nn.Sequential(*layers)


def value(critic, x):
    return critic(torch.as_tensor(x, dtype=torch.float32)).squeeze(-1)


def make_envs(env_id, num_envs, max_episode_steps=None):
    """Tetris gets its batched vector env; any other id a SyncVectorEnv that, like it, autoresets in
    the same step: the obs after a game over is already the next game's, its last in info["final_obs"]."""
    if env_id.startswith("Tetris"):
        import tetris  # noqa: F401  (registers Tetris-v0)
    if env_id not in gym.registry:
        raise UserError(f"--env-id: no registered Gymnasium env {env_id!r}")
    kwargs = {"max_episode_steps": max_episode_steps} if max_episode_steps else {}
    same_step = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}
    kwargs.update({"vectorization_mode": "vector_entry_point"} if env_id.startswith("Tetris") else
                  {"vectorization_mode": "sync", "vector_kwargs": same_step})
    envs = gym.make_vec(env_id, num_envs, **kwargs)
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        envs.close()
        raise UserError(f"ppo_adg.py needs a Discrete action space, {env_id} has {envs.single_action_space}")
    return envs


# ---- run management: folder, logs, checkpoints, signals, final.json ------------------------------
EPISODE_COLUMNS = ["global_step", "episode_return", "lines", "length"]
UPDATE_COLUMNS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv_gamma1", "adv_gamma2",
                  "adv1_mean", "adv2_mean", "policy_loss", "value_loss1", "value_loss2", "entropy", "approx_kl", "sps"]


@dataclass
class LoopState:
    """Everything the training loop carries from one update to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    np_rng: np.random.Generator  # minibatch order
    next_obs: np.ndarray
    ep_return: np.ndarray  # per env, of the game in progress
    ep_length: np.ndarray
    ep_lines: np.ndarray
    recent: deque = field(default_factory=lambda: deque(maxlen=100))  # (return, lines) of the last games
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    met_update: int | None = None  # the update at which gamma1 met gamma2
    met_step: int | None = None
    update: int = 0
    global_step: int = 0
    wall_time: float = 0.0  # seconds spent training, over all sessions


class RunFolder:
    """The run folder (args.json, episodes.csv, updates.csv, checkpoint.pt, final.json). RunFolder(args)
    checks the arguments and finds the folder: a new run needs a fresh one; a resume loads the
    checkpoint and its arguments but for RESUME_OVERRIDES (total_steps None keeps the run's own)."""

    def __init__(self, args):
        check_args(args)
        gamma = parse_gamma(args.gamma)  # default folder <env>__<adaptive|increasing|fixed<gamma>>__s<seed>
        mode = gamma if isinstance(gamma, str) else f"fixed{gamma!r}"
        self.dir = args.run_dir or os.path.join(args.runs_root, f"{args.env_id}__{mode}__s{args.seed}")
        self.checkpoint, self.logs, path = None, {}, os.path.join(self.dir, "checkpoint.pt")
        if not args.resume and os.path.exists(path):  # logs without a checkpoint: a run cut off, start over
            raise UserError(f"{self.dir} already holds a run: pass --resume, or another --run-dir")
        if args.resume and not os.path.isfile(path):
            raise UserError(f"--resume: no checkpoint at {path}")
        if args.resume:
            self.checkpoint = ck = torch.load(path, weights_only=False)  # our own pickle: load trusted files only
            keys = (vars(Args()).keys(), LoopState.__dataclass_fields__.keys())  # older versions differ
            if not isinstance(ck, dict) or ck.get("agent") != AGENT or (ck["args"].keys(), ck["state"].keys()) != keys:
                raise UserError(f"--resume: {path} is not a checkpoint of this version of {AGENT}.py")
            args = Args(**{**self.checkpoint["args"], **{k: getattr(args, k) for k in RESUME_OVERRIDES
                                                         if getattr(args, k) is not None}})
        self.args = dataclasses.replace(args, run_dir=self.dir)

    def open_logs(self):
        """Make the folder, args.json and the logs (a resume cuts them to their checkpoint size)."""
        os.makedirs(self.dir, exist_ok=True)
        with open(os.path.join(self.dir, "args.json"), "w") as f:
            json.dump(dataclasses.asdict(self.args), f, indent=2)
        with contextlib.suppress(FileNotFoundError):  # unfinished until the loop ends
            os.remove(os.path.join(self.dir, "final.json"))
        for name, columns in (("episodes", EPISODE_COLUMNS), ("updates", UPDATE_COLUMNS)):
            file = self.logs[name] = open(os.path.join(self.dir, name + ".csv"), "r+" if self.checkpoint else "w",
                                          newline="")
            if self.checkpoint:
                file.truncate(self.checkpoint["log_sizes"][name])
                file.seek(self.checkpoint["log_sizes"][name])
            else:
                csv.writer(file).writerow(columns)
        return csv.writer(self.logs["episodes"]), csv.writer(self.logs["updates"])

    def flush_logs(self):
        for file in self.logs.values():
            file.flush()

    def save_checkpoint(self, state, envs, **parts):
        """parts: the nets and the optimizer, each saved by its state_dict()."""
        self.flush_logs()
        path = os.path.join(self.dir, "checkpoint.pt")
        torch.save({"agent": AGENT, "args": dataclasses.asdict(self.args), "state": vars(state),
                    "log_sizes": {name: file.tell() for name, file in self.logs.items()},
                    "torch_rng": torch.get_rng_state(),  # a SyncVectorEnv's factories do not pickle: its envs do
                    "envs": envs.envs if isinstance(envs, gym.vector.SyncVectorEnv) else envs,
                    **{name: part.state_dict() for name, part in parts.items()}}, path + ".tmp")
        os.replace(path + ".tmp", path)  # a kill mid-save never leaves a broken checkpoint

    def load_checkpoint(self, envs, **parts):
        """Resume: each part's state_dict and torch's RNG put back in place; returns (loop state, envs)."""
        for name, part in parts.items():
            part.load_state_dict(self.checkpoint[name])
        torch.set_rng_state(self.checkpoint["torch_rng"])
        if isinstance(envs, gym.vector.SyncVectorEnv):
            envs.envs = self.checkpoint["envs"]
            return LoopState(**self.checkpoint["state"]), envs
        return LoopState(**self.checkpoint["state"]), self.checkpoint["envs"]  # the Tetris vector env, whole

    @contextlib.contextmanager
    def stop_signals(self):
        """Ctrl-C or SIGTERM: stop after the current update (yields the signals received); a second
        one stops at once. The old handlers come back on exit."""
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
        """Close the logs. A stopped run exits 128 + signal number (130 Ctrl-C, 143 SIGTERM); a
        finished one writes final.json and returns it."""
        for file in self.logs.values():
            file.close()
        if stopped_by:
            print(f"interrupted: checkpoint at step {state.global_step} in {self.dir}; continue with --resume",
                  file=sys.stderr)
            raise SystemExit(128 + stopped_by[0])
        final = {"total_steps": state.global_step, "updates": state.update, "gamma1": state.gamma1,
                 "gamma2": state.gamma2, "met_update": state.met_update, "met_step": state.met_step,
                 "wall_time_s": round(state.wall_time, 2)}
        with open(os.path.join(self.dir, "final.json"), "w") as f:
            json.dump(final, f, indent=2)
        return final


# ---- training: Algorithm A1 ---------------------------------------------------------------------
def ppo_update(actor, critics, optimizer, rollout, np_rng, args):
    """A1 line 15: update_epochs passes of minibatch PPO over one rollout (obs, actions, log-probs,
    A(gamma1), [each critic's target]), minimising the clipped policy loss on A(gamma1) (Eq. 16) minus
    the entropy bonus plus each critic's squared error. Returns each loss's mean over the minibatches."""
    b_obs, b_act, b_logp, b_adv, b_targets = rollout
    batch_size, mb_size = len(b_act), len(b_act) // args.num_minibatches
    sums = {"policy_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0}
    for _epoch in range(args.update_epochs):
        perm = torch.as_tensor(np_rng.permutation(batch_size))
        for start in range(0, batch_size, mb_size):
            idx = perm[start:start + mb_size]
            obs = b_obs[idx]
            logp_all = torch.log_softmax(actor(obs), -1)
            logratio = logp_all.gather(1, b_act[idx, None]).squeeze(1) - b_logp[idx]
            ratio = logratio.exp()
            entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
            adv = b_adv[idx]
            if args.norm_adv:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            policy_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
            value_losses = [0.5 * ((value(c, obs) - g[idx]) ** 2).mean() for c, g in zip(critics, b_targets)]
            loss = policy_loss - args.ent_coef * entropy + args.vf_coef * sum(value_losses)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            for net in [actor] + critics:
                nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
            optimizer.step()
            approx_kl = ((ratio - 1) - logratio).mean()  # Schulman's k3 estimator
            terms = {"policy_loss": policy_loss, "entropy": entropy, "approx_kl": approx_kl}
            terms.update({f"value_loss{i + 1}": v for i, v in enumerate(value_losses)})
            for name, term in terms.items():
                sums[name] = sums.get(name, 0.0) + term.item()
    return {name: total / (args.update_epochs * args.num_minibatches) for name, total in sums.items()}


def train(args):
    """Algorithm A1 (adaptive), or PPO with a fixed or Eq. 23 discount; returns final.json's summary."""
    run = RunFolder(args)
    args, mode = run.args, parse_gamma(run.args.gamma)
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    T, N = args.num_steps, args.num_envs
    num_updates = math.ceil(args.total_steps / (T * N))
    envs = make_envs(args.env_id, N, args.max_episode_steps)
    obs_shape, n_actions = envs.single_observation_space.shape, envs.single_action_space.n
    hidden, obs_dim = [int(h) for h in args.hidden.split(",")], int(np.prod(obs_shape))
    # A1 lines 2 and 1: the networks phi, psi1 (and psi2 while adaptive), then the discounts (in LoopState)
    nets = {"actor": mlp(obs_dim, hidden, n_actions, 0.01), "critic1": mlp(obs_dim, hidden, 1, 1.0)}
    if mode == "adaptive":
        nets["critic2"] = mlp(obs_dim, hidden, 1, 1.0)
    actor, critic1, critic2 = nets["actor"], nets["critic1"], nets.get("critic2")
    optimizer = torch.optim.Adam([p for net in nets.values() for p in net.parameters()], lr=args.lr, eps=1e-5,
                                 fused=True)
    if run.checkpoint:
        state, envs = run.load_checkpoint(envs, **nets, optimizer=optimizer)
    else:
        gamma1 = args.gamma1_init if mode in ("adaptive", "increasing") else mode
        state = LoopState(gamma1=gamma1, gamma2=args.gamma2_init if mode == "adaptive" else gamma1,
                          np_rng=np.random.default_rng(args.seed), next_obs=envs.reset(seed=args.seed)[0],
                          ep_return=np.zeros(N), ep_length=np.zeros(N, np.int64), ep_lines=np.zeros(N, np.int64))
    episodes_csv, updates_csv = run.open_logs()
    obs_buf, act_buf = np.zeros((T, N) + obs_shape, envs.single_observation_space.dtype), np.zeros((T, N), np.int64)
    logp_buf, rew_buf, done_buf = np.zeros((T, N), np.float32), np.zeros((T, N)), np.zeros((T, N), bool)
    val_buf, boot_buf = np.zeros((2, T, N), np.float32), np.zeros((2, T, N), np.float32)
    bar = tqdm(total=num_updates * T * N, initial=state.global_step, unit="step", disable=not args.progress)
    saved_at = time.time()
    with run.stop_signals() as stopped_by:
        while state.update < num_updates and not stopped_by:
            t0 = time.time()
            state.update += 1
            # critic 2 trains until gamma1 meets gamma2, then retires for good
            critics = [critic1, critic2] if critic2 and state.met_update is None else [critic1]

            # ---- A1 line 4: roll out the current policy in the N envs ----
            for t in range(T):
                obs_buf[t] = state.next_obs
                with torch.no_grad():
                    x = torch.as_tensor(state.next_obs, dtype=torch.float32)  # once, for the actor and critics
                    logp_all = torch.log_softmax(actor(x), -1)
                    # inverse-CDF sampling: a third of torch.multinomial's cost at this size
                    u = torch.rand(N, 1)
                    action = (logp_all.exp().cumsum(-1) < u).sum(-1, keepdim=True).clamp_(max=n_actions - 1)
                    logp_buf[t] = logp_all.gather(1, action).squeeze(1).numpy()
                    for i, critic in enumerate(critics):
                        val_buf[i, t] = value(critic, x).numpy()
                act_buf[t] = action = action.squeeze(1).numpy()
                state.next_obs, reward, terminated, truncated, info = envs.step(action)
                done = terminated | truncated
                rew_buf[t], done_buf[t], boot_buf[:, t] = reward, done, 0.0
                cut = np.flatnonzero(truncated & ~terminated)
                if len(cut):  # a time limit is not a game over: bootstrap from V(final obs)
                    with torch.no_grad():
                        for i, critic in enumerate(critics):
                            boot_buf[i, t, cut] = value(critic, np.stack([info["final_obs"][j] for j in cut])).numpy()
                state.global_step += N
                state.ep_return += reward
                state.ep_length += 1
                lines, final = info.get("lines", np.zeros(N, np.int64)), info.get("final_info", {})  # Tetris only
                state.ep_lines += np.where(done, final["lines"], lines) if "lines" in final else lines
                for i in np.flatnonzero(done):
                    episodes_csv.writerow([state.global_step, float(state.ep_return[i]), int(state.ep_lines[i]),
                                           int(state.ep_length[i])])
                    state.recent.append((state.ep_return[i], state.ep_lines[i]))
                    state.ep_return[i], state.ep_length[i], state.ep_lines[i] = 0.0, 0, 0
            with torch.no_grad():
                last_values = [value(critic, state.next_obs).numpy() for critic in critics]

            # ---- A1 lines 5-6: G_t(gamma_i) and A_t(gamma_i), each critic at its own discount ----
            def adv_of(i, gamma, lam=args.gae_lambda):
                """Eq. 18 for critic i + 1 at discount gamma (a cut's bootstrap joins its reward)."""
                return advantages(rew_buf + gamma * boot_buf[i], val_buf[i], last_values[i], done_buf, gamma, lam)
            adv_gammas, adv1_mean, adv2_mean = ["", ""], "", ""  # compared while two critics train
            if len(critics) == 2:  # raw batch means, and the discounts they are measured at
                adv_gammas = [state.gamma1, state.gamma2]
                adv1_mean, adv2_mean = float(adv_of(0, state.gamma1).mean()), float(adv_of(1, state.gamma2).mean())

            # ---- A1 lines 7-13: move the discounts (Eq. 12; Eq. 23 for the increasing baseline) ----
            if mode == "increasing" and state.update > 1:
                state.gamma1 = state.gamma2 = increase_discount(state.gamma1, args.gamma2_init)  # once per epoch
            delta = float(np.mean(adv_of(0, state.gamma1, lam=0.0) ** 2))  # Eq. 13's delta: critic 1's TD error
            sigma = correction(state.delta_prev, delta)
            state.delta_prev = delta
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
            targets = [adv_of(i, (state.gamma1, state.gamma2)[i], lam) + val_buf[i] for i in range(len(critics))]
            rollout = [torch.as_tensor(obs_buf.reshape((T * N,) + obs_shape), dtype=torch.float32),
                       torch.as_tensor(act_buf.reshape(-1)), torch.as_tensor(logp_buf.reshape(-1)),
                       torch.as_tensor(adv1.reshape(-1), dtype=torch.float32),
                       [torch.as_tensor(g.reshape(-1), dtype=torch.float32) for g in targets]]
            losses = ppo_update(actor, critics, optimizer, rollout, state.np_rng, args)

            # ---- log (gamma1, gamma2: after this update's step), checkpoint ----
            dt = time.time() - t0
            state.wall_time += dt
            updates_csv.writerow([state.global_step, state.update, state.gamma1, state.gamma2, sigma, delta,
                                  *adv_gammas, adv1_mean, adv2_mean, losses["policy_loss"], losses["value_loss1"],
                                  losses.get("value_loss2", ""), losses["entropy"], losses["approx_kl"],
                                  round(T * N / dt, 1)])
            run.flush_logs()
            returns, lines = zip(*state.recent) if state.recent else ([np.nan], [np.nan])
            bar.set_postfix(sps=int(T * N / dt), ret=f"{np.mean(returns):.2f}", lines=f"{np.mean(lines):.2f}",
                            g1=f"{state.gamma1:.4f}", refresh=False)
            bar.update(T * N)
            if stopped_by or state.update == num_updates or time.time() > saved_at + 60 * args.checkpoint_minutes:
                run.save_checkpoint(state, envs, **nets, optimizer=optimizer)
                saved_at = time.time()
    bar.close()
    envs.close()
    return run.finish(state, stopped_by)


def main(argv=None):
    args = parse_args(argv)
    try:
        return train(args)
    except UserError as e:
        print(f"{AGENT}.py: error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C before the loop (in it, a second one stops at once: stop_signals)
        sys.exit(130)


if __name__ == "__main__":
    main()
