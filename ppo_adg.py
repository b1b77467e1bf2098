"""PPO with two critics and the adaptive discount factor (Kim et al., Sensors 2022, Algorithm A1).

    python ppo_adg.py --gamma adaptive --seed 1          # Algorithm A1 on Tetris-v0
    python ppo_adg.py --gamma 0.9 --env-id CartPole-v1   # plain PPO with a fixed discount
    python ppo_adg.py --gamma increasing                 # the Eq. 23 baseline
    python ppo_adg.py --play runs/Tetris-v0__adaptive__s1/checkpoint.pt

One file in the CleanRL manner: arguments, the four equations, networks, env factory, then one
training loop in the order the algorithm runs. A run writes runs/<env>__<mode>__s<seed>/:
args.json, episodes.csv, updates.csv (flushed every update), checkpoint.pt (every few minutes, at
Ctrl-C and at the end; --resume continues from it) and, once the run completes, final.json.
"""
import argparse
import csv
import dataclasses
import json
import os
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from tqdm import tqdm


def _arg(default, help):
    return field(default=default, metadata={"help": help})


@dataclass
class Args:
    gamma: str = _arg("adaptive", "'adaptive' (Algorithm A1), 'increasing' (Eq. 23) or a fixed discount in (0, 1)")
    seed: int = _arg(1, "seed of torch, numpy and the envs")
    env_id: str = _arg("Tetris-v0", "Gymnasium id with a Discrete action space")
    total_steps: int = _arg(3_000_000, "environment steps, summed over the parallel envs")
    num_envs: int = _arg(16, "parallel envs (the paper's parallel agents)")
    num_steps: int = _arg(128, "rollout length per env and update (T of Eq. 18)")
    lr: float = _arg(1e-3, "Adam learning rate (actor and critics)")
    update_epochs: int = _arg(4, "passes over each rollout")
    num_minibatches: int = _arg(4, "minibatches per pass")
    clip_coef: float = _arg(0.2, "PPO clip epsilon of Eq. 16")
    ent_coef: float = _arg(0.01, "entropy bonus")
    vf_coef: float = _arg(0.5, "weight of the critic losses")
    max_grad_norm: float = _arg(0.5, "gradient-norm clip, per network")
    gae_lambda: float = _arg(1.0, "1.0 is Eq. 18 exactly; < 1 uses GAE(lambda)")
    norm_adv: bool = _arg(True, "normalise A(gamma1) per minibatch for the policy loss")
    hidden: str = _arg("128,128", "hidden layer sizes of the actor and of each critic")
    gamma1_init: float = _arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: the start")
    gamma2_init: float = _arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: the cap")
    adapt_step: float = _arg(0.01, "c of Eq. 12")
    max_episode_steps: int = _arg(0, "time limit per game/episode (0: none; Tetris never truncates)")
    runs_root: str = _arg("runs", "folder of the run folders")
    run_dir: str = _arg("", "run folder (default: <runs-root>/<env>__<mode>__s<seed>)")
    resume: bool = _arg(False, "continue the run in the run folder from its checkpoint")
    play: str = _arg("", "checkpoint.pt to watch play one game instead of training")
    checkpoint_minutes: float = _arg(5.0, "minutes between checkpoints")
    torch_threads: int = _arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)")
    no_progress: bool = _arg(False, "no tqdm bar")


def parse_gamma(text):
    """--gamma's value: 'adaptive', 'increasing' or a float strictly inside (0, 1)."""
    if text in ("adaptive", "increasing"):
        return text
    try:
        gamma = float(text)
    except ValueError:
        gamma = float("nan")
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"--gamma must be 'adaptive', 'increasing' or a float in (0, 1), got {text!r}")
    return gamma


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    # bad input is one line and exit status 2, not argparse's usage block
    parser.error = lambda message: parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if isinstance(f.default, bool):
            action = argparse.BooleanOptionalAction if f.default else "store_true"
            parser.add_argument(flag, action=action, default=f.default, help=f.metadata["help"])
        else:
            parser.add_argument(flag, type=type(f.default), default=f.default, help=f.metadata["help"])
    argv = sys.argv[1:] if argv is None else list(argv)
    args = Args(**vars(parser.parse_args(argv)))
    try:
        parse_gamma(args.gamma)
    except ValueError as e:
        parser.error(str(e))
    if not 0.0 < args.gamma1_init <= args.gamma2_init < 1.0:
        parser.error("need 0 < --gamma1-init <= --gamma2-init < 1")
    if min(args.num_envs, args.num_steps, args.update_epochs, args.num_minibatches) < 1 or \
            (args.num_envs * args.num_steps) % args.num_minibatches:
        parser.error("need --num-envs, --num-steps, --update-epochs, --num-minibatches >= 1, and "
                     "--num-envs * --num-steps divisible by --num-minibatches")
    args.total_steps_given = any(a.split("=")[0] == "--total-steps" for a in argv)
    return args


