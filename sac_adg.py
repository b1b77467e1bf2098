"""SAC with the adaptive discount factor (Kim et al., Sensors 2022, section 4.3, Algorithm A2).

    python sac_adg.py --gamma adaptive --seed 1     # Algorithm A2 on PlanarArm-v0
    python sac_adg.py --gamma 0.98 --seed 1         # a fixed discount
    python sac_adg.py --gamma increasing --seed 1   # the Eq. 23 baseline
    python sac_adg.py --gamma adaptive --env-id PlanarArmContinuing-v0

The paper's SAC is the value-network form of Haarnoja et al. 2018: per discount gamma_i a state
value net V_psi_i (Eq. 19) and Q nets Q_theta_i (Eq. 20), and one policy pi_phi trained on
Q_theta_1 (Eq. 21). Read it beside Algorithm A2 (paper, Appendix A): the arguments, the
equations (Eq. 12, 13, 20, 23), the networks, the env, then `train`, whose loop follows A2 line
by line. Run management (folders, logs, checkpoints, signals) is in run_folder.py.
`python play.py RUN_FOLDER` renders a trained agent.
"""
import copy
import dataclasses
import json
import math
import os
from collections import deque
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

import run_folder
from run_folder import RunFolder, Stopwatch, UserError, arg, evaluation_due, flag, parse_gamma

AGENT = "sac_adg"
ARM_IDS = ("PlanarArm-v0", "PlanarArmContinuing-v0")


@dataclass
class Args:
    gamma: str = arg("adaptive", "'adaptive' (Algorithm A2), 'increasing' (Eq. 23) or a fixed "
                                 "discount in (0, 1)")
    seed: int = arg(1, "seed of torch, numpy and the env")
    env_id: str = arg("PlanarArm-v0", "Gymnasium id with a Box action space")
    total_steps: int | None = arg(60_000, "env steps (= gradient steps after learning starts; "
                                          "resume: the run's own)")
    learning_starts: int = arg(2_000, "uniform-random steps that fill the buffer before updates")
    buffer_size: int = arg(1_000_000, "replay capacity (rows: a transition and its hindsight "
                                      "copies)")
    batch_size: int = arg(128, "transitions per gradient step (M of A2 line 4)")
    hidden: str = arg("128,128", "hidden layer sizes of every net, comma-separated")
    policy_lr: float = arg(3e-4, "Adam learning rate of the policy")
    q_lr: float = arg(1e-3, "Adam learning rate of the V and Q nets")
    alpha: float = arg(0.005, "entropy weight (a constant, as in the paper)")
    autotune_alpha: bool = arg(False, "tune alpha toward an entropy of -dim(A) (Haarnoja et al. "
                                      "2019; not in the paper), starting from --alpha")
    gradient_steps: int = arg(1, "gradient steps per env step after learning starts")
    her_relabels: int | None = arg(None, "hindsight copies of each transition stored in D, goals "
                                         "taken from poses the arm reached later (Andrychowicz "
                                         "et al. 2017; not in the paper): None: 4 on the arm "
                                         "ids, 0 elsewhere; 0: the paper's replay")
    her_arrival_goal: str = arg("drawn", "hindsight copies: 'drawn' (goals from free poses; on "
                                         "the continuing arm an arrival is followed by a goal "
                                         "drawn as the env draws one) or 'sent' (the copies "
                                         "before issue 37: colliding poses may be goals, and "
                                         "an arrival is followed by the goal the arm was sent "
                                         "to, which chains arrivals)")
    twin_q: bool = arg(True, "two Q nets per discount, their minimum used (Haarnoja et al. "
                             "2018; not in the paper)")
    tau: float = arg(0.005, "Polyak rate of the target V nets (not in the paper)")
    gamma1_init: float = arg(0.5, "adaptive: initial gamma1 (lower bound); increasing: start")
    gamma2_init: float = arg(0.99, "adaptive: initial gamma2 (upper bound); increasing: cap")
    c: float = arg(0.01, "step size c of the adaptive rule (Eq. 12)")
    adapt_every: int = arg(100, "gradient steps per adaptation interval, the paper's 'epoch' "
                                "(Eq. 12, 23; a row of updates.csv)")
    max_episode_steps: int | None = arg(None, "time limit of a training episode, bootstrapped at "
                                              "the cut (None: the env id's own, 100 episodic "
                                              "and 5000 continuing on the arm); evaluation "
                                              "episodes keep --eval-max-steps")
    env_kwargs: str = arg("{}", "more env arguments as JSON, e.g. '{\"noise_std\": 0.1}' (see "
                                "arm_env.ArmEnv)")
    eval_every: int = arg(5_000, "env steps between greedy evaluations, and one at the end "
                                 "(0: none)")
    eval_episodes: int = arg(10, "episodes per evaluation (the paper's 10 test episodes), "
                                 "seeded apart from training")
    eval_max_steps: int = arg(1_000, "cap on an evaluation episode's length (or the env id's "
                                     "own time limit, if shorter)")
    runs_root: str = arg("runs", "folder of the run folders")
    run_dir: str | None = arg(None, "run folder (None: RUNS_ROOT/<env>__<mode>__s<seed>)")
    resume: bool = arg(False, "continue the run in the run folder from its checkpoint")
    checkpoint_minutes: float = arg(5.0, "minutes between checkpoints (also saved at Ctrl-C, "
                                         "SIGTERM and the end)")
    torch_threads: int = arg(1, "torch intra-op threads (1 keeps runs reproducible and cheap)")
    device: str = arg("cpu", "'cpu' or 'cuda': where the nets and their tensors live")
    progress: bool = arg(True, "a tqdm progress bar")


