"""SAC with the adaptive discount factor (Kim et al., Sensors 2022, section 4.3, Algorithm A2).

    python sac_adg.py --gamma adaptive --seed 1     # Algorithm A2 on PlanarArm-v0
    python sac_adg.py --gamma 0.98 --seed 1         # a fixed discount
    python sac_adg.py --gamma increasing --seed 1   # the Eq. 23 baseline
    python sac_adg.py --gamma adaptive --env-id PlanarArmContinuing-v0

The paper's SAC is the value-network form of Haarnoja et al. 2018: per discount gamma_i a state
value net V_psi_i (Eq. 19) and Q nets Q_theta_i (Eq. 20), and one policy pi_phi trained on
Q_theta_1 (Eq. 21). Read it beside Algorithm A2 (paper, Appendix A): the arguments, the
equations (Eq. 12, 13, 20, 23), the networks, the env, the replay memory D and its hindsight
copies, the loop's state and the evaluation, the gradient step (Eq. 19-22, A2 lines 5-15), then
`train`, whose loop follows A2 line by line. Run management (folders, logs, checkpoints,
signals, the progress bar) is in run_folder.py; why each default is what it is, and what was
measured, is in docs/agents.md. `python play.py RUN_FOLDER` renders a trained agent.
"""
import copy
import dataclasses
import json
import math
from collections import deque
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

import run_folder
from run_folder import (RunFolder, UserError, arg, check_device, check_env_kwargs, check_sizes,
                        parse_gamma, seed_torch)

AGENT = "sac_adg"
ARM_IDS = ("PlanarArm-v0", "PlanarArmContinuing-v0")


# Each default's reason and its measurements: docs/agents.md, "Defaults" of the SAC section.
@dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A2), 'increasing' (Eq. 23) or a fixed "
                                 "discount in (0, 1)", check=parse_gamma)
    seed: int = arg(1, "seed of torch, numpy and the env", at_least=0, at_most=2**31 - 1)
    env_id: str = arg("PlanarArm-v0", "Gymnasium id with a Box action space")
    total_steps: int | None = arg(60_000, "env steps (= gradient steps after learning starts; "
                                          "resume: the run's own)", positive=True)
    learning_starts: int = arg(2_000, "uniform-random steps that fill the buffer before updates",
                               positive=True)
    buffer_size: int = arg(1_000_000, "replay capacity (rows: a transition and its hindsight "
                                      "copies)", positive=True)
    batch_size: int = arg(128, "transitions per gradient step (M of A2 line 4)", positive=True)
    hidden: str = arg("128,128", "hidden layer sizes of every net, comma-separated",
                      check=check_sizes)
    policy_lr: float = arg(3e-4, "Adam learning rate of the policy", positive=True)
    q_lr: float = arg(1e-3, "Adam learning rate of the V and Q nets", positive=True)
    # the paper gives Eq. 19's constant alpha no value: 0.015, the arm search's (docs/agents.md)
    alpha: float = arg(0.015, "entropy weight (a constant, as in the paper's Eq. 19)", at_least=0)
    autotune_alpha: bool = arg(False, "tune alpha toward an entropy of -dim(A) (Haarnoja et al. "
                                      "2019; not in the paper), starting from --alpha")
    gradient_steps: int = arg(1, "gradient steps per env step after learning starts",
                              positive=True)
    her_relabels: int | None = arg(None, "hindsight copies of each transition stored in D "
                                         "(Andrychowicz et al. 2017; not in the paper); None: "
                                         "4 on the arm ids, 0 elsewhere; 0: the paper's replay",
                                   at_least=0, at_most=999)
    her_arrival_goal: str = arg("drawn", "what follows a copy's arrival on the continuing arm: "
                                         "'drawn', a goal drawn as the env draws one; 'sent', "
                                         "the goal the arm was sent to (the earlier copies, an "
                                         "ablation)", choices=("drawn", "sent"))
    twin_q: bool = arg(True, "two Q nets per discount, their minimum used (Haarnoja et al. "
                             "2018; not in the paper)")
    tau: float = arg(0.005, "Polyak rate of the target V nets (not in the paper)", positive=True,
                     at_most=1)
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)", positive=True)
    adapt_every: int = arg(100, "gradient steps per epoch, the paper's unspecified 'epoch' "
                                "(Eq. 12, 23; a row of updates.csv)", positive=True)
    max_episode_steps: int | None = arg(None, "time limit of a training episode, bootstrapped at "
                                              "the cut (None: the env id's own, 100 episodic "
                                              "and 5000 continuing on the arm); evaluation "
                                              "episodes keep --eval-max-steps", positive=True)
    env_kwargs: str = arg("{}", "more env arguments as JSON, e.g. '{\"noise_std\": 0.1}' (see "
                                "arm_env.ArmEnv)", check=check_env_kwargs)
    eval_every: int = arg(5_000, "env steps between greedy evaluations, and one at the end "
                                 "(0: none)", at_least=0)
    eval_episodes: int = arg(10, "episodes per evaluation (the paper's 10 test episodes), "
                                 "seeded apart from training", positive=True)
    eval_max_steps: int = arg(1_000, "cap on an evaluation episode's length (or the env id's "
                                     "own time limit, if shorter)", positive=True)
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, "
                                         "SIGTERM and the end)", positive=True)
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)",
                             positive=True)
    device: str = arg("cpu", "'cpu' or 'cuda': where the nets and their tensors live",
                      choices=("cpu", "cuda"), check=check_device)
    progress: bool = arg(True, "a tqdm progress bar")