# ---- the adaptive discount factor: Eq. 12, 13, 23 and the advantage of Eq. 18 ----------------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t.

    sigma damps the step of Eq. 12 while the critic's TD error still moves a lot. sigma = 1 on
    the first update (delta_prev is None). delta is floored at eps so sigma stays finite as
    delta -> 0 (never NaN or inf). Here delta is the batch mean of critic 1's squared one-step TD
    errors on the rollout, measured before the update."""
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


def advantages(rewards, values, last_value, terminated, gamma, lam=1.0):
    """Eq. 18 on a (T, N) rollout:
    A_t(gamma) = r_{t+1} + gamma r_{t+2} + ... + gamma^{T-1-t} V(s_T) - V(s_t).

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
    return critic(x).squeeze(-1)


def make_envs(env_id, num_envs, max_episode_steps=0):
    """Ids with a vector entry point that autoresets in the same step (Tetris-v0) get that batched
    env; all others (CartPole-v1's vector env autoresets on the next step) a SyncVectorEnv. Either
    way the obs after a game over is already the next game's, its last obs in info["final_obs"]."""
    if env_id.startswith("Tetris"):
        import tetris  # noqa: F401  (registers Tetris-v0)
    kwargs = {"max_episode_steps": max_episode_steps} if max_episode_steps else {}
    same_step, envs = gym.vector.AutoresetMode.SAME_STEP, None
    if gym.spec(env_id).vector_entry_point is not None:
        envs = gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **kwargs)
        if envs.metadata.get("autoreset_mode") != same_step:
            envs = envs.close()  # None: fall back to sync
    if envs is None:
        envs = gym.make_vec(env_id, num_envs, vectorization_mode="sync", vector_kwargs={"autoreset_mode": same_step},
                            **kwargs)
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        raise SystemExit(f"error: ppo_adg.py needs a Discrete action space, {env_id} has {envs.single_action_space}")
    return envs


# Exact resume needs the envs' whole state. The Tetris vector env pickles as it is; a
# SyncVectorEnv holds unpicklable factories, so we pickle its sub-envs (state and np_random).
def env_state(envs):
    return envs.envs if isinstance(envs, gym.vector.SyncVectorEnv) else envs


def restore_envs(envs, state):
    if isinstance(envs, gym.vector.SyncVectorEnv):
        envs.envs = state
        return envs
    return state


def step_lines(info, done):
    """Lines cleared this step per env; a finished game's last step is in final_info."""
    lines = np.asarray(info.get("lines", np.zeros(len(done))), np.int64)
    final = info.get("final_info", {})
    return np.where(done, final["lines"], lines) if done.any() and "lines" in final else lines


