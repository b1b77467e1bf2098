"""PPO with two critics and the adaptive discount factor (Kim et al., Sensors 2022, Algorithm A1).

    python ppo_adg.py --gamma adaptive --seed 1     # Algorithm A1 on Tetris-v0
    python ppo_adg.py --gamma 0.9 --seed 1          # plain PPO with a fixed discount, one critic
    python ppo_adg.py --gamma increasing --seed 1   # the Eq. 23 baseline
    python ppo_adg.py --gamma 0.99 --env-id CartPole-v1 --num-envs 4 --num-minibatches 4

Read it beside Algorithm A1 (paper, Appendix A): the arguments, the equations (Eq. 12, 13, 18,
23), the networks, the envs, the rollout and the PPO step (Eq. 16, 17), then `train`, whose loop
follows A1 line by line. Run management (folders, logs, checkpoints, signals, the progress bar)
is in run_folder.py. `python play.py RUN_FOLDER` watches a trained agent play.
"""
import functools
import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn

import run_folder
from run_folder import RunFolder, UserError, arg, check_device, check_sizes, parse_gamma, seed_torch

AGENT = "ppo_adg"


@dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A1), 'increasing' (Eq. 23) or a fixed "
                                 "discount in (0, 1)", check=parse_gamma)
    seed: int = arg(1, "seed of torch, numpy and the envs", at_least=0, at_most=2**31 - 1)
    env_id: str = arg("Tetris-v0", "Gymnasium id with a Discrete action space")
    total_steps: int | None = arg(2_000_000, "env steps over all envs, rounded up to whole "
                                             "updates (resume: the run's own)", positive=True)
    num_envs: int = arg(64, "parallel envs (the paper's parallel agents)", positive=True)
    num_steps: int = arg(128, "rollout length per env and update (T of Eq. 18)", positive=True)
    lr: float = arg(1e-3, "Adam learning rate (actor and critics)", positive=True)
    update_epochs: int = arg(4, "passes over each rollout", positive=True)
    num_minibatches: int = arg(16, "minibatches per pass", positive=True)
    clip_coef: float = arg(0.2, "PPO clip epsilon of Eq. 16", positive=True)
    ent_coef: float = arg(0.01, "entropy bonus (not in Eq. 16)", at_least=0)
    vf_coef: float = arg(0.5, "weight of the critic losses", positive=True)
    max_grad_norm: float = arg(0.5, "gradient-norm clip, per network (not in the paper)",
                               positive=True)
    gae_lambda: float = arg(1.0, "1.0 is Eq. 18; < 1 uses GAE(lambda)", at_least=0, at_most=1)
    critic_target: str = arg("td", "'td': Eq. 17's r + gamma_i V(s'); 'mc' (ablation): A1 line "
                                   "5's G_t(gamma_i)", choices=("td", "mc"))
    net: str = arg("auto", "'columns' (Tetris: Conv1d across the board's columns), 'mlp', or "
                           "'auto': columns on Tetris, mlp elsewhere",
                   choices=("auto", "columns", "mlp"))
    hidden: str = arg("64,64", "channels (columns) or hidden layer sizes (mlp) of the actor and "
                               "of each critic", check=check_sizes)
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)", positive=True)
    max_episode_steps: int | None = arg(None, "time limit per game (None: the env's; Tetris "
                                              "has none)", positive=True)
    eval_every: int = arg(1_000_000, "env steps between greedy evaluations (0: none)",
                          at_least=0)
    eval_episodes: int = arg(50, "games per evaluation, on boards seeded apart from training",
                             positive=True)
    eval_max_steps: int = arg(10_000, "cap on an evaluation game's length", positive=True)
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, "
                                         "SIGTERM and the end)", positive=True)
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)",
                             positive=True)
    device: str = arg("cpu", "'cpu', or 'cuda' for a GPU (results differ from cpu's in the "
                             "last digits)", choices=("cpu", "cuda"), check=check_device)
    progress: bool = arg(True, "a tqdm progress bar")


def check_relations(args):
    """The checks that relate two flags (each flag's own range is declared in Args)."""
    if (args.num_envs * args.num_steps) % args.num_minibatches != 0:
        raise UserError("--num-envs * --num-steps must be divisible by --num-minibatches")
    if not 0 < args.gamma1_init <= args.gamma2_init < 1:
        raise UserError("need 0 < --gamma1-init <= --gamma2-init < 1")


