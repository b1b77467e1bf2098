"""SAC with the adaptive discount factor (Kim et al., Sensors 2022, section 4.3, Algorithm A2).

One file, read top to bottom: arguments, the three discount rules, networks, replay buffer, env
factory, then the training loop in the order Algorithm A2 runs. Layout after CleanRL's
sac_continuous_action.py, but this is the value-network SAC of the paper (Haarnoja et al. 2018):
for each discount gamma_i a state-value net V_psi_i with a Polyak-averaged copy, an action-value
net Q_theta_i trained on r + gamma_i * V'_psi_i(s') (Eq. 20), V_psi_i trained on
E_{a~pi}[Q_theta_i(s, a) - alpha log pi(a|s)] (Eq. 19), a tanh-Gaussian policy trained on
alpha log pi - Q_theta_1 (Eq. 21, where the paper drops alpha). Departures, each said where made:
two Q nets per discount and their minimum, as Haarnoja et al. 2018 do (`--no-twin-q`: the paper's
one); Eq. 12/23 applied once per `--adapt-every` gradient steps (the paper's "epoch").

    python sac_adg.py --gamma adaptive --seed 1 --env-id PlanarArm-v0
    python sac_adg.py --gamma 0.98 --seed 1            # fixed discount
    python sac_adg.py --gamma increasing --seed 1      # Eq. 23 baseline
    python sac_adg.py --play runs/PlanarArm-v0__adaptive__s1/checkpoint.pt
"""
import argparse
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
from collections import deque

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

ARM_IDS = ("PlanarArm-v0", "PlanarArmContinuing-v0")
ENV_KWARGS = ("n_links", "beta", "noise_std", "collision_penalty", "max_episode_steps")
# flags a --resume may change; every other argument comes from the run's checkpoint
RESUME_OVERRIDES = ("total_steps", "checkpoint_minutes", "no_progress", "torch_threads")


def arg(default, help, type=None):
    return dataclasses.field(default=default, metadata={"help": help, "type": type})


@dataclasses.dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Eq. 12), 'increasing' (Eq. 23) or a fixed float in (0, 1)")
    seed: int = arg(1, "seed of torch, numpy and the env")
    env_id: str = arg("PlanarArm-v0", "gymnasium id with a Box action space")
    total_steps: int = arg(60_000, "env steps (= gradient steps after learning starts)")
    learning_starts: int = arg(2_000, "uniform-random steps that fill the buffer before updates")
    buffer_size: int = arg(100_000, "replay capacity (transitions)")
    batch_size: int = arg(128, "transitions per gradient step")
    hidden: int = arg(128, "units in each of the two hidden layers of every net")
    policy_lr: float = arg(3e-4, "Adam learning rate of the policy")
    q_lr: float = arg(1e-3, "Adam learning rate of the V and Q nets")
    alpha: float = arg(0.005, "entropy weight (a constant, as in the paper)")
    twin_q: bool = arg(True, "two Q nets per discount, their minimum used (Haarnoja et al. 2018)")
    tau: float = arg(0.005, "Polyak rate of the target V nets")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)")
    adapt_every: int = arg(100, "gradient steps per adaptation interval (Eq. 12/23, updates.csv)")
    gamma1_init: float = arg(0.5, "starting gamma1 (adaptive and increasing)")
    gamma2_init: float = arg(0.99, "starting gamma2 (adaptive); the cap of 'increasing'")
    n_links: int = arg(None, "arm env: number of links (default: the env's)", int)
    beta: float = arg(None, "arm env: joint step per unit action, rad", float)
    noise_std: float = arg(None, "arm env: std of the transition noise, rad", float)
    collision_penalty: float = arg(None, "arm env: size of the collision penalty (reward = -penalty, >= 0)", float)
    max_episode_steps: int = arg(None, "arm env: time limit (truncation)", int)
    runs_root: str = arg("runs", "folder holding run folders")
    run_dir: str = arg(None, "run folder (default RUNS_ROOT/<env>__<mode>__s<seed>)", str)
    resume: bool = arg(False, "continue the run folder's checkpoint (fresh start if none)")
    play: str = arg(None, "render episodes of this checkpoint to play.gif / play.png", str)
    play_episodes: int = arg(3, "episodes rendered by --play")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C and end)")
    torch_threads: int = arg(1, "torch intra-op threads")
    no_progress: bool = arg(False, "hide the tqdm bar")