def check_relations(args):
    """The checks that relate two flags (each flag's own range is declared in Args)."""
    if args.learning_starts >= args.total_steps:
        raise UserError(f"--learning-starts {args.learning_starts} must be below --total-steps "
                        f"{args.total_steps}, or no gradient step would run")
    if args.buffer_size < args.learning_starts:
        raise UserError(f"--buffer-size {args.buffer_size} must hold the --learning-starts "
                        f"{args.learning_starts} warm-up transitions")
    if args.batch_size > args.buffer_size:
        raise UserError(f"--batch-size {args.batch_size} must not exceed --buffer-size "
                        f"{args.buffer_size}")
    if args.her_relabels and args.env_id not in ARM_IDS:
        raise UserError(f"--her-relabels needs a goal the agent can rewrite: an arm id "
                        f"({', '.join(ARM_IDS)}), not {args.env_id}")
    if args.autotune_alpha and not args.alpha > 0:
        raise UserError("--autotune-alpha tunes log alpha, so it needs a starting --alpha > 0")
    if not 0 < args.gamma1_init <= args.gamma2_init < 1:
        raise UserError("need 0 < --gamma1-init <= --gamma2-init < 1")


def hindsight_copies(args):
    """--her-relabels as a number: the value given, or (None) 4 on the arm ids and 0 elsewhere."""
    if args.her_relabels is not None:
        return args.her_relabels
    if args.env_id in ARM_IDS:
        return 4
    return 0


def q_nets_per_set(args):
    """Q nets per critic set: 2 with --twin-q (Haarnoja et al. 2018), the paper's 1 without."""
    if args.twin_q:
        return 2
    return 1


def parse_args(argv=None):
    """Args from the command line (run_folder.parse_args); checked when the run starts."""
    return run_folder.parse_args(Args, argv, __doc__.split("\n")[0])


# ---- the adaptive discount factor: Eq. 13, 12, 23 (as in ppo_adg.py) and Eq. 20's target ------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t, which damps Eq. 12's step while
    V_psi1's TD error still moves a lot; 1 at the first epoch, delta floored at eps."""
    if delta_prev is None:
        return 1.0
    return 1.0 + abs(delta_prev - delta) / max(delta, eps)


def adapt_discounts(gamma1, gamma2, adv1_mean, adv2_mean, sigma, c):
    """Eq. 12 (A2 lines 6-12): gamma1 up by c / sigma if mean A(gamma1) < mean A(gamma2),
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


def soft_q_target(reward, terminated, v_next, gammas):
    """Eq. 20's target r + gamma_i V(s') for each critic set i (v_next: K x B, gammas: K x 1).
    A collision ends the episode (terminated), so nothing is bootstrapped past it; a time limit
    is not an end of the task, so it is."""
    return reward + gammas * (1.0 - terminated) * v_next


# ---- networks: the policy phi, the value nets psi_i and the Q nets theta_i ---------------------
class Critics(nn.Module):
    """K ReLU MLPs n_in -> hidden -> 1, stacked into one weight tensor per layer so that one
    batched matmul runs all K (a critic set per discount gamma_i, twin Q nets in each).
    An implementation choice: K separate nets compute the same."""

    def __init__(self, k, n_in, hidden):
        super().__init__()
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        sizes = [n_in, *hidden, 1]
        for size_in, size_out in zip(sizes, sizes[1:]):
            bound = 1.0 / math.sqrt(size_in)  # nn.Linear's default init
            weight = torch.empty(k, size_in, size_out).uniform_(-bound, bound)
            self.weights.append(nn.Parameter(weight))
            bias = torch.empty(k, 1, size_out).uniform_(-bound, bound)
            self.biases.append(nn.Parameter(bias))

    def forward(self, x, k, detach=False):
        """x: B x n_in -> k x B, from the first k nets (the sets still training).
        detach: no gradient reaches the nets' weights (Eq. 21 moves pi through Q, not Q)."""
        h = x.expand(k, -1, -1)
        last = len(self.weights) - 1
        for i in range(len(self.weights)):
            weight = self.weights[i][:k]
            bias = self.biases[i][:k]
            if detach:
                weight = weight.detach()
                bias = bias.detach()
            h = torch.baddbmm(bias, h, weight)
            if i < last:
                h = F.relu(h)
        return h.squeeze(-1)