def parse_args(argv=None):
    """Args from the command line (run_folder.parse_args); checked when the run starts."""
    return run_folder.parse_args(Args, argv, __doc__.split("\n")[0])


# ---- the adaptive discount factor: Eq. 13, 12, 23 and the advantage of Eq. 18 -------------------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t, which damps Eq. 12's step while
    the critic's TD error still moves a lot; 1 at the first update, delta floored at eps."""
    if delta_prev is None:
        return 1.0
    return 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12 (A1 lines 7-13): gamma1 up by c / sigma if mean A(gamma1) < mean A(gamma2),
    gamma2 down by c / sigma if greater, nothing if they are equal or gamma1 == gamma2."""
    if gamma1 >= gamma2 or adv1_mean == adv2_mean:
        return gamma1, gamma2
    step = c / sigma
    # departs from Eq. 12: a step stops at the other discount (the paper's gamma1 <= gamma2,
    # section 4.1), so the two meet exactly and the rule is over
    if adv1_mean < adv2_mean:
        return min(gamma1 + step, gamma2), gamma2
    return gamma1, max(gamma2 - step, gamma1)


def increase_discount(gamma, final=0.99):
    """Eq. 23, the 'progressively increasing' baseline: gamma <- 1 - 0.98 (1 - gamma), up to
    its final value 0.99."""
    return min(1.0 - 0.98 * (1.0 - gamma), final)


def advantages(rewards, values, last_value, terminated, gamma, lam=1.0, cut_values=None):
    """Eq. 18 (A1 lines 5-6) on a (T, N) rollout, in float64, with r_t = rewards[t], the reward
    of step t (the paper's r_{t+1}):

        A_t(gamma) = r_t + gamma r_{t+1} + ... + gamma^{T-1-t} r_{T-1} + gamma^{T-t} V(s_T) - V(s_t)

    with last_value = V(s_T) of shape (N,). terminated[t, n]: step t ended env n's game, so
    nothing is bootstrapped across it. cut_values[t, n]: V(final obs) where a time limit cut
    the game at step t, which is not a game over: gamma V(final obs) joins that step's reward.
    lam = 1 is Eq. 18; lam < 1 is GAE(lambda); lam = 0 gives the one-step TD errors."""
    rewards = np.asarray(rewards, np.float64)
    if cut_values is not None:
        rewards = rewards + gamma * cut_values
    values = np.asarray(values, np.float64)
    not_done = 1.0 - np.asarray(terminated, np.float64)
    adv = np.zeros_like(values)
    next_value = np.asarray(last_value, np.float64)
    running = 0.0
    for t in reversed(range(len(rewards))):
        # departs from Eq. 18: the sum holds all T - t rewards from s_t, up to rewards[T-1] (the
        # paper's r_T), where the printed sum stops one reward short, at its r_{T-1}; V(s_T) so
        # weighs gamma^{T-t}, not the printed gamma^{T-1-t} (docs/departures.md: 4.625, not 4.25)
        td_error = rewards[t] + gamma * not_done[t] * next_value - values[t]
        running = td_error + gamma * lam * not_done[t] * running
        adv[t] = running
        next_value = values[t]
    return adv


class Rollout:
    """A1 line 4's M = T * N samples, one row per step t, one column per env; critic i's are
    values[i], cut_values[i] and last_values[i] (critic 2's while it trains)."""

    def __init__(self, T, N, obs_space):
        self.obs = np.zeros((T, N) + obs_space.shape, obs_space.dtype)
        self.actions = np.zeros((T, N), np.int64)
        self.logprobs = np.zeros((T, N), np.float32)  # log pi_phi_old(a_t | s_t)
        self.rewards = np.zeros((T, N))
        self.dones = np.zeros((T, N), bool)  # step t ended env n's game (game over or cut)
        self.values = np.zeros((2, T, N), np.float32)  # V_psi_i(s_t)
        self.cut_values = np.zeros((2, T, N), np.float32)  # V_psi_i(final obs) at a time limit
        self.last_values = np.zeros((2, N), np.float32)  # V_psi_i(s_T)


def advantage(rollout, i, gamma, lam):
    """A_t(gamma) of Eq. 18 (GAE(lam) for lam < 1) from critic i's values on the rollout."""
    return advantages(rollout.rewards, rollout.values[i], rollout.last_values[i], rollout.dones,
                      gamma, lam, rollout.cut_values[i])


def td_errors(rollout, i, gamma):
    """Critic i's one-step TD errors r_t + gamma V_psi_i(s_{t+1}) - V_psi_i(s_t) (Eq. 13, 17)."""
    return advantage(rollout, i, gamma, 0.0)


def critic_target(rollout, i, gamma, args):
    """Critic i's regression target: Eq. 17's r_t + gamma V_psi_i(s_{t+1}) (--critic-target td),
    or A1 line 5's G_t(gamma) (mc, the ablation)."""
    if args.critic_target == "td":
        return td_errors(rollout, i, gamma) + rollout.values[i]
    return advantage(rollout, i, gamma, args.gae_lambda) + rollout.values[i]


# ---- networks: the policy phi and the critics psi_1, psi_2 --------------------------------------
def layer_init(layer, gain=np.sqrt(2)):
    """CleanRL's init: orthogonal weights of the given gain, zero biases."""
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


def mlp(in_dim, hidden, out_dim, out_gain):
    """A tanh MLP on the flattened observation."""
    sizes = [in_dim, *hidden]
    layers = [nn.Flatten()]
    for size_in, size_out in zip(sizes, sizes[1:]):
        layers.append(layer_init(nn.Linear(size_in, size_out)))
        layers.append(nn.Tanh())
    layers.append(layer_init(nn.Linear(sizes[-1], out_dim), out_gain))
    return nn.Sequential(*layers)


class ColumnNet(nn.Module):
    """Tetris's (2, rows, cols) observation (board, piece) read column by column.

    Conv1d layers (kernel 3, ReLU, `widths` channels) run across the columns; a column's cells
    are its channels, and the piece image, through a linear layer, joins every column's first
    layer. The actor's head scores slot s's 4 rotations from columns s and s + 1 (36 logits,
    9 * rotation + slot as tetris.py numbers them); a critic's head is linear over all columns."""

    def __init__(self, obs_shape, widths, out_dim, out_gain):
        super().__init__()
        _, rows, cols = obs_shape
        self.is_actor = out_dim > 1
        self.board = nn.Conv1d(rows, widths[0], 3, padding=1)
        self.piece = nn.Linear(rows * cols, widths[0])
        layers = []
        for channels_in, channels_out in zip(widths, widths[1:]):
            layers.append(nn.Conv1d(channels_in, channels_out, 3, padding=1))
            layers.append(nn.ReLU())
        self.body = nn.Sequential(*layers)
        if self.is_actor:
            self.head = nn.Conv1d(widths[-1], 4, 2)
        else:
            self.head = nn.Linear(widths[-1] * cols, 1)
        for layer in self.modules():  # initialised once all are built, the head (built last) last
            if isinstance(layer, (nn.Linear, nn.Conv1d)) and layer is not self.head:
                layer_init(layer)
        layer_init(self.head, out_gain)

    def forward(self, x):
        """(B, 2, rows, cols) -> (B, 36) logits, or (B, 1) values."""
        board = self.board(x[:, 0])
        piece = self.piece(x[:, 1].flatten(1))
        features = self.body(torch.relu(board + piece[:, :, None]))
        if self.is_actor:
            return self.head(features).flatten(1)
        return self.head(features.flatten(1))


def make_net(args, obs_shape, out_dim):
    """The actor (out_dim = the number of actions, a near-uniform first policy) or a critic
    (out_dim = 1). The paper does not give its network."""
    hidden = [int(size) for size in args.hidden.split(",")]
    if out_dim == 1:
        out_gain = 1.0
    else:
        out_gain = 0.01
    use_mlp = args.net == "mlp" or (args.net == "auto" and args.env_id != "Tetris-v0")
    if use_mlp:
        return mlp(int(np.prod(obs_shape)), hidden, out_dim, out_gain)
    tetris_shaped = len(obs_shape) == 3 and obs_shape[0] == 2
    if not tetris_shaped or out_dim not in (1, 4 * (obs_shape[2] - 1)):
        raise UserError(f"--net columns needs Tetris-v0's observation and actions, not "
                        f"{obs_shape} and {out_dim}")
    return ColumnNet(obs_shape, hidden, out_dim, out_gain)


def sample_actions(logits):
    """An action per row of logits, and its log-probability, by inverse-CDF sampling: one uniform
    draw against the cumulative probabilities."""
    logprobs = torch.log_softmax(logits, -1)
    # not torch.distributions.Categorical: from the same seed it draws other actions, so every
    # run's logs would change, and it is 6x slower at (64, 36), 294 us against 47 (docs/agents.md)
    uniform = torch.rand(len(logits), 1, device=logits.device)
    below = logprobs.exp().cumsum(-1) < uniform
    n_actions = logits.shape[-1]
    action = below.sum(-1, keepdim=True).clamp_(max=n_actions - 1)  # round-off near 1
    logprob = logprobs.gather(1, action).squeeze(1)
    return action.squeeze(1), logprob


def value_of(critic, obs, device):
    """V(obs) of a batch of observations, as a NumPy array (called under no_grad)."""
    obs = torch.as_tensor(obs, dtype=torch.float32, device=device)
    return critic(obs).squeeze(-1).cpu().numpy()


# ---- envs ----------------------------------------------------------------------------------------
def make_envs(env_id, num_envs, max_episode_steps=None):
    """Tetris-v0: its batched vector env. Any other id: a SyncVectorEnv that, like it, resets a
    finished env in the same step (the obs after a game over is the next game's, the last one
    in info["final_obs"]). Both pickle whole, so a checkpoint saves them mid-game."""
    if env_id == "Tetris-v0":
        import tetris
        return tetris.TetrisVectorEnv(num_envs, max_episode_steps)
    if env_id not in gym.registry:
        raise UserError(f"--env-id: no registered Gymnasium env {env_id!r}")
    # a partial, not a closure, so that the vector env pickles; None: the env's own limit
    make_env = functools.partial(gym.make, env_id, max_episode_steps=max_episode_steps)
    same_step = gym.vector.AutoresetMode.SAME_STEP
    envs = gym.vector.SyncVectorEnv([make_env] * num_envs, autoreset_mode=same_step)
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        envs.close()
        raise UserError(f"ppo_adg.py needs a Discrete action space, {env_id} has "
                        f"{envs.single_action_space}: train it with sac_adg.py")
    return envs


# ---- logs and the loop's state -------------------------------------------------------------------
LOG_COLUMNS = {
    "episodes": ["global_step", "episode_return", "lines", "length"],
    "updates": ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv_gamma1",
                "adv_gamma2", "adv1_mean", "adv2_mean", "policy_loss", "value_loss1",
                "value_loss2", "entropy", "approx_kl", "sps"],
    "evals": ["global_step", "episode", "episode_return", "lines", "length", "capped",
              "train_cpu_s"],
}
EVAL_SEED = 1_000_000  # evaluation game k is seeded seed + EVAL_SEED + k: never a training board


@dataclass
class LoopState:
    """What the training loop carries from one update to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    adapting: bool  # Eq. 12 still runs: adaptive mode, and gamma1 has not met gamma2
    np_rng: np.random.Generator  # minibatch order
    next_obs: np.ndarray
    episode: np.ndarray  # (N, 3): return, lines and length of each env's game so far
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    met_update: int | None = None  # the update at which gamma1 met gamma2
    met_step: int | None = None
    update: int = 0
    global_step: int = 0
    wall_time: float = 0.0  # seconds spent training, over all sessions
    cpu_time: float = 0.0  # CPU seconds spent training (evaluations left out)


def initial_discounts(mode, args):
    """A1 line 1: gamma1 = 0.5, gamma2 = 0.99 to adapt; Eq. 23 starts from 0.5; a fixed gamma
    is both (gamma2 is then only logged)."""
    if mode == "adaptive":
        return args.gamma1_init, args.gamma2_init
    if mode == "increasing":
        return args.gamma1_init, args.gamma1_init
    return mode, mode


def finished_games(episode, reward, done, info):
    """Add one vector step to `episode` (each env's return, lines and length so far); return
    [(env index, {"episode_return", "lines", "length"})] of the games that ended, and zero their
    rows. Tetris reports a game's last lines in info["final_info"] (the reset zeroes them)."""
    lines = info.get("lines", np.zeros(len(done), np.int64))
    final_info = info.get("final_info", {})
    if "lines" in final_info:
        lines = np.where(done, final_info["lines"], lines)
    episode += np.stack([reward, lines, np.ones(len(done))], axis=1)
    ended = []
    for i in np.flatnonzero(done):
        game = dict(episode_return=float(episode[i, 0]), lines=int(episode[i, 1]),
                    length=int(episode[i, 2]))
        ended.append((i, game))
    episode[done] = 0.0
    return ended


@torch.no_grad()
def evaluate(actor, args):
    """--eval-episodes greedy games (the most probable action), one per env, on boards seeded
    apart from training, each cut at --eval-max-steps (or a shorter time limit). Returns
    evals.csv's rows ({"episode", "episode_return", "lines", "length", "capped"}) and their
    summary in words. Draws none of training's random numbers."""
    limit = args.eval_max_steps
    for other_limit in (args.max_episode_steps, gym.spec(args.env_id).max_episode_steps):
        if other_limit:
            limit = min(limit, other_limit)
    envs = make_envs(args.env_id, args.eval_episodes, limit)
    obs = envs.reset(seed=args.seed + EVAL_SEED)[0]
    episode = np.zeros((args.eval_episodes, 3))
    games = {}
    while len(games) < args.eval_episodes:
        logits = actor(torch.as_tensor(obs, dtype=torch.float32, device=args.device))
        action = logits.argmax(-1).cpu().numpy()
        obs, reward, terminated, truncated, info = envs.step(action)
        for i, game in finished_games(episode, reward, terminated | truncated, info):
            if i not in games:  # each env's first game only
                capped = bool(truncated[i] and not terminated[i])
                games[i] = dict(episode=int(i), **game, capped=capped)
    envs.close()
    rows = [games[i] for i in range(args.eval_episodes)]
    mean_lines = np.mean([row["lines"] for row in rows])
    return rows, f"{mean_lines:.2f} greedy lines per game"


# ---- A1 line 4: the rollout; A1 line 15: the PPO step ----------------------------------------
@torch.no_grad()
def sample_rollout(envs, actor, critics, state, rollout, run, device):
    """A1 line 4: T steps of the N envs with the current policy into `rollout`, with the values
    of the critics in use; each finished game is a row of episodes.csv."""
    T, N = rollout.rewards.shape
    for t in range(T):
        rollout.obs[t] = state.next_obs
        obs = torch.as_tensor(state.next_obs, dtype=torch.float32, device=device)
        action, logprob = sample_actions(actor(obs))
        rollout.logprobs[t] = logprob.cpu().numpy()
        for i, critic in enumerate(critics):
            rollout.values[i, t] = value_of(critic, obs, device)
        action = action.cpu().numpy()
        rollout.actions[t] = action
        state.next_obs, reward, terminated, truncated, info = envs.step(action)
        rollout.rewards[t] = reward
        rollout.dones[t] = terminated | truncated
        rollout.cut_values[:, t] = 0.0
        cut = np.flatnonzero(truncated & ~terminated)
        if len(cut) > 0:  # a time limit is not a game over: bootstrap at the cut
            final_obs = np.stack(info["final_obs"][cut])
            for i, critic in enumerate(critics):
                rollout.cut_values[i, t, cut] = value_of(critic, final_obs, device)
        state.global_step += N
        for _env, game in finished_games(state.episode, reward, rollout.dones[t], info):
            run.log("episodes", global_step=state.global_step, **game)
    for i, critic in enumerate(critics):
        rollout.last_values[i] = value_of(critic, state.next_obs, device)  # V_psi_i(s_T)


def critics_in_use(critic1, critic2, state):
    """Both critics while Eq. 12 runs; critic 1 alone once gamma1 has met gamma2."""
    if state.adapting:
        return [critic1, critic2]
    return [critic1]


def flatten(array, device, dtype=torch.float32):
    """(T, N, ...) -> (T * N, ...), as a tensor on the device."""
    rows = array.shape[0] * array.shape[1]
    return torch.as_tensor(array.reshape((rows,) + array.shape[2:]), dtype=dtype, device=device)



def ppo_update(actor, critics, optimizer, rollout, adv1, targets, np_rng, args):
    """A1 line 15: --update-epochs passes over the rollout's M rows in minibatches, each one
    gradient step on Eq. 16's clipped objective for adv1 = A_t(gamma1) (as a loss) and on each
    critic's squared error to its target (Eq. 17). Returns {updates.csv column: its mean over
    the minibatches}: policy_loss, value_loss1, value_loss2 (while critic 2 trains), entropy
    and approx_kl."""
    obs_all = flatten(rollout.obs, args.device)
    actions = flatten(rollout.actions, args.device, torch.int64)
    old_logprobs = flatten(rollout.logprobs, args.device)  # log pi_phi_old(a_t | s_t)
    adv1 = flatten(adv1, args.device)
    targets = [flatten(target, args.device) for target in targets]
    batch_size = len(actions)
    minibatch_size = batch_size // args.num_minibatches
    losses = []
    for _epoch in range(args.update_epochs):
        order = torch.as_tensor(np_rng.permutation(batch_size), device=args.device)
        for indices in order.split(minibatch_size):
            obs = obs_all[indices]
            logprobs_all = torch.log_softmax(actor(obs), -1)
            logprob = logprobs_all.gather(1, actions[indices, None]).squeeze(1)
            log_ratio = logprob - old_logprobs[indices]
            ratio = log_ratio.exp()  # rho_t(phi) of Eq. 16
            entropy = -(logprobs_all.exp() * logprobs_all).sum(-1).mean()
            adv = adv1[indices]
            # departs from Eq. 16: A(gamma1) is normalised per minibatch, as CleanRL's PPO does
            # (Eq. 12 compares the raw means)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            clipped_ratio = ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)
            policy_loss = torch.max(-adv * ratio, -adv * clipped_ratio).mean()  # Eq. 16
            value_losses = []
            for critic, target in zip(critics, targets):
                value = critic(obs).squeeze(-1)
                value_losses.append(0.5 * ((value - target[indices]) ** 2).mean())  # Eq. 17
            # departs from Eq. 16: an entropy bonus joins the objective (CleanRL's PPO); the
            # nets are separate, so the critics' weight vf_coef only scales their gradients
            loss = policy_loss - args.ent_coef * entropy + args.vf_coef * sum(value_losses)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            for net in [actor] + critics:
                # departs from Eq. 16 and 17: each net's gradient norm is clipped (CleanRL's PPO)
                nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
            optimizer.step()
            approx_kl = ((ratio - 1) - log_ratio).mean()  # Schulman's k3 estimator, logged only
            value_loss_items = [value_loss.item() for value_loss in value_losses]
            losses.append([policy_loss.item(), *value_loss_items, entropy.item(),
                           approx_kl.item()])
    value_names = [f"value_loss{i + 1}" for i in range(len(critics))]
    names = ["policy_loss", *value_names, "entropy", "approx_kl"]
    return dict(zip(names, np.mean(losses, axis=0).tolist()))


# ---- training: Algorithm A1 ---------------------------------------------------------------------
def open_run(args):
    """This agent's RunFolder (run_folder.py): a new run, or the resumed one."""
    return RunFolder(args, AGENT, LoopState, check_relations, LOG_COLUMNS)


def train(args):
    """Algorithm A1 (adaptive), or PPO with a fixed or Eq. 23 discount; returns final.json."""
    run = open_run(args)
    args = run.args  # the arguments in force: a resume's are the run's own (run_folder.py)
    seed_torch(args.seed, args.torch_threads)
    mode = parse_gamma(args.gamma)
    T = args.num_steps
    N = args.num_envs
    num_updates = math.ceil(args.total_steps / (T * N))  # rounded up: never less than asked
    if run.resuming:
        envs = run.saved_env()  # mid-game, as the checkpoint saved it
    else:
        envs = make_envs(args.env_id, N, args.max_episode_steps)
    obs_shape = envs.single_observation_space.shape
    n_actions = envs.single_action_space.n

    # A1 line 1: the discount factors gamma1 = 0.5 and gamma2 = 0.99 (a resumed run: its
    # checkpoint's, below)
    gamma1, gamma2 = initial_discounts(mode, args)

    # A1 line 2: the network parameters phi (actor), psi_1 and psi_2 (critics; psi_2 to adapt)
    actor = make_net(args, obs_shape, n_actions).to(args.device)
    critic1 = make_net(args, obs_shape, 1).to(args.device)
    nets = {"actor": actor, "critic1": critic1}
    critic2 = None
    if mode == "adaptive":
        critic2 = make_net(args, obs_shape, 1).to(args.device)
        nets["critic2"] = critic2
    parameters = [p for net in nets.values() for p in net.parameters()]
    optimizer = torch.optim.Adam(parameters, lr=args.lr, eps=1e-5, fused=True)

    if run.resuming:  # the loop's state: the checkpoint's, or a new one
        state = run.load_checkpoint(optimizer=optimizer, **nets)
    else:
        state = LoopState(gamma1=gamma1, gamma2=gamma2, adapting=mode == "adaptive",
                          np_rng=np.random.default_rng(args.seed),
                          next_obs=envs.reset(seed=args.seed)[0], episode=np.zeros((N, 3)))
    rollout = Rollout(T, N, envs.single_observation_space)
    run.start(state, num_updates * T * N, envs, optimizer=optimizer, **nets)
    with run.catch_stop_signals():
        while state.update < num_updates and not run.stop_requested:  # A1 line 3
            state.update += 1

            # ---- A1 line 4: sample M = T * N transitions with the current policy ----
            sampled_critics = critics_in_use(critic1, critic2, state)
            sample_rollout(envs, actor, sampled_critics, state, rollout, run, args.device)

            # ---- A1 lines 5-6: A_t(gamma_i) of Eq. 18, each critic at its own gamma_i ----
            compared = {}  # updates.csv: the two means and the discounts they are measured at
            if state.adapting:
                adv1 = advantage(rollout, 0, state.gamma1, args.gae_lambda)
                adv2 = advantage(rollout, 1, state.gamma2, args.gae_lambda)
                adv1_mean = float(adv1.mean())  # (1/M) sum A_t(gamma1), raw
                adv2_mean = float(adv2.mean())
                compared = dict(adv_gamma1=state.gamma1, adv_gamma2=state.gamma2,
                                adv1_mean=adv1_mean, adv2_mean=adv2_mean)

            # the increasing baseline instead: Eq. 23 once per update (epoch), from the second on
            if mode == "increasing" and state.update > 1:
                state.gamma1 = increase_discount(state.gamma1, args.gamma2_init)
                state.gamma2 = state.gamma1

            # ---- A1 lines 7-13: gamma1 up or gamma2 down by c / sigma (Eq. 12, 13) ----
            # departs from Eq. 13: delta_t is the rollout's mean squared TD error of critic 1,
            # where the paper writes one transition's (r_t + gamma V(s_t+1) - V(s_t))^2
            delta = float(np.mean(td_errors(rollout, 0, state.gamma1) ** 2))
            sigma = correction(state.delta_prev, delta)
            state.delta_prev = delta
            if state.adapting:
                state.gamma1, state.gamma2 = adapt_discounts(state.gamma1, state.gamma2,
                                                             adv1_mean, adv2_mean, sigma, args.c)
                if state.gamma1 == state.gamma2:  # met: the rule is over, critic 2 retires
                    state.adapting = False
                    state.met_update = state.update
                    state.met_step = state.global_step

            # ---- A1 lines 14-15: train the policy on A(gamma1), at the gamma1 just set ----
            adv1 = advantage(rollout, 0, state.gamma1, args.gae_lambda)  # anew, at the new gamma1
            critics = critics_in_use(critic1, critic2, state)
            gammas = [state.gamma1, state.gamma2]
            targets = [critic_target(rollout, i, gammas[i], args) for i in range(len(critics))]
            losses = ppo_update(actor, critics, optimizer, rollout, adv1, targets, state.np_rng,
                                args)

            # ---- log (gamma1, gamma2 after this update's step); evaluate, checkpoint when due ----
            run.log("updates", global_step=state.global_step, update=state.update,
                    gamma1=state.gamma1, gamma2=state.gamma2, sigma=sigma, delta=delta,
                    **compared, **losses, sps=run.steps_per_second(state.global_step))
            run.end_iteration(state, T * N, finished=state.update == num_updates,
                              status=f"gamma1 {state.gamma1:.4f}",
                              evaluate=lambda: evaluate(actor, args))
    envs.close()
    return run.finish(state)


def main(argv=None):
    return run_folder.run_main(train, parse_args, AGENT, argv)


if __name__ == "__main__":
    main()