def parse_gamma(text):
    if text in ("adaptive", "increasing"):
        return text
    try:
        if 0.0 < float(text) < 1.0:  # nan fails too
            return float(text)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected adaptive, increasing or a float strictly inside (0, 1), got {text!r}")


def make_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], usage="%(prog)s --gamma "
                                "adaptive|increasing|G --seed S [options]  (see --help)")
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if f.type is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction if f.default else "store_true",
                           default=f.default, help=f.metadata["help"])
        else:
            kind = parse_gamma if f.name == "gamma" else (f.metadata["type"] or f.type)
            p.add_argument(flag, type=kind, default=f.default,
                           help=f.metadata["help"] + (f" (default {f.default})" if f.default is not None else ""))
    # bad input is one line and exit status 2, not argparse's usage block
    p.error = lambda message: p.exit(2, f"{p.prog}: error: {message} (see --help)\n")
    return p


# ---- the adaptive discount factor: the same three functions as ppo_adg.py ----------------------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t.

    Here delta is the batch mean of Q_theta1's squared TD error. sigma damps the step of Eq. 12
    while the critic's TD error still moves a lot. sigma = 1 on the first update (delta_prev is
    None). delta is floored at eps so sigma stays finite as delta -> 0 (never NaN or inf)."""
    if delta_prev is None:
        return 1.0
    return 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12: move gamma1 up when mean A(gamma1) < mean A(gamma2), move gamma2 down when it is
    greater, by c / sigma; do nothing when the means are equal or gamma1 == gamma2.

    A step that would cross the other discount stops at it, so the two meet (gamma1 == gamma2)
    and adaptation is over for good; gamma1 <= gamma2 always holds."""
    if gamma1 >= gamma2 or adv1_mean == adv2_mean:
        return gamma1, gamma2
    step = c / sigma
    if adv1_mean < adv2_mean:
        return min(gamma1 + step, gamma2), gamma2
    return gamma1, max(gamma2 - step, gamma1)


def increase_discount(gamma, final=0.99):
    """Eq. 23, the 'progressively increasing' baseline: gamma_{k+1} = 1 - 0.98 (1 - gamma_k),
    capped at final (0.99 in the paper)."""
    return min(1.0 - 0.98 * (1.0 - gamma), final)


def soft_q_target(reward, terminated, v_next, gammas):
    """Eq. 20's target r + gamma_i * V'_psi_i(s') for every critic set i at once (v_next: K x B,
    gammas: K x 1). A terminal transition (collision) has no future, so no bootstrap; a time
    limit is not terminal, so truncated steps bootstrap from the true final observation."""
    return reward + gammas * (1.0 - terminated) * v_next