def q_values(qf, obs_action, k, n_q, detach=False):
    """Q_theta_i(s, a) of the first k critic sets, k x n_q x B: set i's n_q Q nets are qf's nets
    i * n_q to i * n_q + n_q - 1. detach: as Critics.forward."""
    return qf(obs_action, k * n_q, detach).unflatten(0, (k, n_q))


def smaller_twin(q):
    """Each set's smallest Q value, k x B, from q_values' k x n_q x B (n_q = 1: its one Q)."""
    return q.min(dim=1).values


LOG_STD_MIN = -5.0  # the policy's log standard deviation is squashed into [-5, 2]
LOG_STD_MAX = 2.0


class Actor(nn.Module):
    """pi_phi: a Gaussian squashed by tanh into the action box."""

    def __init__(self, n_obs, n_act, hidden, low, high):
        super().__init__()
        sizes = [n_obs, *hidden]
        layers = []
        for size_in, size_out in zip(sizes, sizes[1:]):
            layers.append(nn.Linear(size_in, size_out))
            layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers, nn.Linear(hidden[-1], 2 * n_act))
        self.register_buffer("scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
        self.register_buffer("bias", torch.tensor((high + low) / 2.0, dtype=torch.float32))

    def dist(self, obs):
        """The Gaussian's mean and log standard deviation before the squash."""
        mean, log_std = self.net(obs).chunk(2, -1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1)
        return mean, log_std

    def log_prob(self, mean, log_std, u=None, action=None):
        """log pi(a|s) of a = tanh(u) * scale + bias, given u or a (change of variables)."""
        if u is None:
            unit = (action - self.bias) / self.scale
            u = torch.atanh(unit.clamp(-1 + 1e-6, 1 - 1e-6))
        std = log_std.exp()
        gauss = -0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        squash = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u)) + torch.log(self.scale)
        return (gauss - squash).sum(-1)

    def sample(self, obs):
        """a ~ pi(.|s), reparameterised so that Eq. 21 has a gradient: (a, log pi(a|s), the
        Gaussian's mean and log std)."""
        mean, log_std = self.dist(obs)
        u = mean + log_std.exp() * torch.randn_like(mean)
        action = torch.tanh(u) * self.scale + self.bias
        return action, self.log_prob(mean, log_std, u), mean, log_std

    @torch.no_grad()
    def act(self, obs, deterministic=False):
        """One env action from a NumPy observation; deterministic: tanh of the mean, no RNG."""
        obs = torch.as_tensor(obs, dtype=torch.float32, device=self.scale.device)
        mean, log_std = self.dist(obs[None])
        if deterministic:
            u = mean
        else:
            u = mean + log_std.exp() * torch.randn_like(mean)
        action = torch.tanh(u) * self.scale + self.bias
        return action[0].cpu().numpy()


class Temperature(nn.Module):
    """log alpha, tuned with --autotune-alpha so that the policy's entropy nears -dim(A)."""

    def __init__(self, alpha, n_act):
        super().__init__()
        self.log_alpha = nn.Parameter(torch.tensor(math.log(max(alpha, 1e-8))))
        self.target_entropy = -float(n_act)

    def step(self, logp_pi, optimizer):
        """One Adam step on Haarnoja et al. 2019's loss: alpha up while the entropy -log pi is
        below its target."""
        optimizer.zero_grad(set_to_none=True)
        (-(self.log_alpha * (logp_pi.detach() + self.target_entropy)).mean()).backward()
        optimizer.step()


def entropy_weight(args, temperature):
    """alpha: the paper's constant --alpha, or its value tuned by the Temperature."""
    if temperature is None:
        return args.alpha
    return temperature.log_alpha.exp().item()


@torch.no_grad()
def polyak_update(target, net, tau):
    """The target net's weights a step tau toward the net's (not in the paper)."""
    for target_param, param in zip(target.parameters(), net.parameters()):
        target_param.lerp_(param, tau)