POSITIVE = ("total_steps", "learning_starts", "buffer_size", "batch_size", "adapt_every",
            "gradient_steps",
            "max_episode_steps", "torch_threads", "policy_lr", "q_lr", "c", "checkpoint_minutes",
            "eval_episodes", "eval_max_steps")


def check_args(args):
    """Raise UserError naming the first bad argument, so that a run never starts on one."""
    parse_gamma(args.gamma)
    if not 0 <= args.seed < 2**31:
        raise UserError(f"--seed must be an integer in [0, 2**31), got {args.seed}")
    sizes = str(args.hidden).split(",")
    if not all(size.strip().isdigit() and int(size) > 0 for size in sizes):
        raise UserError(f"--hidden must be comma-separated positive integers like 128,128, "
                        f"got {args.hidden!r}")
    if args.total_steps is None:
        raise UserError("--total-steps must be given for a new run")
    for name in POSITIVE:
        value = getattr(args, name)
        if value is not None and not 0 < value < math.inf:  # nan fails too; None: the env's
            raise UserError(f"{flag(name)} must be > 0, got {value}")
    if args.learning_starts >= args.total_steps:
        raise UserError(f"--learning-starts {args.learning_starts} must be below --total-steps "
                        f"{args.total_steps}, or no gradient step would run")
    if args.buffer_size < args.learning_starts:
        raise UserError(f"--buffer-size {args.buffer_size} must hold the --learning-starts "
                        f"{args.learning_starts} warm-up transitions")
    if args.batch_size > args.buffer_size:
        raise UserError(f"--batch-size {args.batch_size} must not exceed --buffer-size "
                        f"{args.buffer_size}")
    if not (args.alpha >= 0 and 0 <= args.eval_every < math.inf and 0 < args.tau <= 1):
        raise UserError("need --alpha >= 0, --eval-every >= 0 and 0 < --tau <= 1")
    if args.her_relabels is not None and not 0 <= args.her_relabels < 1000:
        raise UserError(f"--her-relabels must be an integer in [0, 1000), got "
                        f"{args.her_relabels}")
    if args.her_relabels and args.env_id not in ARM_IDS:
        raise UserError(f"--her-relabels needs a goal the agent can rewrite: an arm id "
                        f"({', '.join(ARM_IDS)}), not {args.env_id}")
    if args.her_arrival_goal not in ("drawn", "sent"):
        raise UserError(f"--her-arrival-goal must be drawn or sent, got {args.her_arrival_goal!r}")
    if args.autotune_alpha and not args.alpha > 0:
        raise UserError("--autotune-alpha tunes log alpha, so it needs a starting --alpha > 0")
    if not 0 < args.gamma1_init <= args.gamma2_init < 1:
        raise UserError("need 0 < --gamma1-init <= --gamma2-init < 1")
    if args.device not in ("cpu", "cuda"):
        raise UserError(f"--device must be cpu or cuda, got {args.device!r}")
    if args.device == "cuda" and not torch.cuda.is_available():
        raise UserError(f"--device cuda: torch sees no CUDA device (torch {torch.__version__})")
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except ValueError:
        env_kwargs = None
    if not isinstance(env_kwargs, dict):
        raise UserError(f"--env-kwargs must be a JSON object like '{{\"noise_std\": 0.1}}', "
                        f"got {args.env_kwargs!r}")