# ---- networks ----------------------------------------------------------------------------------
class Critics(nn.Module):
    """K independent MLPs n_in -> hidden -> hidden -> 1, one per discount gamma_i, stored as
    stacked weights (K, n_in, n_out) so all K run in one batched matmul: two critic sets cost
    little more than one on a CPU, where small nets are dominated by per-op overhead."""

    def __init__(self, k, n_in, hidden):
        super().__init__()
        sizes = [n_in, hidden, hidden, 1]
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for a, b in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(a)  # nn.Linear's default init
            self.weights.append(nn.Parameter(torch.empty(k, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(k, 1, b).uniform_(-bound, bound)))

    def forward(self, x, detach=False):  # x: B x n_in -> K x B
        h = x.expand(len(self.weights[0]), -1, -1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):  # detach: Eq. 21 moves pi, not Q
            h = torch.baddbmm(b.detach(), h, w.detach()) if detach else torch.baddbmm(b, h, w)
            h = F.relu(h) if i < len(self.weights) - 1 else h
        return h.squeeze(-1)


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class Actor(nn.Module):
    def __init__(self, n_obs, n_act, hidden, low, high):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_obs, hidden), nn.ReLU(), nn.Linear(hidden, hidden),
                                 nn.ReLU(), nn.Linear(hidden, 2 * n_act))
        self.register_buffer("scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
        self.register_buffer("bias", torch.tensor((high + low) / 2.0, dtype=torch.float32))

    def dist(self, obs):
        mean, log_std = self.net(obs).chunk(2, -1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1)
        return mean, log_std

    def log_prob(self, mean, log_std, u=None, action=None):
        """log pi(a|s) of a = tanh(u) * scale + bias, given u or a (change of variables, with
        log(1 - tanh(u)^2) in its overflow-free form)."""
        if u is None:
            u = torch.atanh(((action - self.bias) / self.scale).clamp(-1 + 1e-6, 1 - 1e-6))
        gauss = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        squash = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u)) + torch.log(self.scale)
        return (gauss - squash).sum(-1)

    def sample(self, obs):
        mean, log_std = self.dist(obs)
        u = mean + log_std.exp() * torch.randn_like(mean)  # reparameterised, so Eq. 21 has a gradient
        return torch.tanh(u) * self.scale + self.bias, self.log_prob(mean, log_std, u), mean, log_std

    def act(self, obs, deterministic=False):
        """One env action from a NumPy observation (no log-prob: not needed to act)."""
        with torch.no_grad():
            mean, log_std = self.dist(torch.as_tensor(obs, dtype=torch.float32)[None])
            u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
            return (torch.tanh(u) * self.scale + self.bias)[0].numpy()


class ReplayBuffer:
    """One float32 row per transition, obs | action | reward | terminated | next_obs, so a batch
    is one fancy-index. `terminated`, not `done`: truncated rows keep their bootstrap."""

    def __init__(self, size, n_obs, n_act):
        self.data = np.zeros((size, 2 * n_obs + n_act + 2), np.float32)
        self.n_obs, self.n_act, self.pos, self.n = n_obs, n_act, 0, 0

    def add(self, obs, action, reward, terminated, next_obs):
        row, o, a = self.data[self.pos], self.n_obs, self.n_act
        row[:o], row[o:o + a], row[o + a:o + a + 2], row[o + a + 2:] = obs, action, (reward, terminated), next_obs
        self.pos, self.n = (self.pos + 1) % len(self.data), min(self.n + 1, len(self.data))

    def sample(self, rng, batch_size):
        b = torch.from_numpy(self.data[rng.integers(0, self.n, batch_size)])
        o, a = self.n_obs, self.n_act
        return b[:, :o], b[:, o:o + a], b[:, o + a], b[:, o + a + 1], b[:, o + a + 2:]


def make_env(args, parser, render_mode=None):
    kwargs = {k: getattr(args, k) for k in ENV_KWARGS if getattr(args, k) is not None}
    if args.env_id in ARM_IDS:
        import arm_env  # noqa: F401  (registers the arm ids)
    elif kwargs:
        parser.error(f"--{next(iter(kwargs)).replace('_', '-')} applies to the arm envs {ARM_IDS} only")
    try:
        env = gym.make(args.env_id, render_mode=render_mode, **kwargs)
    except (ValueError, gym.error.Error) as e:
        parser.error(f"cannot make env {args.env_id!r}: {e}")
    if not isinstance(env.action_space, gym.spaces.Box):
        parser.error(f"SAC needs a continuous (Box) action space; {args.env_id} has {env.action_space}")
    return env