# ---- the env -----------------------------------------------------------------------------------
def make_env(args, render_mode=None):
    """The env of --env-id, made with --max-episode-steps and --env-kwargs when given."""
    if args.env_id in ARM_IDS:
        import arm_env  # noqa: F401  (registers the arm ids)
    if args.env_id == "Tetris-v0":
        import tetris  # noqa: F401  (registers Tetris-v0, to say why it does not fit below)
    kwargs = json.loads(args.env_kwargs)
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    try:
        env = gym.make(args.env_id, render_mode=render_mode, **kwargs)
    except (ValueError, TypeError, gym.error.Error) as e:  # the env's own message
        raise UserError(f"cannot make env {args.env_id!r}: {e}") from None
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise UserError(f"sac_adg.py needs a continuous (Box) action space, {args.env_id} has "
                        f"{env.action_space}: train it with ppo_adg.py")
    return env


# ---- the replay memory D and its hindsight copies ------------------------------------------------
HINDSIGHT_GOAL_STREAM = 7  # goal_rng is seeded [seed, 7]: a stream apart from the loop's np_rng


def replay_row(obs, action, reward, terminated, next_obs):
    """One transition as a row of D: obs | action | reward | terminated | next_obs. next_obs is
    the true final observation also where a time limit cut the episode."""
    return np.concatenate([obs, action, [reward, terminated], next_obs])


def store(state, row):
    """Write a row into D (state.replay), over the oldest row once D is full."""
    state.replay[state.stored % len(state.replay)] = row
    state.stored += 1


def sample_batch(state, batch_size, n_obs, n_act, device):
    """A2 line 4: batch_size rows of D drawn uniformly (with replacement) among those written,
    as tensors: obs, action, reward, terminated, next_obs."""
    filled = min(state.stored, len(state.replay))
    indices = state.np_rng.integers(0, filled, batch_size)
    batch = torch.from_numpy(state.replay[indices]).to(device)
    obs, action, reward, terminated, next_obs = batch.split([n_obs, n_act, 1, 1, n_obs], dim=1)
    return obs, action, reward.squeeze(1), terminated.squeeze(1), next_obs


class HindsightCopies:
    """--her-relabels (departs from A2 line 4: D also holds copies of each transition with
    another goal, Andrychowicz et al. 2017, where the paper stores what happened).

    The loop calls step() in place of env.step, once per env step. It records each step of the
    current segment (the steps toward one goal: (q, a, q', collision)); when the segment ends (a
    goal reached, a collision, the end of the episode) it returns `relabels` copies of each of
    its steps, each with the goal replaced by a free pose the arm reached at that step or later
    (the 'future' strategy), its reward and end recomputed by the env's own rules (Rewards):
    -collision_penalty and an end on a collision, a goal reward drawn from {1, 2, 3} on reaching
    the new goal (an end in episodic mode), 0 otherwise.

    The copies follow the env's rules for what a step leads to:
    - a colliding pose is never a goal (the env draws free goals), so the copies of a colliding
      last step, which has no free pose after it, take goals drawn as the env draws them from
      the step's start;
    - after a relabelled arrival in continuing mode the next observation carries a goal drawn as
      the env draws one after an arrival (free, at least 4 beta away).
    Those goals come from goal_rng, a stream of their own, so that the loop's rng (the goals
    picked among later poses, the goal rewards) draws the same whatever tries a goal took. (A
    copy may still start within beta of its goal, as 'future' relabelling does: a state the env,
    which draws goals at least 4 beta away, never emits.)

    arrival_goal "sent" (--her-arrival-goal) makes the earlier copies: goals from any pose
    reached at t or later, colliding ones too, and in continuing mode an arrival followed by the
    goal the arm was really sent to (a state the env never emits). A checkpoint saves the open
    segment and goal_rng (state_dict)."""

    def __init__(self, relabels, arrival_goal, seed):
        self.relabels = relabels
        self.arrival_goal = arrival_goal
        self.goal_rng = np.random.default_rng([seed, HINDSIGHT_GOAL_STREAM])
        self.segment = []

    def step(self, env, action, rng):
        """env.step(action)'s five results, then the copies of the segment this step ends ([]
        if it goes on, and always without copies). rng: the loop's generator."""
        if not self.relabels:
            next_obs, reward, terminated, truncated, info = env.step(action)
            return next_obs, reward, terminated, truncated, info, []
        arm = env.unwrapped
        pose = arm.q  # the pose and goal this step starts from
        sent_goal = arm.q_goal
        next_obs, reward, terminated, truncated, info = env.step(action)
        self.segment.append((pose, action, arm.q, info["collision"]))
        copies = []
        if terminated or truncated or info["goal_reached"]:
            copies = self.copies(self.segment, arm, rng, sent_goal)
            self.segment = []
        return next_obs, reward, terminated, truncated, info, copies

    def copies(self, segment, arm, rng, sent_goal=None):
        """The rows of D that copy a finished segment, by the rules above; sent_goal: the goal
        of the segment's last step ("sent" copies only)."""
        if self.arrival_goal == "sent" and sent_goal is None:
            raise ValueError("arrival_goal='sent' needs the sent_goal the arm was sent to")
        rows = []
        free_until = len(segment)  # segment[:free_until] end at free poses: all but a collision
        if segment[-1][3]:
            free_until = len(segment) - 1
        for t in range(len(segment)):
            q, action, q_next, collision = segment[t]
            for _copy in range(self.relabels):
                if self.arrival_goal == "sent":  # the earlier copies: colliding goals too
                    later = rng.integers(t, len(segment))
                    new_goal = segment[later][2]
                elif t < free_until:
                    later = rng.integers(t, free_until)
                    new_goal = segment[later][2]
                else:  # the colliding step: no free pose reached at or after it
                    new_goal = arm.draw_goal(q, self.goal_rng)
                reached = arm.reaches(q_next, new_goal)
                reward = 0.0
                terminated = False
                if collision:
                    reward = -arm.collision_penalty
                    terminated = True
                elif reached:
                    reward = float(rng.integers(1, 4))
                    terminated = arm.mode == "episodic"
                next_goal = new_goal
                if reached and arm.mode == "continuing" and self.arrival_goal == "sent":
                    next_goal = sent_goal  # also after a collision (masked in Eq. 20's target)
                elif reached and not terminated:
                    # continuing mode: on arrival the env draws the next goal from the arrival
                    next_goal = arm.draw_goal(q_next, self.goal_rng)
                rows.append(replay_row(arm.observe(q, new_goal), action, reward, terminated,
                                       arm.observe(q_next, next_goal)))
        return rows

    def state_dict(self):
        return {"segment": self.segment, "goal_rng": self.goal_rng}

    def load_state_dict(self, saved):
        self.segment = saved["segment"]
        self.goal_rng = saved["goal_rng"]