def hindsight_copies(args):
    """--her-relabels as a number: the value given, or (None) 4 on the arm ids and 0 elsewhere."""
    if args.her_relabels is not None:
        return args.her_relabels
    if args.env_id in ARM_IDS:
        return 4
    return 0


def parse_args(argv=None):
    """Args from the command line (run_folder.parse_args); checked when the run starts."""
    return run_folder.parse_args(Args, argv, __doc__.split("\n")[0])


# ---- the adaptive discount factor: Eq. 13, 12, 23 (as in ppo_adg.py) and Eq. 20's target ------
def correction(delta_prev, delta, eps=1e-8):
    """Eq. 13: sigma_t = 1 + |delta_{t-1} - delta_t| / delta_t, which damps Eq. 12's step while
    V_psi1's TD error still moves a lot; 1 at the first interval, delta floored at eps."""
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

    def loss(self, logp_pi):
        """Haarnoja et al. 2019: alpha up while the entropy -log pi is below its target."""
        return -(self.log_alpha * (logp_pi.detach() + self.target_entropy)).mean()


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
EPISODE_COLUMNS = LOG_COLUMNS["episodes"]
UPDATE_COLUMNS = LOG_COLUMNS["updates"]
EVAL_COLUMNS = LOG_COLUMNS["evals"]
EVAL_SEED = 1_000_000  # evaluation episode k is seeded seed + EVAL_SEED + k: never a training one
HINDSIGHT_GOAL_STREAM = 7  # goal_rng is seeded [seed, 7]: a stream apart from np_rng's


@dataclass
class LoopState:
    """What the training loop carries from one step to the next; a checkpoint saves it."""
    gamma1: float
    gamma2: float
    adapting: bool  # Eq. 12 still runs: adaptive mode, and gamma1 has not met gamma2
    np_rng: np.random.Generator  # warm-up actions, batch indices, hindsight goals and rewards
    goal_rng: np.random.Generator  # goals drawn for hindsight copies (hindsight_rows)
    obs: np.ndarray
    replay: np.ndarray  # the replay memory D: a float32 row per transition (replay_row)
    stored: int = 0  # rows written to D (= global_step without hindsight copies)
    segment: list = field(default_factory=list)  # --her-relabels: (q, a, q', collision) so far
    episode_return: float = 0.0  # of the episode in progress
    episode_length: int = 0
    episode_goal: bool = False
    recent: deque = field(default_factory=lambda: deque(maxlen=100))  # (goal, paths) per episode
    delta_prev: float | None = None  # Eq. 13's delta_{t-1}
    delta_sum: float = 0.0  # of the batch deltas in the current adaptation interval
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


def replay_row(obs, action, reward, terminated, next_obs):
    """One transition as a row of D: obs | action | reward | terminated | next_obs. next_obs is
    the true final observation also where a time limit cut the episode."""
    return np.concatenate([obs, action, [reward, terminated], next_obs])