def drop_second_set(nets, optimizer):
    """gamma1 == gamma2: keep only critic set 1 (its first half of every stacked net: new
    parameters sliced from the old, Adam moments too), so set 2 stops training and costs nothing."""
    for plist in (plist for net in nets for plist in (net.weights, net.biases)):
        for i, old in enumerate(plist):
            plist[i] = new = nn.Parameter(old.data[:len(old) // 2].clone())
            for group in optimizer.param_groups:
                group["params"] = [new if p is old else p for p in group["params"]]
            if old in optimizer.state:
                optimizer.state[new] = {k: v[:len(old) // 2].clone() if v.dim() else v
                                        for k, v in optimizer.state.pop(old).items()}


EPISODE_COLS = ["global_step", "episode_return", "length", "goal_reached", "collision", "paths"]
UPDATE_COLS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv1_mean", "adv2_mean",
               "q_loss1", "q_loss2", "v_loss1", "v_loss2", "policy_loss", "sps"]


def train(args, parser):
    mode = args.gamma if isinstance(args.gamma, str) else f"fixed{args.gamma:g}"
    run_dir = args.run_dir or os.path.join(args.runs_root, f"{args.env_id}__{mode}__s{args.seed}")
    ckpt_path, ckpt = os.path.join(run_dir, "checkpoint.pt"), None
    if args.resume and os.path.exists(ckpt_path):
        ckpt = torch.load(ckpt_path, weights_only=False)  # our own pickle: load trusted files only
        args = Args(**(ckpt["args"] | {k: getattr(args, k) for k in RESUME_OVERRIDES} | {"run_dir": run_dir}))
    elif os.path.exists(os.path.join(run_dir, "episodes.csv")) and not args.resume:
        parser.error(f"{run_dir} already holds a run: pass --resume to continue it or pick --run-dir")
    os.makedirs(run_dir, exist_ok=True)
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)  # random warm-up actions and batch indices

    env = make_env(args, parser)
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low.astype(np.float32), env.action_space.high.astype(np.float32)
    adaptive = args.gamma == "adaptive"
    actor = Actor(n_obs, n_act, args.hidden, low, high)
    n_q = 2 if args.twin_q else 1
    qf = Critics((2 if adaptive else 1) * n_q, n_obs + n_act, args.hidden)   # Q_theta_i (n_q per set)
    vf = Critics(2 if adaptive else 1, n_obs, args.hidden)           # V_psi_i
    vf_target = copy.deepcopy(vf)                                    # V'_psi_i, Polyak-averaged
    nets = dict(actor=actor, qf=qf, vf=vf, vf_target=vf_target)
    # One Adam over all nets: the losses touch disjoint parameters, so one backward of their sum is
    # SAC's simultaneous update of V, Q and pi at the cost of one (fused) optimizer call.
    optimizer = torch.optim.Adam([{"params": actor.parameters(), "lr": args.policy_lr},
                                  {"params": [*qf.parameters(), *vf.parameters()], "lr": args.q_lr}], fused=True)
    rb = ReplayBuffer(args.buffer_size, n_obs, n_act)
    gamma0 = args.gamma if isinstance(args.gamma, float) else args.gamma1_init
    s = dict(global_step=0, update=0, gamma1=gamma0, gamma2=args.gamma2_init if adaptive else gamma0,
             delta_prev=None, met_step=None, ep_return=0.0, ep_len=0, ep_goal=False, recent=[], wall_time=0.0)
    if ckpt is not None:
        s = ckpt["state"]
        if adaptive and s["met_step"] is not None:
            drop_second_set([qf, vf, vf_target], optimizer)
        for key, net in nets.items():
            net.load_state_dict(ckpt[key])
        optimizer.load_state_dict(ckpt["optimizer"])
        rb.n, rb.pos = len(ckpt["buffer"]), ckpt["buffer_pos"]
        rb.data[:rb.n] = ckpt["buffer"]
        torch.set_rng_state(ckpt["torch_rng"])
        rng.bit_generator.state = ckpt["np_rng"]
        env, obs = pickle.loads(ckpt["env"]), ckpt["obs"]  # the env mid-episode, its np_random included
        for name in ("episodes.csv", "updates.csv"):  # drop rows logged after the checkpoint
            with open(os.path.join(run_dir, name)) as f:
                lines = f.readlines()
            with open(os.path.join(run_dir, name), "w") as f:
                f.writelines(lines[:1] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) <= s["global_step"]])
    else:
        obs, _ = env.reset(seed=args.seed)
    with open(os.path.join(run_dir, "args.json"), "w") as f:  # the arguments in force (a resume may extend)
        json.dump(dataclasses.asdict(args), f, indent=1)
    if os.path.exists(os.path.join(run_dir, "final.json")):
        os.remove(os.path.join(run_dir, "final.json"))  # unfinished again until the loop ends
    recent = deque(s["recent"], maxlen=100)  # (goal reached, paths, return) of the last 100 episodes
    ep_log = open(os.path.join(run_dir, "episodes.csv"), "a" if ckpt else "w", newline="")
    up_log = open(os.path.join(run_dir, "updates.csv"), "a" if ckpt else "w", newline="")
    ep_csv, up_csv = csv.writer(ep_log), csv.writer(up_log)
    if ckpt is None:
        ep_csv.writerow(EPISODE_COLS), up_csv.writerow(UPDATE_COLS)

    def save_checkpoint():
        s["recent"], s["wall_time"] = list(recent), wall0 + time.monotonic() - t_start
        state = {key: net.state_dict() for key, net in nets.items()} | dict(
            args=dataclasses.asdict(args), state=s, optimizer=optimizer.state_dict(),
            buffer=rb.data[:rb.n], buffer_pos=rb.pos, torch_rng=torch.get_rng_state(),
            np_rng=rng.bit_generator.state, env=pickle.dumps(env), obs=obs)
        torch.save(state, ckpt_path + ".tmp")
        os.replace(ckpt_path + ".tmp", ckpt_path)  # a kill mid-save never leaves a broken checkpoint

    stop = []  # Ctrl-C is acted on at the end of the step, so the checkpoint is a consistent state
    old_handler = signal.signal(signal.SIGINT, lambda *a: signal.default_int_handler(*a) if stop else stop.append(1))
    gammas = torch.tensor([[s["gamma1"]], [s["gamma2"]]][:len(vf.weights[0])])
    t_start = t_log = t_ckpt = time.monotonic()
    step_log, wall0 = s["global_step"], s["wall_time"]
    bar = tqdm(total=args.total_steps, initial=s["global_step"], disable=args.no_progress, unit="step",
               mininterval=1.0, dynamic_ncols=True)
    while s["global_step"] < args.total_steps:
        s["global_step"] = step = s["global_step"] + 1
        action = rng.uniform(low, high).astype(np.float32) if step <= args.learning_starts else actor.act(obs)
        next_obs, reward, terminated, truncated, info = env.step(action)
        rb.add(obs, action, reward, terminated, next_obs)  # next_obs: the true final obs, also when truncated
        s["ep_return"], s["ep_len"] = s["ep_return"] + float(reward), s["ep_len"] + 1
        s["ep_goal"] = s["ep_goal"] or bool(info.get("goal_reached", False))
        obs = next_obs
        if terminated or truncated:
            arm = "paths" in info  # other envs leave the arm columns empty
            recent.append((s["ep_goal"] if arm else None, info.get("paths"), s["ep_return"]))
            ep_csv.writerow([step, f"{s['ep_return']:.6g}", s["ep_len"], int(s["ep_goal"]) if arm else "",
                             int(info["collision"]) if arm else "", info["paths"] if arm else ""])
            ep_log.flush()
            s["ep_return"], s["ep_len"], s["ep_goal"] = 0.0, 0, False
            obs, _ = env.reset()

        if step > args.learning_starts:
            s["update"] += 1
            k = len(gammas)  # critic sets still training: 2 until gamma1 meets gamma2
            b_obs, b_act, b_rew, b_term, b_next = rb.sample(rng, args.batch_size)
            a_pi, logp_pi, mean, log_std = actor.sample(b_obs)  # one sample serves Eq. 19 and Eq. 21
            with torch.no_grad():
                v_next = vf_target(b_next)
            q = qf(torch.cat([b_obs, b_act], 1)).view(k, n_q, -1)  # set x twin x batch
            # Departure from the paper's one Q_theta_i per set (--no-twin-q): as Haarnoja et al. 2018
            # do, use the minimum of two Q nets wherever Q is used (V target, policy loss, A). With one
            # Q net, Q here overshoots the largest possible return (3) and the arm learns far slower.
            q_pi = qf(torch.cat([b_obs, a_pi], 1), detach=True).view(k, n_q, -1).min(1).values
            v = vf(b_obs)
            log_row = s["update"] % args.adapt_every == 0
            if log_row:  # Algorithm A2 lines 5-12: judge the discounts before this step trains with them
                with torch.no_grad():
                    delta = (soft_q_target(b_rew, b_term, v_next[0], gammas[0]) - q[0]).pow(2).mean().item()
                    logp_b = actor.log_prob(mean, log_std, action=b_act)  # log pi of the replay batch's actions
                    adv_means = (q.min(1).values - args.alpha * logp_b - v).mean(1).tolist()  # Eq. 22
                sigma = correction(s["delta_prev"], delta)  # Eq. 13
                s["delta_prev"] = delta
                if args.gamma == "increasing":
                    s["gamma1"] = s["gamma2"] = increase_discount(s["gamma1"], args.gamma2_init)  # Eq. 23
                elif adaptive and k == 2:
                    s["gamma1"], s["gamma2"] = adapt_discounts(s["gamma1"], s["gamma2"], *adv_means, sigma, args.c)
                gammas = torch.tensor([[s["gamma1"]], [s["gamma2"]]][:k])
            q_target = soft_q_target(b_rew, b_term, v_next, gammas)           # Eq. 20
            v_target = (q_pi - args.alpha * logp_pi).detach()                 # Eq. 19, a ~ pi
            q_loss = 0.5 * (q - q_target[:, None]).pow(2).mean((1, 2))
            v_loss = 0.5 * (v - v_target).pow(2).mean(1)
            policy_loss = (args.alpha * logp_pi - q_pi[0]).mean()             # Eq. 21, Q_theta1 only
            loss = q_loss.sum() + v_loss.sum() + policy_loss
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            with torch.no_grad():
                torch._foreach_lerp_(list(vf_target.parameters()), list(vf.parameters()), args.tau)

            if log_row:
                now = time.monotonic()
                sps, t_log, step_log = (step - step_log) / max(now - t_log, 1e-9), now, step
                ql, vl, two = q_loss.tolist(), v_loss.tolist(), k == 2
                set2 = [f"{adv_means[1]:.6g}", f"{ql[1]:.6g}", f"{vl[1]:.6g}"] if two else ["", "", ""]
                up_csv.writerow([step, s["update"], repr(s["gamma1"]), repr(s["gamma2"]), f"{sigma:.6g}",
                                 f"{delta:.6g}", f"{adv_means[0]:.6g}", set2[0], f"{ql[0]:.6g}", set2[1],
                                 f"{vl[0]:.6g}", set2[2], f"{policy_loss.item():.6g}", f"{sps:.1f}"])
                up_log.flush()
                if two and s["gamma1"] == s["gamma2"]:
                    s["met_step"] = step
                    drop_second_set([qf, vf, vf_target], optimizer)
                    gammas = gammas[:1]
                    tqdm.write(f"gamma1 met gamma2 at {s['gamma1']:.4f} (step {step}); set 2 stops training")
                postfix = dict(sps=f"{sps:.0f}", gamma1=f"{s['gamma1']:.3f}")
                if recent and recent[0][0] is not None:  # an arm env: Table 3 and Table 4 measures
                    postfix["success"], postfix["paths"] = (f"{np.mean([e[i] for e in recent]):.2f}" for i in (0, 1))
                bar.set_postfix(postfix, refresh=False)
        bar.update(1)
        if stop or time.monotonic() - t_ckpt > 60 * args.checkpoint_minutes:
            save_checkpoint()
            t_ckpt = time.monotonic()
            if stop:
                bar.close(), ep_log.close(), up_log.close()
                print(f"interrupted at step {step}: checkpoint saved in {run_dir}; continue with --resume")
                sys.exit(130)
    bar.close(), ep_log.close(), up_log.close()
    signal.signal(signal.SIGINT, old_handler)
    save_checkpoint()
    final = dict(total_steps=s["global_step"], gamma1=s["gamma1"], gamma2=s["gamma2"], met_step=s["met_step"],
                 wall_time=round(s["wall_time"], 2), episodes=len(recent))
    for key, i in (("success_ratio", 0), ("mean_paths", 1), ("mean_return", 2)):  # over the last 100 episodes
        final[key] = float(np.mean([e[i] for e in recent])) if recent and recent[0][i] is not None else None
    with open(os.path.join(run_dir, "final.json"), "w") as f:
        json.dump(final, f, indent=1)
    return final