def truncate_csv(path, column, limit):
    """Drop rows written after the checkpoint, so a resumed run does not repeat them."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([rows[0]] + [r for r in rows[1:] if int(r[column]) <= limit])


EPISODE_COLUMNS = ["global_step", "episode_return", "lines", "length"]
UPDATE_COLUMNS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv1_mean", "adv2_mean",
                  "policy_loss", "value_loss1", "value_loss2", "entropy", "approx_kl", "sps"]


def mode_name(gamma):
    return gamma if isinstance(gamma, str) else f"fixed{gamma}"


def train(args):
    mode = parse_gamma(args.gamma)
    run_dir = args.run_dir or os.path.join(args.runs_root, f"{args.env_id}__{mode_name(mode)}__s{args.seed}")
    ckpt_path = os.path.join(run_dir, "checkpoint.pt")
    if args.resume:
        if not os.path.exists(ckpt_path):
            raise SystemExit(f"error: --resume: no checkpoint at {ckpt_path}")
        ckpt = torch.load(ckpt_path, weights_only=False)
        given = getattr(args, "total_steps_given", True)  # parse_args tells; a caller in Python gives it
        args = Args(**{**ckpt["args"], "total_steps": args.total_steps if given else ckpt["args"]["total_steps"],
                       "no_progress": args.no_progress, "run_dir": run_dir, "resume": True})
        mode = parse_gamma(args.gamma)
    elif os.path.exists(os.path.join(run_dir, "updates.csv")):
        raise SystemExit(f"error: {run_dir} already holds a run: pass --resume, or another --run-dir")
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    np_rng = np.random.default_rng(args.seed)  # minibatch order
    T, N = args.num_steps, args.num_envs
    batch_size, mb_size = T * N, T * N // args.num_minibatches
    num_updates = max(1, args.total_steps // batch_size)
    adaptive = mode == "adaptive"

    envs = make_envs(args.env_id, N, args.max_episode_steps)
    obs_shape, n_actions = envs.single_observation_space.shape, envs.single_action_space.n
    hidden, obs_dim = [int(h) for h in args.hidden.split(",") if h], int(np.prod(obs_shape))
    actor = mlp(obs_dim, hidden, n_actions, 0.01)
    critic1 = mlp(obs_dim, hidden, 1, 1.0)
    critic2 = mlp(obs_dim, hidden, 1, 1.0) if adaptive else None  # its own parameters psi2
    nets = [net for net in (actor, critic1, critic2) if net is not None]
    optimizer = torch.optim.Adam([p for net in nets for p in net.parameters()], lr=args.lr, eps=1e-5,
                                 fused=True)

    # gamma state: adaptive starts at (0.5, 0.99); increasing at 0.5; fixed keeps gamma1 = gamma2
    if adaptive:
        gamma1, gamma2 = args.gamma1_init, args.gamma2_init
    else:
        gamma1 = gamma2 = args.gamma1_init if mode == "increasing" else mode
    met_update = 0 if adaptive and gamma1 == gamma2 else None
    delta_prev, update, global_step, elapsed = None, 0, 0, 0.0
    next_obs, _ = envs.reset(seed=args.seed)
    ep_ret, ep_len, ep_lines = np.zeros(N), np.zeros(N, np.int64), np.zeros(N, np.int64)
    recent = deque(maxlen=100)  # (return, lines) of the last games, for the progress bar

    if args.resume:
        for net, key in zip(nets, ("actor", "critic1", "critic2")):
            net.load_state_dict(ckpt[key])
        optimizer.load_state_dict(ckpt["optimizer"])
        envs = restore_envs(envs, ckpt["envs"])
        torch.set_rng_state(ckpt["torch_rng"])
        (np_rng, gamma1, gamma2, met_update, delta_prev, update, global_step, elapsed, next_obs,
         ep_ret, ep_len, ep_lines, recent) = ckpt["loop"]
        truncate_csv(os.path.join(run_dir, "updates.csv"), 1, update)
        truncate_csv(os.path.join(run_dir, "episodes.csv"), 0, global_step)
    else:
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, "args.json"), "w") as f:
            json.dump(dataclasses.asdict(args), f, indent=2)
    files = [open(os.path.join(run_dir, name), "a", newline="") for name in ("episodes.csv", "updates.csv")]
    ep_csv, up_csv = (csv.writer(f) for f in files)
    if not args.resume:
        ep_csv.writerow(EPISODE_COLUMNS)
        up_csv.writerow(UPDATE_COLUMNS)

    def save_checkpoint():
        loop = (np_rng, gamma1, gamma2, met_update, delta_prev, update, global_step, elapsed, next_obs,
                ep_ret, ep_len, ep_lines, recent)
        state = {"args": dataclasses.asdict(args), "actor": actor.state_dict(), "critic1": critic1.state_dict(),
                 "critic2": critic2.state_dict() if critic2 else None, "optimizer": optimizer.state_dict(),
                 "envs": env_state(envs), "torch_rng": torch.get_rng_state(), "loop": loop}
        torch.save(state, ckpt_path + ".tmp")
        os.replace(ckpt_path + ".tmp", ckpt_path)

    # Ctrl-C: finish the current update, checkpoint, stop; a second Ctrl-C stops at once
    stop = []
    def on_sigint(signum, frame):
        stop.append(signum)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    old_handler = signal.signal(signal.SIGINT, on_sigint)

    obs_buf, act_buf = np.zeros((T, N) + obs_shape, envs.single_observation_space.dtype), np.zeros((T, N), np.int64)
    logp_buf, rew_buf, done_buf = np.zeros((T, N), np.float32), np.zeros((T, N)), np.zeros((T, N), bool)
    val_buf, boot_buf = np.zeros((2, T, N), np.float32), np.zeros((2, T, N), np.float32)
    bar = tqdm(total=num_updates * batch_size, initial=global_step, unit="step", disable=args.no_progress,
               dynamic_ncols=True)
    last_ckpt = time.time()
    try:
        while update < num_updates and not stop:
            t0 = time.time()
            update += 1
            two_critics = adaptive and met_update is None
            critics = (critic1, critic2) if two_critics else (critic1,)
            # ---- 1. roll out the current policy in the N envs (Algorithm A1 line 4) ----
            for t in range(T):
                obs_buf[t] = next_obs
                with torch.no_grad():
                    x = torch.as_tensor(next_obs, dtype=torch.float32)
                    logp_all = torch.log_softmax(actor(x), -1)
                    # inverse-CDF sampling: a third of torch.multinomial's cost at this size
                    u = torch.rand(N, 1)
                    action = (logp_all.exp().cumsum(-1) < u).sum(-1, keepdim=True).clamp_(max=n_actions - 1)
                    logp_buf[t] = logp_all.gather(1, action).squeeze(1).numpy()
                    for i, critic in enumerate(critics):
                        val_buf[i, t] = value(critic, x).numpy()
                act_buf[t] = action = action.squeeze(1).numpy()
                next_obs, reward, terminated, truncated, info = envs.step(action)
                done = terminated | truncated
                rew_buf[t], done_buf[t], boot_buf[:, t] = reward, done, 0.0
                cut = np.flatnonzero(truncated & ~terminated)
                if len(cut):  # a time limit is not a game over: bootstrap from V(final obs)
                    final = torch.as_tensor(np.stack([info["final_obs"][i] for i in cut]), dtype=torch.float32)
                    with torch.no_grad():
                        for i, critic in enumerate(critics):
                            boot_buf[i, t, cut] = value(critic, final).numpy()
                global_step, ep_ret, ep_len = global_step + N, ep_ret + reward, ep_len + 1
                ep_lines += step_lines(info, done)
                for i in np.flatnonzero(done):
                    ep_csv.writerow([global_step, float(ep_ret[i]), int(ep_lines[i]), int(ep_len[i])])
                    recent.append((ep_ret[i], ep_lines[i]))
                    ep_ret[i], ep_len[i], ep_lines[i] = 0.0, 0, 0
            with torch.no_grad():
                x = torch.as_tensor(next_obs, dtype=torch.float32)
                last = [value(critic, x).numpy() for critic in critics]

            def adv_of(i, gamma, lam):  # Eq. 18 for critic i; a cut's bootstrap joins its reward
                return advantages(rew_buf + gamma * boot_buf[i], val_buf[i], last[i], done_buf, gamma, lam)

            # ---- 2. delta, sigma (Eq. 13) and the discount update (Eq. 12 / Eq. 23) ----
            delta = float(np.mean(adv_of(0, gamma1, 0.0) ** 2))  # critic 1's squared TD error
            sigma = correction(delta_prev, delta)
            delta_prev = delta
            adv1_mean = adv2_mean = None
            if two_critics:
                # raw batch means of A(gamma_i), lines 5-7 of Algorithm A1
                adv1_mean = float(adv_of(0, gamma1, args.gae_lambda).mean())
                adv2_mean = float(adv_of(1, gamma2, args.gae_lambda).mean())
                gamma1, gamma2 = adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, args.adapt_step)
                if gamma1 == gamma2:
                    met_update = update  # met: critic 2 and the rule retire for good
            # Algorithm A1 line 14 trains with the gamma1 just set, so recompute A with it.
            adv1 = adv_of(0, gamma1, args.gae_lambda)
            # Each critic regresses on its own G_t(gamma_i) = A_t(gamma_i) + V(s_t), the T-step
            # target of Algorithm A1 line 5. Eq. 17's one-step target r + gamma V(s') has the same
            # fixed point; the multi-step one propagates rewards faster and is usual in PPO.
            targets = [adv1 + val_buf[0]]
            if two_critics and met_update is None:
                targets.append(adv_of(1, gamma2, args.gae_lambda) + val_buf[1])
            trained = [critic1, critic2][:len(targets)]

            # ---- 3. PPO: clipped policy loss on A(gamma1) (Eq. 16), critics on their targets ----
            b_obs = torch.as_tensor(obs_buf.reshape((batch_size,) + obs_shape), dtype=torch.float32)
            b_act = torch.as_tensor(act_buf.reshape(-1))
            b_logp = torch.as_tensor(logp_buf.reshape(-1))
            b_adv = torch.as_tensor(adv1.reshape(-1), dtype=torch.float32)
            b_targets = [torch.as_tensor(g.reshape(-1), dtype=torch.float32) for g in targets]
            sums = np.zeros(4 + len(trained))  # policy loss, entropy, KL, count, value losses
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
                    v_losses = [0.5 * ((value(c, obs) - g[idx]) ** 2).mean() for c, g in zip(trained, b_targets)]
                    loss = policy_loss - args.ent_coef * entropy + args.vf_coef * sum(v_losses)
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    for net in [actor] + trained:
                        nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
                    optimizer.step()
                    approx_kl = ((ratio - 1) - logratio).mean()  # Schulman's k3 estimator
                    sums += [policy_loss.item(), entropy.item(), approx_kl.item(), 1] + [v.item() for v in v_losses]
            means = sums / sums[3]
            gamma1_used = gamma1
            if mode == "increasing":  # Eq. 23 once per update, for the next one
                gamma1 = gamma2 = increase_discount(gamma1, args.gamma2_init)

            # ---- 4. log, checkpoint ----
            dt = time.time() - t0
            elapsed += dt
            up_csv.writerow([global_step, update, gamma1_used, gamma2 if adaptive else gamma1_used, sigma, delta,
                             "" if adv1_mean is None else adv1_mean, "" if adv2_mean is None else adv2_mean, means[0], means[4],
                             means[5] if len(trained) == 2 else "", means[1], means[2], round(batch_size / dt, 1)])
            for f in files:
                f.flush()
            bar.update(batch_size)
            rets, lines = zip(*recent) if recent else ([np.nan], [np.nan])
            bar.set_postfix(sps=int(batch_size / dt), ret=f"{np.mean(rets):.2f}", lines=f"{np.mean(lines):.2f}",
                            g1=f"{gamma1_used:.4f}", refresh=False)
            if stop or update == num_updates or time.time() - last_ckpt > 60 * args.checkpoint_minutes:
                save_checkpoint()
                last_ckpt = time.time()
    finally:
        bar.close()
        for f in files:
            f.close()
        signal.signal(signal.SIGINT, old_handler)
        envs.close()
    summary = {"total_steps": global_step, "updates": update, "gamma1": gamma1, "gamma2": gamma2,
               "met_update": met_update, "wall_time_s": round(elapsed, 2)}
    if stop:
        print(f"interrupted: checkpoint at update {update} in {run_dir}; continue with --resume", file=sys.stderr)
        raise SystemExit(130)
    with open(os.path.join(run_dir, "final.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def play(args):
    """Watch the checkpoint's actor play one game (greedy actions), as ANSI text where it can."""
    ckpt = torch.load(args.play, weights_only=False)
    saved = Args(**ckpt["args"])
    if saved.env_id.startswith("Tetris"):
        import tetris  # noqa: F401
    env = gym.make(saved.env_id)
    if "ansi" in env.metadata.get("render_modes", []):
        env = gym.make(saved.env_id, render_mode="ansi")
    obs_dim = int(np.prod(env.observation_space.shape))
    actor = mlp(obs_dim, [int(h) for h in saved.hidden.split(",") if h], env.action_space.n, 0.01)
    actor.load_state_dict(ckpt["actor"])
    (obs, info), total, lines, steps, done = env.reset(seed=args.seed), 0.0, 0, 0, False
    while not done:
        with torch.no_grad():
            action = int(actor(torch.as_tensor(obs[None], dtype=torch.float32)).argmax())
        obs, reward, terminated, truncated, info = env.step(action)
        total, lines, steps, done = total + reward, lines + int(info.get("lines", 0)), steps + 1, terminated or truncated
        frame = env.render() if env.render_mode == "ansi" else ""
        print(f"\x1b[H\x1b[2J{frame}step {steps}  return {total:g}  lines {lines}", flush=True)
        time.sleep(0.05)
    env.close()


if __name__ == "__main__":
    cli_args = parse_args()
    play(cli_args) if cli_args.play else train(cli_args)