def hindsight_rows(segment, arm, relabels, rng, goal_rng, arrival_goal="drawn", sent_goal=None):
    """--her-relabels: `relabels` copies of each transition of a segment (the steps toward one
    goal), each with the goal replaced by a free pose the arm reached at that step or later (the
    'future' strategy of Andrychowicz et al. 2017), its reward and end recomputed by the env's
    own rules (Rewards): -collision_penalty and an end on a collision, a goal reward drawn from
    {1, 2, 3} on reaching the new goal (an end in episodic mode), 0 otherwise.

    The copies follow the env's rules for what a step leads to. A colliding pose is never a goal
    (the env draws free goals), so the copies of a colliding last step, which has no free pose
    after it, take goals drawn as the env draws them from the step's start. After a relabelled
    arrival in continuing mode the next observation carries a goal drawn as the env draws one
    after an arrival (free, at least 4 beta away). Those goals come from goal_rng, a stream of
    their own, so that rng's draws do not depend on how many tries a goal took. (A copy may
    still start within beta of its goal, as 'future' relabelling does: a state the env, which
    draws goals at least 4 beta away, never emits, and from which the step may move away.)
    arrival_goal="sent" (--her-arrival-goal) makes the copies before issue 37: goals from any
    pose reached at t or later, colliding ones too, and in continuing mode an arrival followed
    by sent_goal, the goal the arm was really sent to (a state the env never emits)."""
    if arrival_goal == "sent" and sent_goal is None:
        raise ValueError("arrival_goal='sent' needs the sent_goal the arm was sent to")
    rows = []
    free_until = len(segment)  # segment[:free_until] end at free poses: all but a collision
    if segment[-1][3]:
        free_until = len(segment) - 1
    for t in range(len(segment)):
        q, action, q_next, collision = segment[t]
        for _copy in range(relabels):
            if arrival_goal == "sent":  # the copies before issue 37, colliding goals too
                later = rng.integers(t, len(segment))
                new_goal = segment[later][2]
            elif t < free_until:
                later = rng.integers(t, free_until)
                new_goal = segment[later][2]
            else:  # the colliding step: no free pose reached at or after it
                new_goal = arm.draw_goal(q, goal_rng)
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
            if reached and arm.mode == "continuing" and arrival_goal == "sent":
                next_goal = sent_goal  # also after a collision (masked in Eq. 20's target)
            elif reached and not terminated:
                # continuing mode: on arrival the env draws the next goal from the arrival pose
                next_goal = arm.draw_goal(q_next, goal_rng)
            rows.append(replay_row(arm.observe(q, new_goal), action, reward, terminated,
                                   arm.observe(q_next, next_goal)))
    return rows


def arm_columns(goal_reached, info):
    """episodes.csv's and evals.csv's goal_reached, collision and paths (empty off the arm)."""
    if "paths" not in info:
        return ["", "", ""]
    return [int(goal_reached), int(info["collision"]), info["paths"]]


def evaluate(actor, args):
    """evals.csv's rows of --eval-episodes greedy episodes (the tanh of the mean action),
    episode k in a fresh env seeded seed + EVAL_SEED + k, each cut at --eval-max-steps or the env
    id's own time limit, whichever is shorter (not at --max-episode-steps, training's limit).
    Draws none of training's random numbers."""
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
        rows.append([k, f"{episode_return:.6g}", *arm_columns(goal_reached, info), length, capped])
    env.close()
    return rows


def format_update_row(state, sigma, delta, adv_gammas, values, steps_per_second):
    """updates.csv's row: the discounts in full (repr), the other numbers to 6 digits."""
    row = [state.global_step, state.update, repr(state.gamma1), repr(state.gamma2),
           f"{sigma:.6g}", f"{delta:.6g}"]
    for gamma in adv_gammas:
        if gamma == "":
            row.append("")
        else:
            row.append(repr(gamma))
    for value in values:
        if value == "":
            row.append("")
        else:
            row.append(f"{value:.6g}")
    row.append(f"{steps_per_second:.1f}")
    return row


# ---- training: Algorithm A2 ---------------------------------------------------------------------
def open_run(args):
    """This agent's RunFolder (run_folder.py): a new run, or the resumed one."""
    return RunFolder(args, AGENT, LoopState, check_args, LOG_COLUMNS)