def play(args, parser):
    """Render a few episodes of a checkpoint's deterministic policy (tanh of the mean) to a PNG
    strip (6 frames per episode) and, with pillow (a matplotlib dependency), a GIF."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    if not os.path.isfile(args.play):
        parser.error(f"no checkpoint at {args.play}")
    ckpt = torch.load(args.play, weights_only=False)
    saved = Args(**ckpt["args"])
    env = make_env(saved, parser, render_mode="rgb_array")
    actor = Actor(env.observation_space.shape[0], env.action_space.shape[0], saved.hidden, env.action_space.low,
                  env.action_space.high)
    actor.load_state_dict(ckpt["actor"])
    episodes = []
    for ep in range(args.play_episodes):
        obs, _ = env.reset(seed=saved.seed + 10_000 + ep)
        frames, done = [env.render()], False
        while not done and len(frames) <= 300:  # a continuing episode runs for thousands of steps
            obs, _, terminated, truncated, _ = env.step(actor.act(obs, deterministic=True))
            frames.append(env.render())
            done = terminated or truncated
        episodes.append(frames)
    out = os.path.join(os.path.dirname(os.path.abspath(args.play)), "play")
    fig, axes = plt.subplots(len(episodes), 6, figsize=(12, 2 * len(episodes)), squeeze=False)
    for row, frames in zip(axes, episodes):
        for ax, i in zip(row, np.linspace(0, len(frames) - 1, 6).astype(int)):
            ax.imshow(frames[i]), ax.set_axis_off(), ax.set_title(f"t={i}", fontsize=8)
    fig.savefig(out + ".png", dpi=80, bbox_inches="tight")
    written = [out + ".png"]
    if animation.writers.is_available("pillow"):  # pillow comes with matplotlib
        frames = [f for ep in episodes for f in ep][::-(-sum(map(len, episodes)) // 300)]  # <= 300 frames
        fig, ax = plt.subplots(figsize=(3, 3))
        image = ax.imshow(frames[0])
        ax.set_axis_off()
        anim = animation.FuncAnimation(fig, lambda i: [image.set_data(frames[i])], frames=len(frames))
        anim.save(out + ".gif", writer=animation.PillowWriter(fps=20), dpi=60)
        written.append(out + ".gif")
    plt.close("all")
    print("wrote", " and ".join(written))
    return written


def main(argv=None):
    parser = make_parser()
    args = Args(**vars(parser.parse_args(argv)))
    if args.play:
        return play(args, parser)
    counts = ("total_steps", "learning_starts", "batch_size", "buffer_size", "adapt_every", "hidden", "torch_threads")
    for ok, what in [(min(getattr(args, k) for k in counts) >= 1, f"--{', --'.join(counts)} must be >= 1"),
                     (0 < args.tau <= 1, "--tau must be in (0, 1]"),
                     (args.c > 0 and args.alpha >= 0, "need --c > 0 and --alpha >= 0"),
                     (0 < args.gamma1_init <= args.gamma2_init < 1, "need 0 < gamma1-init <= gamma2-init < 1")]:
        if not ok:
            parser.error(what.replace("_", "-"))
    return train(args, parser)


if __name__ == "__main__":
    main()