# ---- logs and the loop's state -------------------------------------------------------------------
LOG_COLUMNS = {
    "episodes": ["global_step", "episode_return", "length", "goal_reached", "collision",
                 "paths"],
    "updates": ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv_gamma1",
                "adv_gamma2", "adv1_mean", "adv2_mean", "q_loss1", "q_loss2", "v_loss1",
                "v_loss2", "policy_loss", "sps"],
    "evals": ["global_step", "episode", "episode_return", "goal_reached", "collision", "paths",
              "length", "capped", "train_cpu_s"],
}
EVAL_SEED = 1_000_000  # evaluation episode k is seeded seed + EVAL_SEED + k: never a training one


def six_digits(columns):
    """updates.csv's numbers to 6 significant digits, but the discounts (adv_gamma*) in full."""
    row = {}
    for name, value in columns.items():
        row[name] = f"{value:.6g}"
        if name.startswith("adv_gamma"):
            row[name] = value
    return row


def loss_columns(q_loss, v_loss, policy_loss):
    """updates.csv's losses: q_loss1, v_loss1 (and set 2's while it trains), policy_loss."""
    columns = {}
    for i in range(len(q_loss)):
        columns[f"q_loss{i + 1}"] = q_loss[i].item()
        columns[f"v_loss{i + 1}"] = v_loss[i].item()
    columns["policy_loss"] = policy_loss.item()
    return columns