def train(args):
    """Algorithm A2 (adaptive), or SAC with a fixed or Eq. 23 discount; returns final.json."""
    run = open_run(args)
    args = run.args
    mode = parse_gamma(args.gamma)
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")  # deterministic cuBLAS, on a GPU
    env = make_env(args)
    n_obs = env.observation_space.shape[0]
    n_act = env.action_space.shape[0]
    low = env.action_space.low.astype(np.float32)
    high = env.action_space.high.astype(np.float32)
    hidden = [int(size) for size in args.hidden.split(",")]
    relabels = hindsight_copies(args)
    n_sets = 1  # critic sets, one per discount: two to adapt
    if mode == "adaptive":
        n_sets = 2
    n_q = 1  # Q nets per set
    if args.twin_q:
        n_q = 2

    # A2 line 1: the discount factors gamma1 = 0.5 and gamma2 = 0.99 (a resumed run: its
    # checkpoint's, below)
    gamma1, gamma2 = initial_discounts(mode, args)

    # A2 line 2: the network parameters phi (policy), psi_i (V nets) and theta_i (Q nets)
    actor = Actor(n_obs, n_act, hidden, low, high).to(args.device)
    qf = Critics(n_sets * n_q, n_obs + n_act, hidden).to(args.device)  # Q_theta_i, n_q per set
    vf = Critics(n_sets, n_obs, hidden).to(args.device)  # V_psi_i
    # departs from Eq. 20: its target reads a Polyak-averaged copy of V_psi_i (Haarnoja et al.
    # 2018), where the paper writes V_psi_i itself
    vf_target = copy.deepcopy(vf).requires_grad_(False)
    nets = {"actor": actor, "qf": qf, "vf": vf, "vf_target": vf_target}
    # One fused Adam for every net: the losses touch disjoint parameters (Eq. 21 reads Q
    # detached), so one backward pass of their sum is SAC's simultaneous update
    groups = [{"params": actor.parameters(), "lr": args.policy_lr},
              {"params": [*qf.parameters(), *vf.parameters()], "lr": args.q_lr}]
    optimizers = {"optimizer": torch.optim.Adam(groups, fused=True)}
    optimizer = optimizers["optimizer"]
    if args.autotune_alpha:
        temperature = Temperature(args.alpha, n_act).to(args.device)
        nets["temperature"] = temperature
        optimizers["temperature_optimizer"] = torch.optim.Adam(temperature.parameters(),
                                                               lr=args.policy_lr)

    # the loop's state: new, or the checkpoint's
    if run.resuming:
        state = run.load_checkpoint(**optimizers, **nets)
        env.close()
        env = run.saved_env()  # mid-episode, its RNG too
    else:
        row_size = 2 * n_obs + n_act + 2
        state = LoopState(gamma1=gamma1, gamma2=gamma2, adapting=mode == "adaptive",
                          np_rng=np.random.default_rng(args.seed),
                          goal_rng=np.random.default_rng([args.seed, HINDSIGHT_GOAL_STREAM]),
                          obs=env.reset(seed=args.seed)[0],
                          replay=np.zeros((args.buffer_size, row_size), np.float32))
    logs = run.open_logs()

    clock = Stopwatch(state.wall_time, state.cpu_time)
    bar = tqdm(total=args.total_steps, initial=state.global_step, unit="step",
               disable=not args.progress, mininterval=1)
    logged_at_step = state.global_step  # for the steps per second of updates.csv
    logged_at_time = clock.wall()
    last_eval = ""
    with run.catch_stop_signals():
        while state.global_step < args.total_steps and not run.stop_requested:  # A2 line 3
            state.global_step += 1
            step = state.global_step

            # act (uniform-random until learning starts) and store the transition in D
            if step <= args.learning_starts:
                action = state.np_rng.uniform(low, high).astype(np.float32)
            else:
                action = actor.act(state.obs)
            if relabels:
                pose = env.unwrapped.q  # the pose and goal this step starts from
                sent_goal = env.unwrapped.q_goal
            next_obs, reward, terminated, truncated, info = env.step(action)
            row = replay_row(state.obs, action, reward, terminated, next_obs)
            state.replay[state.stored % args.buffer_size] = row
            state.stored += 1
            if relabels:
                # departs from Algorithm A2 line 4: D also holds hindsight copies (goal
                # relabelling, Andrychowicz et al. 2017), where the paper stores what happened
                state.segment.append((pose, action, env.unwrapped.q, info["collision"]))
                segment_over = terminated or truncated or info["goal_reached"]
                if segment_over:
                    copies = hindsight_rows(state.segment, env.unwrapped, relabels,
                                            state.np_rng, state.goal_rng,
                                            args.her_arrival_goal, sent_goal)
                    for copy_row in copies:
                        state.replay[state.stored % args.buffer_size] = copy_row
                        state.stored += 1
                    state.segment = []
            state.obs = next_obs
            state.episode_return += float(reward)
            state.episode_length += 1
            state.episode_goal = state.episode_goal or bool(info.get("goal_reached", False))
            if terminated or truncated:
                state.recent.append((state.episode_goal, info.get("paths", np.nan)))
                logs["episodes"].writerow([step, f"{state.episode_return:.6g}",
                                           state.episode_length,
                                           *arm_columns(state.episode_goal, info)])
                state.episode_return = 0.0
                state.episode_length = 0
                state.episode_goal = False
                state.obs = env.reset()[0]

            gradient_steps = 0
            if step > args.learning_starts:
                gradient_steps = args.gradient_steps
            for _gradient_step in range(gradient_steps):
                state.update += 1
                alpha = args.alpha  # the paper's constant alpha, or its tuned value
                if args.autotune_alpha:
                    alpha = temperature.log_alpha.exp().item()
                gammas = training_discounts(state, args.device)
                k = len(gammas)  # critic sets still training: 2 while adapting

                # ---- A2 line 4: sample M = batch_size transitions from D, uniformly ----
                filled = min(state.stored, args.buffer_size)
                indices = state.np_rng.integers(0, filled, args.batch_size)
                batch = torch.from_numpy(state.replay[indices]).to(args.device)
                parts = batch.split([n_obs, n_act, 1, 1, n_obs], dim=1)
                b_obs, b_act, b_reward, b_terminated, b_next_obs = parts
                b_reward = b_reward.squeeze(1)
                b_terminated = b_terminated.squeeze(1)
                a_pi, logp_pi, mean, log_std = actor.sample(b_obs)  # serves Eq. 19 and Eq. 21
                v_next = vf_target(b_next_obs, k)
                q = qf(torch.cat([b_obs, b_act], 1), k * n_q).view(k, n_q, -1)  # set, twin, row
                q_pi_all = qf(torch.cat([b_obs, a_pi], 1), k * n_q, detach=True)
                # departs from Eq. 19 and 21: the smaller of two Q nets (Haarnoja et al. 2018;
                # --no-twin-q is the paper's one Q net)
                q_pi = q_pi_all.view(k, n_q, -1).min(1).values
                v = vf(b_obs, k)
                with torch.no_grad():  # Eq. 13's delta: (r + gamma1 V_psi1(s') - V_psi1(s))^2
                    td_target = soft_q_target(b_reward, b_terminated, vf(b_next_obs, 1)[0],
                                              gammas[0])
                    state.delta_sum += (td_target - v[0]).pow(2).mean().item()

                # ---- A2 lines 5-12, once per epoch: compare A(gamma1) and A(gamma2) ----
                # the paper's "epoch" is read as --adapt-every gradient steps
                adapt_now = state.update % args.adapt_every == 0
                if adapt_now:
                    # departs from Eq. 13: delta_t is V_psi1's squared TD error averaged over the
                    # interval's --adapt-every batches, where the paper writes one transition's
                    delta = state.delta_sum / args.adapt_every
                    state.delta_sum = 0.0
                    adv_gammas = [state.gamma1, ""]  # the discounts the means are measured at
                    if k == 2:
                        adv_gammas = [state.gamma1, state.gamma2]
                    # A2 line 5 (Eq. 22): A(gamma_i) = Q_theta_i - alpha log pi - V_psi_i, on the
                    # batch's own actions.
                    # departs from Algorithm A2 line 5: the means come from this one batch, while
                    # delta above averages the interval's batches
                    with torch.no_grad():
                        logp_batch = actor.log_prob(mean, log_std, action=b_act)
                        q_batch = q.min(1).values  # departs from Eq. 22: the smaller twin Q
                        adv_means = (q_batch - alpha * logp_batch - v).mean(1).tolist()
                    sigma = correction(state.delta_prev, delta)  # Eq. 13
                    state.delta_prev = delta
                    if mode == "increasing":  # Eq. 23, every epoch
                        state.gamma1 = increase_discount(state.gamma1, args.gamma2_init)
                        state.gamma2 = state.gamma1
                    elif state.adapting:  # Eq. 12
                        state.gamma1, state.gamma2 = adapt_discounts(
                            state.gamma1, state.gamma2, adv_means[0], adv_means[1], sigma, args.c)
                    gammas = training_discounts(state, args.device)  # this step trains with them

                # ---- A2 lines 13-15: one gradient step of Q_theta_i, pi_phi and V_psi_i ----
                q_target = soft_q_target(b_reward, b_terminated, v_next, gammas)  # Eq. 20
                v_target = (q_pi - alpha * logp_pi).detach()  # Eq. 19, a ~ pi
                q_loss = 0.5 * (q - q_target[:, None]).pow(2).mean((1, 2))  # Eq. 20, per set
                v_loss = 0.5 * (v - v_target).pow(2).mean(1)  # Eq. 19, per set
                # departs from Eq. 21: alpha weighs log pi, as in Eq. 19 and 22 (the paper's
                # Eq. 21 drops it); Q_theta_1 only: the policy follows gamma1
                policy_loss = (alpha * logp_pi - q_pi[0]).mean()
                optimizer.zero_grad(set_to_none=True)
                (q_loss.sum() + v_loss.sum() + policy_loss).backward()
                optimizer.step()
                if args.autotune_alpha:
                    # departs from Eq. 19: alpha is tuned, where the paper keeps it constant
                    optimizers["temperature_optimizer"].zero_grad(set_to_none=True)
                    temperature.loss(logp_pi).backward()
                    optimizers["temperature_optimizer"].step()
                with torch.no_grad():  # the Polyak copy follows V_psi_i
                    for target_param, param in zip(vf_target.parameters(), vf.parameters()):
                        target_param.lerp_(param, args.tau)

                if adapt_now:  # ---- log (gamma1, gamma2 after this epoch's step) ----
                    now = clock.wall()
                    steps_per_second = (step - logged_at_step) / max(now - logged_at_time, 1e-9)
                    logged_at_step = step
                    logged_at_time = now
                    pad = [""] * (2 - k)  # set 2's columns stay empty while it does not train
                    values = adv_means + pad + q_loss.tolist() + pad + v_loss.tolist() + pad
                    values.append(policy_loss.item())
                    logs["updates"].writerow(format_update_row(state, sigma, delta, adv_gammas,
                                                               values, steps_per_second))
                    if state.adapting and state.gamma1 == state.gamma2:  # met: the rule is over
                        state.adapting = False  # set 2 is no longer computed or trained
                        state.met_update = state.update
                        state.met_step = step
                        tqdm.write(f"gamma1 met gamma2 at {state.gamma1:.4f} (step {step})")
                    goals = [goal for goal, _paths in state.recent]
                    paths = [paths for _goal, paths in state.recent]
                    bar.set_postfix(sps=f"{steps_per_second:.0f}", gamma1=f"{state.gamma1:.3f}",
                                    success=f"{np.mean(goals or [np.nan]):.2f}",
                                    paths=f"{np.mean(paths or [np.nan]):.2f}", refresh=False)
            bar.update(1)

            finished = step == args.total_steps
            if evaluation_due(step - 1, step, args.eval_every, finished):
                with clock.paused():  # evaluations are not training time
                    rows = evaluate(actor, args)
                for eval_row in rows:
                    logs["evals"].writerow([step, *eval_row, round(clock.cpu(), 1)])
                last_eval = eval_summary(rows)
            if run.checkpoint_due(finished):
                state.wall_time = clock.wall()
                state.cpu_time = clock.cpu()
                run.save_checkpoint(state, env, **optimizers, **nets)
    bar.close()
    env.close()
    return run.finish(state, last_eval)


def eval_summary(rows):
    """The last evaluation in words, for the line a finished run prints."""
    if rows[0][2] == "":  # not the arm
        returns = [float(row[1]) for row in rows]
        return f"return {np.mean(returns):.3g} per episode"
    success = np.mean([row[2] for row in rows])
    paths = np.mean([row[4] for row in rows])
    return f"success {success:.2f}, {paths:.2f} paths per episode"


def main(argv=None):
    return run_folder.run_main(train, parse_args, AGENT, argv)


if __name__ == "__main__":
    main()