@dataclass
class LoopState:
    """What the training loop carries from one step to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    adapting: bool  # Eq. 12 still runs: adaptive mode, and gamma1 has not met gamma2
    np_rng: np.random.Generator  # warm-up actions, batch indices, hindsight goals and rewards
    obs: np.ndarray
    replay: np.ndarray  # the replay memory D: a float32 row per transition (replay_row)
    stored: int = 0  # rows written to D (= global_step without hindsight copies)
    episode_return: float = 0.0  # of the episode in progress
    episode_length: int = 0
    episode_goal: bool = False
    recent: deque = field(default_factory=lambda: deque(maxlen=100))  # (goal, paths) per episode
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    delta_sum: float = 0.0  # of the batch deltas in the current epoch
    met_update: int | None = None  # the gradient step at which gamma1 met gamma2
    met_step: int | None = None
    update: int = 0
    global_step: int = 0
    wall_time: float = 0.0  # seconds spent training, over all sessions (evaluations left out)
    cpu_time: float = 0.0  # CPU seconds spent training (evaluations left out)


def initial_discounts(mode, args):
    """A2 line 1: gamma1 = 0.5, gamma2 = 0.99 to adapt; Eq. 23 starts from 0.5; a fixed gamma
    is both (gamma2 is then only logged)."""
    if mode == "adaptive":
        return args.gamma1_init, args.gamma2_init
    if mode == "increasing":
        return args.gamma1_init, args.gamma1_init
    return mode, mode


def training_discounts(state, device):
    """The discounts of the critic sets still training, as a K x 1 tensor: [gamma1, gamma2]
    while adapting, [gamma1] otherwise (a fixed or increasing gamma, or after the meeting)."""
    discounts = [[state.gamma1]]
    if state.adapting:
        discounts.append([state.gamma2])
    return torch.tensor(discounts, device=device)


def arm_columns(goal_reached, info):
    """episodes.csv's and evals.csv's goal_reached, collision and paths (none off the arm)."""
    if "paths" not in info:
        return {}
    return dict(goal_reached=int(goal_reached), collision=int(info["collision"]),
                paths=info["paths"])


def track_episode(state, reward, info, done):
    """Count a step into the episode in progress; at its end return its episodes.csv row (but
    global_step) and start the next. state.recent keeps the last 100 episodes' success and
    paths, for the progress bar."""
    state.episode_return += float(reward)
    state.episode_length += 1
    state.episode_goal = state.episode_goal or bool(info.get("goal_reached", False))
    if not done:
        return None
    state.recent.append((state.episode_goal, info.get("paths", np.nan)))
    row = dict(episode_return=f"{state.episode_return:.6g}", length=state.episode_length,
               **arm_columns(state.episode_goal, info))
    state.episode_return = 0.0
    state.episode_length = 0
    state.episode_goal = False
    return row


def progress_status(state):
    """The progress bar's text: gamma1, and the last 100 episodes' success and paths."""
    goals = [goal for goal, _paths in state.recent]
    paths = [paths for _goal, paths in state.recent]
    return (f"gamma1 {state.gamma1:.3f} success {np.mean(goals or [np.nan]):.2f} "
            f"paths {np.mean(paths or [np.nan]):.2f}")


def evaluate(actor, args):
    """--eval-episodes greedy episodes (the tanh of the mean action), episode k in a fresh env
    seeded seed + EVAL_SEED + k, each cut at --eval-max-steps or the env id's own time limit,
    whichever is shorter (not at --max-episode-steps, training's limit). Returns evals.csv's
    rows ({"episode", "episode_return", the arm's columns, "length", "capped"}) and their
    summary in words. Draws none of training's random numbers."""
    limit = args.eval_max_steps
    env_limit = gym.spec(args.env_id).max_episode_steps
    if env_limit:
        limit = min(limit, env_limit)
    env = make_env(dataclasses.replace(args, max_episode_steps=limit))
    rows = []
    for k in range(args.eval_episodes):
        obs = env.reset(seed=args.seed + EVAL_SEED + k)[0]
        episode_return = 0.0
        length = 0
        goal_reached = False
        done = False
        while not done:
            action = actor.act(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            episode_return += float(reward)
            length += 1
            goal_reached = goal_reached or bool(info.get("goal_reached", False))
            done = terminated or truncated
        capped = bool(truncated and not terminated)  # cut by the limit
        rows.append(dict(episode=k, episode_return=f"{episode_return:.6g}",
                         **arm_columns(goal_reached, info), length=length, capped=capped))
    env.close()
    if "paths" not in rows[0]:  # not the arm
        mean_return = np.mean([float(row["episode_return"]) for row in rows])
        return rows, f"return {mean_return:.3g} per episode"
    success = np.mean([row["goal_reached"] for row in rows])
    paths = np.mean([row["paths"] for row in rows])
    return rows, f"success {success:.2f}, {paths:.2f} paths per episode"


# ---- A2 lines 5-15: one gradient step of SAC, and once per epoch the adaptive rule -------------
def gradient_step(batch, actor, qf, vf, vf_target, optimizers, temperature, state, args,
                  epoch_ends):
    """A2 lines 13-15 (Eq. 20, 21, 19) for the critic sets still training and the policy, on a
    batch of D; at an epoch's end first A2 lines 5-12 (Eq. 22, 12, 13), whose discounts this step
    trains with. Returns updates.csv's columns at an epoch's end (set 2's only while it trains)."""
    obs, action, reward, terminated, next_obs = batch
    alpha = entropy_weight(args, temperature)
    gammas = training_discounts(state, args.device)
    k = len(gammas)  # critic sets still training: 2 while adapting, then 1
    n_q = q_nets_per_set(args)
    a_pi, logp_pi, mean, log_std = actor.sample(obs)  # a ~ pi_phi(.|s), for Eq. 19 and 21
    v_next = vf_target(next_obs, k)
    q = q_values(qf, torch.cat([obs, action], 1), k, n_q)  # Q_theta_i(s, a), each twin
    # departs from Eq. 19 and 21: the smaller of two Q nets (Haarnoja et al. 2018; --no-twin-q: one)
    q_pi = smaller_twin(q_values(qf, torch.cat([obs, a_pi], 1), k, n_q, detach=True))
    v = vf(obs, k)
    with torch.no_grad():  # Eq. 13's delta on this batch: (r + gamma1 V_psi1(s') - V_psi1(s))^2
        td_target = soft_q_target(reward, terminated, vf(next_obs, 1)[0], gammas[0])
        state.delta_sum += (td_target - v[0]).pow(2).mean().item()

    columns = None
    if epoch_ends:  # ---- A2 lines 5-12, once per epoch ----
        # departs from Eq. 13: delta_t is V_psi1's squared TD error averaged over the epoch's
        # --adapt-every batches, where the paper writes one transition's
        delta = state.delta_sum / args.adapt_every
        state.delta_sum = 0.0
        with torch.no_grad():  # A2 line 5 (Eq. 22) on this batch of M and its own actions
            logp = actor.log_prob(mean, log_std, action=action)
            # departs from Eq. 22: the smaller twin Q
            adv_means = (smaller_twin(q) - alpha * logp - v).mean(1).tolist()
        sigma = correction(state.delta_prev, delta)  # Eq. 13
        state.delta_prev = delta
        columns = dict(sigma=sigma, delta=delta, adv_gamma1=state.gamma1, adv1_mean=adv_means[0])
        if k == 2:  # the means compared, at the discounts they are measured at
            columns.update(adv_gamma2=state.gamma2, adv2_mean=adv_means[1])
        if args.gamma == "increasing":  # Eq. 23, every epoch
            state.gamma1 = increase_discount(state.gamma1, args.gamma2_init)
            state.gamma2 = state.gamma1
        elif state.adapting:  # A2 lines 6-12 (Eq. 12)
            state.gamma1, state.gamma2 = adapt_discounts(state.gamma1, state.gamma2, adv_means[0],
                                                         adv_means[1], sigma, args.c)
        gammas = training_discounts(state, args.device)  # this step trains with them

    # ---- A2 lines 13-15: Q_theta_i (Eq. 20), pi_phi on Q_theta_1 (Eq. 21), V_psi_i (Eq. 19) ----
    q_target = soft_q_target(reward, terminated, v_next, gammas)  # Eq. 20
    v_target = (q_pi - alpha * logp_pi).detach()  # Eq. 19, a ~ pi
    q_loss = 0.5 * (q - q_target.unsqueeze(1)).pow(2).mean((1, 2))  # Eq. 20, per set
    v_loss = 0.5 * (v - v_target).pow(2).mean(1)  # Eq. 19, per set
    # departs from Eq. 21: alpha weighs log pi, as in Eq. 19 and 22 (the paper's Eq. 21 drops
    # it); Q_theta_1 only: the policy follows gamma1
    policy_loss = (alpha * logp_pi - q_pi[0]).mean()
    optimizers["optimizer"].zero_grad(set_to_none=True)
    (q_loss.sum() + v_loss.sum() + policy_loss).backward()
    optimizers["optimizer"].step()
    if temperature is not None:  # departs from Eq. 19: alpha is tuned, the paper's is constant
        temperature.step(logp_pi, optimizers["temperature_optimizer"])
    polyak_update(vf_target, vf, args.tau)
    if columns is not None:
        columns.update(loss_columns(q_loss, v_loss, policy_loss))
    return columns


# ---- training: Algorithm A2 ---------------------------------------------------------------------
def open_run(args):
    """This agent's RunFolder (run_folder.py): a new run, or the resumed one."""
    return RunFolder(args, AGENT, LoopState, check_relations, LOG_COLUMNS)


def train(args):
    """Algorithm A2 (adaptive), or SAC with a fixed or Eq. 23 discount; returns final.json."""
    run = open_run(args)
    args = run.args  # the arguments in force: a resume's are the run's own (run_folder.py)
    seed_torch(args.seed, args.torch_threads)
    mode = parse_gamma(args.gamma)
    if run.resuming:
        env = run.saved_env()  # mid-episode, as the checkpoint saved it (its RNG too)
    else:
        env = make_env(args)
    n_obs = env.observation_space.shape[0]
    n_act = env.action_space.shape[0]
    low = env.action_space.low.astype(np.float32)
    high = env.action_space.high.astype(np.float32)
    hidden = [int(size) for size in args.hidden.split(",")]
    n_sets = 1  # critic sets, one per discount: two to adapt
    if mode == "adaptive":
        n_sets = 2

    # A2 line 1: the discount factors gamma1 = 0.5 and gamma2 = 0.99 (a resumed run: its
    # checkpoint's, below)
    gamma1, gamma2 = initial_discounts(mode, args)

    # A2 line 2: the network parameters phi (policy), psi_i (V nets) and theta_i (Q nets)
    actor = Actor(n_obs, n_act, hidden, low, high).to(args.device)
    qf = Critics(n_sets * q_nets_per_set(args), n_obs + n_act, hidden).to(args.device)
    vf = Critics(n_sets, n_obs, hidden).to(args.device)
    # departs from Eq. 20: its target reads a Polyak-averaged copy of V_psi_i (Haarnoja et al.
    # 2018), where the paper writes V_psi_i itself
    vf_target = copy.deepcopy(vf).requires_grad_(False)
    nets = {"actor": actor, "qf": qf, "vf": vf, "vf_target": vf_target}
    groups = [{"params": actor.parameters(), "lr": args.policy_lr},
              {"params": [*qf.parameters(), *vf.parameters()], "lr": args.q_lr}]
    # one fused Adam for every net: the losses touch disjoint parameters (Eq. 21 reads Q
    # detached), so one backward pass of their sum is SAC's simultaneous update
    optimizers = {"optimizer": torch.optim.Adam(groups, fused=True)}
    temperature = None
    if args.autotune_alpha:
        temperature = Temperature(args.alpha, n_act).to(args.device)
        nets["temperature"] = temperature
        optimizers["temperature_optimizer"] = torch.optim.Adam(temperature.parameters(),
                                                               lr=args.policy_lr)
    hindsight = HindsightCopies(hindsight_copies(args), args.her_arrival_goal, args.seed)

    if run.resuming:  # the loop's state: the checkpoint's, or a new one
        state = run.load_checkpoint(hindsight=hindsight, **optimizers, **nets)
    else:
        state = LoopState(gamma1=gamma1, gamma2=gamma2, adapting=mode == "adaptive",
                          np_rng=np.random.default_rng(args.seed),
                          obs=env.reset(seed=args.seed)[0],
                          replay=np.zeros((args.buffer_size, 2 * n_obs + n_act + 2), np.float32))
    run.start(state, args.total_steps, env, bar_seconds=1, hindsight=hindsight, **optimizers,
              **nets)
    status = ""  # the progress bar's, refreshed once per epoch
    with run.catch_stop_signals():
        # one env step an iteration; A2 line 3's epochs are counted in gradient steps below
        while state.global_step < args.total_steps and not run.stop_requested:
            state.global_step += 1

            # act (uniform-random until learning starts) and store the transition in D
            if state.global_step <= args.learning_starts:
                action = state.np_rng.uniform(low, high).astype(np.float32)
            else:
                action = actor.act(state.obs)
            next_obs, reward, terminated, truncated, info, copies = hindsight.step(
                env, action, state.np_rng)
            store(state, replay_row(state.obs, action, reward, terminated, next_obs))
            for row in copies:  # departs from Algorithm A2 line 4: D also holds hindsight copies
                store(state, row)
            state.obs = next_obs
            episode = track_episode(state, reward, info, terminated or truncated)
            if episode is not None:
                run.log("episodes", global_step=state.global_step, **episode)
                state.obs = env.reset()[0]

            gradient_steps = 0
            if state.global_step > args.learning_starts:
                gradient_steps = args.gradient_steps
            for _gradient_step in range(gradient_steps):
                state.update += 1
                # A2 line 3: an epoch is --adapt-every gradient steps (the paper does not say)
                epoch_ends = state.update % args.adapt_every == 0
                # A2 line 4: sample M = --batch-size transitions from D
                batch = sample_batch(state, args.batch_size, n_obs, n_act, args.device)
                # A2 lines 5-12 at the epoch's end, then lines 13-15
                columns = gradient_step(batch, actor, qf, vf, vf_target, optimizers, temperature,
                                        state, args, epoch_ends)
                if epoch_ends:  # the epoch's row: gamma1, gamma2 after its step
                    run.log("updates", global_step=state.global_step, update=state.update,
                            gamma1=state.gamma1, gamma2=state.gamma2, **six_digits(columns),
                            sps=run.steps_per_second(state.global_step))
                    if state.adapting and state.gamma1 == state.gamma2:  # met: set 2 retires
                        state.adapting = False
                        state.met_update = state.update
                        state.met_step = state.global_step
                        tqdm.write(f"gamma1 met gamma2 at {state.gamma1:.4f} "
                                   f"(step {state.global_step})")
                    status = progress_status(state)
            run.end_iteration(state, 1, finished=state.global_step == args.total_steps,
                              status=status, evaluate=lambda: evaluate(actor, args))
    env.close()
    return run.finish(state)


def main(argv=None):
    return run_folder.run_main(train, parse_args, AGENT, argv)


if __name__ == "__main__":
    main()
