"""Planar-arm path planning in joint space among obstacles (Kim et al. 2022, section 5.2).

The off-policy test bed of the paper: SAC moves a planar robot arm from a random collision-free
configuration to a random collision-free goal configuration, under the paper's two uncertainties
(Gaussian noise on the joint transition and a random goal reward in {1, 2, 3}). pymunk does all the
geometry: the links are kinematic bodies with segment shapes, the obstacles are static shapes, and
a configuration collides when pymunk's `Space.shape_query` finds an obstacle touching a link.

Importing this module registers `PlanarArm-v0` (episodic) and `PlanarArmContinuing-v0`
(continuing). `python arm_env.py --frame figures/arm_frame.png` writes a rendered frame.
"""

import math

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

# Default obstacle layout for a total reach of 2.0 (base at the origin). Every obstacle is farther
# from the base (nearest points 1.28, 1.58, 1.33) than the first link of the 2-link arm reaches
# (1.04 with its half-thickness), so no obstacle blocks a whole band of the first joint: the free
# joint space stays one connected piece and every goal is reachable, yet some straight joint-space
# paths sweep the forearm through an obstacle, so the policy has to learn detours.
DEFAULT_OBSTACLES = (
    ("circle", 1.30, 0.80, 0.25),
    ("circle", -0.30, 1.75, 0.20),
    ("box", -1.60, -0.80, -1.25, -0.45),
)
LINK_RADIUS = 0.04  # half-thickness of a link segment (workspace units)
# The swept check's resolution (workspace units): no point of a link moves farther than this
# between two checked poses of a step, the link's own thickness
SWEEP_SPACING = 2 * LINK_RADIUS
JOINT_LIMIT = math.pi  # every joint lives in [-pi, pi]; no wrap-around (a real joint stop)
MIN_GOAL_DISTANCE_IN_BETAS = 4.0  # goals start at least 4*beta away (3+ full steps)
MAX_SAMPLING_TRIES = 10_000
MODES = ("episodic", "continuing")
OBSERVATIONS = ("joints", "workspace")
DEFAULT_MAX_STEPS = {"episodic": 100, "continuing": 5000}


class ArmEnv(gym.Env):
    """Planar n-link arm that must reach goal configurations without hitting obstacles.

    ## Description
    A planar arm with `n_links` rigid links (base fixed at the origin, total reach 2.0) moves in
    joint space. Each step the joints change by `beta * action` plus Gaussian noise (the paper's
    first uncertainty). Reaching the goal configuration pays a reward drawn uniformly from
    {1, 2, 3} (the paper's second uncertainty); touching an obstacle is penalised and ends the
    episode. Collisions are pymunk's answers: each link is a kinematic body with a
    `pymunk.Segment` shape placed from q, the space is reindexed for that body and
    `Space.shape_query` is asked whether the link touches a static obstacle. Links never collide
    with each other (one shape-filter group): self-collision is not modelled. The check covers
    the links' whole motion from q_t to q_{t+1} (`swept_check`, `sweep`), and the arm stops at
    the first pose that touches; the paper's MDP checks q_{t+1} alone, which long steps can
    jump through an obstacle past (`swept_check=False`).

    Two modes, one class (the paper's two settings):
    * `mode="episodic"`: the episode terminates when the goal is reached.
    * `mode="continuing"`: on arrival a new goal is drawn and the arm keeps going until it
      collides; `info["paths"]` counts the goals reached so far (the paper's Table 4 measure).

    ## Action Space
    `Box(-1, 1, (n_links,), float32)`: the change of each joint in units of `beta`. Actions
    outside [-1, 1] are clipped; NaN or infinite entries, or an array that does not hold
    `n_links` numbers, raise `ValueError`. Transition (paper, section 5.2), then clipped to the
    joint limits [-pi, pi] (no wrap-around; see elbow_limit):

        q_{t+1} = q_t + beta * a_t + eps_t,    eps_t ~ N(0, noise_std^2 I)

    ## Observation Space
    `observation="workspace"` (default): `Box(float32)` of shape `(8 * n_links,)`,
    `[cos q, sin q, (q_goal - q) / pi, q / pi, link ends of q, link ends of q_goal]`. cos/sin
    lie in [-1, 1]; the goal offset lies in [-2, 2] since both q and q_goal are in [-pi, pi]; it
    tells the policy which way and how far to move. `q / pi` says which side of the joint stop
    at +-pi the arm is on (cos/sin alone put -pi + e next to pi - e). The link ends are the
    workspace positions `(x, y) / reach` of the end of each link, for the current pose and for
    the goal pose, so that a network sees where the links are relative to the obstacles (the
    arm-learner search, figures/arm_search.md, learned with them).
    `observation="joints"`: shape `(3 * n_links,)`, the first three parts alone,
    `[cos q, sin q, (q_goal - q) / pi]` (the default before the search).

    ## Rewards
    * Goal reached, `||q_{t+1} - q_goal||_2 <= beta` (Euclidean norm in joint space, radians;
      the paper's `|q_{t+1} - q_goal| <= beta`): a reward drawn uniformly from {1, 2, 3}, also
      in `info["goal_reward"]`.
    * Collision: `-collision_penalty` (default -1.0), and the episode terminates. A collision
      takes precedence over reaching the goal in the same step.
    * Otherwise 0: a sparse task, as in the paper (no shaping).

    ## Starting State
    q_0 is uniform over the collision-free joint space [-pi, pi]^n_links (rejection sampling with
    pymunk). q_goal is uniform over the collision-free configurations at least 4 * beta from the
    current q (Euclidean, joint space): anywhere in the free joint space, as the paper draws them,
    but never trivially close; `max_goal_distance` bounds the distance too. Continuing mode draws
    each new goal the same way from the arrival pose.
    All randomness (start, goals, noise, goal reward) comes from `self.np_random`; the same seed
    gives the same trajectory for the same actions.

    ## Episode End
    * Termination: a collision (both modes), or reaching the goal (episodic mode only).
    * Truncation: after `max_episode_steps` steps without termination, `truncated=True` and
      `terminated=False` so learners bootstrap. `ArmEnv(...)` truncates itself (100 / 5000 steps
      by default); the registered ids leave it to gymnasium's `TimeLimit` instead
      (`max_episode_steps=100` / `5000` in their specs, the env's own limit off), so that
      `gym.make("PlanarArm-v0", max_episode_steps=N)` runs N steps. `TimeLimit` also sets
      `truncated=True` on a step that terminates at the limit; learners that end the episode on
      `terminated or truncated` and store `terminated` (as `sac_adg.py` does) are unaffected.
    * Calling `step()` after `terminated` or `truncated` without `reset()` warns once, as
      gymnasium's CartPole does, and then steps on as usual.

    ## Arguments
    `ArmEnv(mode="episodic", n_links=2, beta=0.8, noise_std=0.16, collision_penalty=1.0,
    max_episode_steps=None, link_lengths=None, obstacles=None, max_goal_distance=None,
    observation="workspace", elbow_limit=None, swept_check=True, render_mode=None)`

    * `mode="episodic"`: "episodic" or "continuing" (see above).
    * `n_links=2`: two links make the smallest arm whose joint space has real detours around
      obstacles; 3 also works.
    * `beta=0.8` rad per unit action: with the paper's goals (anywhere) the grid planner's path
      takes 6 steps (median; quartiles 5-8), so a goal's reward reaches the start of its path for
      gamma = 0.5 as well as for 0.99, while a straight line still fails (0.29 episodic success
      against the planner's 0.99): figures/arm_scale.md, whose criteria were fixed before any
      learner ran on it. The goal tolerance is beta (a Euclidean ball, as in the paper). The
      earlier scale: `beta=0.15, noise_std=0.03, swept_check=False` (the grid planner's paths: a
      median of 26 steps episodic, 23.5 on average continuing, on the committed arm grids'
      evaluation episodes).
    * `noise_std=0.16` rad (= 0.2 * beta). Departure from the paper, whose eps ~ N(0, 1) (a
      standard deviation of 1 rad) turns the motion into a random walk. At 0.2 * beta the noise
      causes every collision of the grid planner and costs it 62% of its continuing paths.
    * `collision_penalty=1.0`: the collision reward is `-collision_penalty` (give the magnitude,
      >= 0; the paper gives no value): half the mean goal reward, so collisions matter without
      freezing exploration.
    * `max_episode_steps=None`: the mode's default, 100 episodic (a lost arm is cut off soon, so
      SAC sees many start/goal pairs) or 5000 continuing (room for hundreds of paths, as the
      paper counts); `0`: the env never truncates itself (what the registered ids use, with a
      `TimeLimit` wrapper on top); otherwise an integer >= 1.
    * `link_lengths=None`: `n_links` equal links summing to 2.0, the reach the default
      obstacles are laid out for.
    * `obstacles=None`: the default layout of 2 circles and 1 box, 1.28-1.95 from the base
      (`DEFAULT_OBSTACLES`), which keeps the free joint space one connected piece (every goal is
      reachable). None when `n_links == 1`: any obstacle within a single link's reach cuts its
      1-D joint range in two and leaves goals unreachable. Otherwise a sequence of
      `("circle", x, y, r)` and `("box", x_min, y_min, x_max, y_max)`; `()` for none.
    * `max_goal_distance=None`: goals anywhere in the free joint space, the paper's random goals
      (at the default scale a straight joint-space path then reaches only 29% of them, so the
      task needs planning). A number (rad, > 4 * beta) keeps goals that near.
    * `observation="workspace"`: or "joints" (see Observation Space).
    * `elbow_limit=None`: every joint turns in [-pi, pi]. A number (rad, in (0, pi]) stops the
      joints after the first at +-elbow_limit, as a real arm's elbow stop would: below about 1.81
      rad it removes the fold (|q2| >= 1.81), where the forearm lies over the upper arm and no
      shoulder angle touches an obstacle (links do not collide with each other). Not in the
      paper; figures/arm_probe.py measures what it changes.
    * `swept_check=True`: collisions anywhere along a step's motion (`sweep`: one thickened
      pymunk segment query per link, then sub-steps of at most a link's thickness where that
      finds something); the arm stops where it first touches. A departure from section 5.2,
      whose MDP checks q_{t+1} only: `swept_check=False`. At beta = 0.8, 13.8% of straight-line
      steps pass through an obstacle that q_{t+1} alone misses (figures/arm_scale.md).
    * `render_mode=None`: or "rgb_array" (links, obstacles and the goal pose in a 400x400 image).

    ## Info
    `info` of every step: `goal_reached` (bool, this step), `collision` (bool), `paths` (int,
    goals reached so far this episode; 0 or 1 in episodic mode) and, when the goal was reached,
    `goal_reward` (int in {1, 2, 3}). `reset` returns `paths=0` and both flags False.

    ## State
    For teaching and tests: `env.q` and `env.q_goal` (NumPy arrays, settable; setting `q` moves
    the pymunk links) and `env.collides(q) -> bool` asks pymunk about any configuration and
    leaves the env's state unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}
    # None while the episode runs, then the steps taken after it ended (CartPole's counter). A
    # class attribute, so envs pickled before it existed (sac_adg.py checkpoints) still step.
    _steps_beyond_end = None

    # departs from section 5.2: noise_std=0.16 rad (0.2 * beta), where the paper's eps ~ N(0, 1)
    # (1 rad) makes the motion a random walk
    def __init__(self, mode="episodic", n_links=2, beta=0.8, noise_std=0.16,
                 collision_penalty=1.0, max_episode_steps=None, link_lengths=None,
                 obstacles=None, max_goal_distance=None, observation="workspace",
                 elbow_limit=None, swept_check=True, render_mode=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        _require(_is_int(n_links) and n_links >= 1, "n_links must be an integer >= 1", n_links)
        _require(_is_real(beta) and beta > 0, "beta must be a finite number > 0", beta)
        _require(_is_real(noise_std) and noise_std >= 0,
                 "noise_std must be a finite number >= 0", noise_std)
        _require(_is_real(collision_penalty) and collision_penalty >= 0,
                 "collision_penalty is the magnitude of the collision reward (reward = "
                 "-collision_penalty) and must be a finite number >= 0", collision_penalty)
        if max_episode_steps is None:
            max_episode_steps = DEFAULT_MAX_STEPS[mode]
        _require(_is_int(max_episode_steps) and max_episode_steps >= 0,
                 "max_episode_steps must be None (the mode's default), 0 (no time limit of the "
                 "env's own) or an integer >= 1", max_episode_steps)
        _require(elbow_limit is None or (_is_real(elbow_limit) and 0 < elbow_limit <= math.pi),
                 "elbow_limit must be None or a number of radians in (0, pi]", elbow_limit)
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        n_links = int(n_links)
        if link_lengths is None:
            link_lengths = [2.0 / n_links] * n_links
        _require(np.ndim(link_lengths) == 1 and len(link_lengths) == n_links
                 and all(_is_real(x) and x > 0 for x in link_lengths),
                 f"link_lengths must be {n_links} positive numbers", link_lengths)
        min_goal_distance = MIN_GOAL_DISTANCE_IN_BETAS * beta
        _require(max_goal_distance is None
                 or (_is_real(max_goal_distance) and max_goal_distance > min_goal_distance),
                 f"max_goal_distance must be None or > 4 * beta = {min_goal_distance:g} (goals "
                 "start at least 4 * beta away)", max_goal_distance)
        if obstacles is None:
            obstacles = DEFAULT_OBSTACLES if n_links > 1 else ()
        self.obstacles = tuple(_check_obstacle(o) for o in obstacles)

        self.mode = mode
        self.n_links = n_links
        self.beta = float(beta)
        self.noise_std = float(noise_std)
        self.collision_penalty = float(collision_penalty)
        self.max_episode_steps = int(max_episode_steps)
        self.link_lengths = tuple(float(x) for x in link_lengths)
        # how far the arm reaches beyond each joint: a joint's turn moves no point farther than
        # the turn times this (ArmEnv.sweep)
        self._reach_beyond = [sum(self.link_lengths[i:]) for i in range(n_links)]
        self.swept_check = bool(swept_check)
        self.render_mode = render_mode
        self.min_goal_distance = float(min_goal_distance)
        self.max_goal_distance = math.inf if max_goal_distance is None else float(max_goal_distance)
        # each joint's stop: the first joint at +-pi, the others at +-elbow_limit if given
        self.elbow_limit = elbow_limit
        self.joint_limits = [JOINT_LIMIT] * n_links
        if elbow_limit is not None:
            self.joint_limits = [JOINT_LIMIT] + [float(elbow_limit)] * (n_links - 1)

        # departs from section 5.2: actions in [-1, 1], where the paper writes (0, 1), with which
        # q_{t+1} = q_t + beta a_t + eps_t could only move the joints up
        self.action_space = spaces.Box(-1.0, 1.0, (n_links,), np.float32)
        self.observation = observation
        high = [1.0] * (2 * n_links) + [2.0] * n_links  # cos q, sin q, the goal offset
        if observation == "workspace":
            high += [1.0] * n_links + [1.0] * (4 * n_links)  # q / pi, the link ends (x, y)
        high = np.array(high, dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)

        # pymunk world, built once: steps only move the kinematic link bodies.
        self.space = pymunk.Space()
        for o in self.obstacles:
            if o[0] == "circle":
                shape = pymunk.Circle(self.space.static_body, o[3], (o[1], o[2]))
            else:
                _, x0, y0, x1, y1 = o
                corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
                shape = pymunk.Poly(self.space.static_body, corners)
            self.space.add(shape)
        link_filter = pymunk.ShapeFilter(group=1)  # same group: links never report each other
        self._query_filter = link_filter  # ArmEnv._clear's queries do not report the links
        self._bodies, self._links = [], []
        for length in self.link_lengths:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            seg = pymunk.Segment(body, (0.0, 0.0), (length, 0.0), LINK_RADIUS)
            seg.filter = link_filter
            self.space.add(body, seg)
            self._bodies.append(body)
            self._links.append(seg)

        # The state lives in plain Python lists: for 2-3 joints, float arithmetic is several
        # times cheaper per step than NumPy calls on tiny arrays (the speed target is 20k steps/s).
        self._q = [0.0] * n_links
        self._q_goal = [0.0] * n_links
        self._place(self._q)
        self._steps = 0
        self._paths = 0
        self._collided = False
        self._background = None

    # ---------------------------------------------------------------- geometry (pymunk)
    def _place(self, q):
        """Move the link bodies to configuration q; return True if any link touches an obstacle."""
        x = y = angle = 0.0
        hit = False
        space = self.space
        for body, seg, qi, length in zip(self._bodies, self._links, q, self.link_lengths):
            angle += qi
            body.position = (x, y)
            body.angle = angle
            space.reindex_shapes_for_body(body)
            if not hit and space.shape_query(seg):
                hit = True
            x += length * math.cos(angle)
            y += length * math.sin(angle)
        return hit

    def sweep(self, q_from, q_to):
        """The first pose along the straight joint-space motion from q_from to q_to at which a link
        touches an obstacle, or None if the whole motion is free (q_from itself is not checked).

        Sub-steps: the motion is cut into pieces short enough that no point of a link moves more
        than SWEEP_SPACING between two checked poses. A point of the arm moves at most
        sum_i |dq_i| * (the reach beyond joint i) over the whole motion, so any obstacle that a
        link enters deeper than SWEEP_SPACING / 2 is found (tests/test_arm_env.py checks this
        against a 25 times finer sweep). The env's state is unchanged."""
        q_from = self._as_config(q_from, "q_from")
        q_to = self._as_config(q_to, "q_to")
        stop = self._sweep(q_from, q_to)
        self._place(self._q)
        if stop is None:
            return None
        return np.array(stop)

    def _sweep(self, q_from, q_to):
        """sweep() on lists of floats, leaving the links at the returned pose or at q_to."""
        bound = 0.0
        reach = self._reach_beyond
        for a, b, r in zip(q_from, q_to, reach):
            bound += abs(b - a) * r
        # Every pose of the motion lies within bound / 2 of its middle pose, point by point: if
        # the middle pose's links, thickened by bound / 2, touch nothing, no pose of the motion
        # does (one pymunk query per link; most steps end here)
        middle = [0.5 * (a + b) for a, b in zip(q_from, q_to)]
        if self._clear(middle, 0.5 * bound):
            self._place(q_to)
            return None
        pieces = max(1, math.ceil(bound / SWEEP_SPACING))
        for k in range(1, pieces + 1):
            fraction = k / pieces
            q = [a + fraction * (b - a) for a, b in zip(q_from, q_to)]
            if k == pieces:
                q = list(q_to)
            if self._place(q):
                return q
        return None

    def _clear(self, q, margin):
        """True if no link of pose q, thickened by margin, touches an obstacle (pymunk segment
        queries; the links themselves are not placed)."""
        x = 0.0
        y = 0.0
        angle = 0.0
        for qi, length in zip(q, self.link_lengths):
            angle += qi
            x_end = x + length * math.cos(angle)
            y_end = y + length * math.sin(angle)
            if self.space.segment_query((x, y), (x_end, y_end), LINK_RADIUS + margin,
                                        self._query_filter):
                return False
            x = x_end
            y = y_end
        return True

    def collides(self, q):
        """Ask pymunk whether configuration q touches an obstacle; the env's state is unchanged."""
        q = self._as_config(q, "q")
        hit = self._place(q)
        self._place(self._q)
        return hit

    def _sample_free(self, away_from=None, rng=None):
        """A uniform collision-free q in the joint limits; with away_from, one whose distance from
        it lies in [min_goal_distance, max_goal_distance] (rejection sampling). Draws from
        self.np_random, or from rng if given. Moves the pymunk links (callers put them back)."""
        if rng is None:
            rng = self.np_random
        n = self.n_links
        limits = self.joint_limits
        shell = away_from is not None and self.max_goal_distance < math.inf
        if shell:  # sample the shell itself: far fewer rejections than drawing from the whole box
            lo, hi = self.min_goal_distance ** n, self.max_goal_distance ** n
        for _ in range(MAX_SAMPLING_TRIES):
            if shell:
                # uniform direction, radius with density ~ r^(n-1): uniform in the n-d shell
                d = rng.standard_normal(n)
                norm = math.sqrt(float(d @ d))
                if norm == 0.0:
                    continue
                r = (lo + (hi - lo) * rng.random()) ** (1.0 / n)
                q = [c + r * x / norm for c, x in zip(away_from, d.tolist())]
                if any(abs(x) > limit for x, limit in zip(q, limits)):
                    continue
            else:
                q = rng.uniform(-np.array(limits), np.array(limits), n).tolist()
                if away_from is not None and math.dist(q, away_from) < self.min_goal_distance:
                    continue
            if not self._place(q):
                return q
        raise RuntimeError(f"no collision-free configuration found in {MAX_SAMPLING_TRIES} tries: "
                           "the obstacles cover (almost) all of the joint space")

    def draw_goal(self, q, rng):
        """A goal drawn from pose q as the env draws one (Starting State: free, at least 4 beta
        from q, within max_goal_distance), from the generator rng, not the env's own: what the
        continuing env would give after an arrival at q, for hindsight copies (sac_adg.py). The
        env's state and its random numbers are unchanged."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator (not the env's own), got {rng!r}")
        q = self._as_config(q, "q")
        goal = self._sample_free(away_from=q, rng=rng)
        self._place(self._q)
        return np.array(goal)

    # ---------------------------------------------------------------- state
    def _as_config(self, q, name):
        arr = np.array(q, dtype=np.float64).reshape(-1)
        if arr.shape != (self.n_links,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be {self.n_links} finite joint angles, got {q!r}")
        return arr.tolist()

    @property
    def q(self):
        return np.array(self._q)

    @q.setter
    def q(self, value):
        self._q = self._as_config(value, "q")
        self._collided = self._place(self._q)

    @property
    def q_goal(self):
        return np.array(self._q_goal)

    @q_goal.setter
    def q_goal(self, value):
        self._q_goal = self._as_config(value, "q_goal")

    def _get_obs(self):
        return self.observe(self._q, self._q_goal)

    def observe(self, q, q_goal):
        """The observation of pose q with goal q_goal (see Observation Space): what the env
        returns at q, also for a goal it did not draw (hindsight relabelling, sac_adg.py)."""
        # departs from section 5.2: the state is q_t alone in the paper; the observation adds
        # the goal, drawn anew each episode, which a policy must see to know where to go
        features = [math.cos(x) for x in q] + [math.sin(x) for x in q]
        features += [(g - x) / math.pi for g, x in zip(q_goal, q)]
        if self.observation == "workspace":
            features += [x / math.pi for x in q]
            features += self.link_ends(q)
            features += self.link_ends(q_goal)
        return np.array(features, dtype=np.float32)

    def reaches(self, q, q_goal):
        """The goal test of Rewards: ||q - q_goal||_2 <= beta (joint space, radians)."""
        return math.dist(q, q_goal) <= self.beta

    def link_ends(self, q):
        """[x1, y1, x2, y2, ...]: where each link of configuration q ends, divided by the reach."""
        reach = sum(self.link_lengths)
        x = 0.0
        y = 0.0
        angle = 0.0
        ends = []
        for qi, length in zip(q, self.link_lengths):
            angle += qi
            x += length * math.cos(angle)
            y += length * math.sin(angle)
            ends += [x / reach, y / reach]
        return ends

    # ---------------------------------------------------------------- gymnasium API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._q = self._sample_free()
        self._q_goal = self._sample_free(away_from=self._q)
        self._place(self._q)
        self._steps = 0
        self._paths = 0
        self._collided = False
        self._steps_beyond_end = None
        return self._get_obs(), {"goal_reached": False, "collision": False, "paths": 0}

    def step(self, action):
        # Checked before any random number is drawn, so a rejected action leaves np_random as
        # it was. NaN would otherwise pass the clipping below and corrupt q.
        try:
            a = np.asarray(action).reshape(self.n_links).tolist()
            valid = all(map(math.isfinite, a))
        except (ValueError, TypeError):  # wrong number of entries, or not numbers
            valid = False
        if not valid:
            raise ValueError(f"action must be {self.n_links} finite numbers, got {action!r}")
        if self._steps_beyond_end is not None:
            if self._steps_beyond_end == 0:
                gym.logger.warn(
                    "You are calling 'step()' even though this environment has already returned "
                    "terminated = True or truncated = True. You should always call 'reset()' once "
                    "you receive 'terminated = True' or 'truncated = True' -- any further steps "
                    "are undefined behavior.")
            self._steps_beyond_end += 1
        beta = self.beta
        if self.noise_std > 0.0:
            eps = (self.noise_std * self.np_random.standard_normal(self.n_links)).tolist()
        else:
            eps = [0.0] * self.n_links
        # Paper, section 5.2: q_{t+1} = q_t + beta * a_t + eps_t (action clipped to the Box, the
        # result clipped to the joint limits).
        q = [min(max(qi + beta * min(max(ai, -1.0), 1.0) + ei, -limit), limit)
             for qi, ai, ei, limit in zip(self._q, a, eps, self.joint_limits)]
        self._steps += 1
        if self.swept_check:
            # departs from section 5.2: a collision anywhere along the step's motion, not only at
            # q_{t+1}; the arm stops at the first pose that touches
            stop = self._sweep(self._q, q)
            collision = stop is not None
            if collision:
                q = stop
        else:
            collision = self._place(q)
        self._q = q
        self._collided = collision
        info = {"goal_reached": False, "collision": collision, "paths": self._paths}
        if collision:
            reward, terminated = -self.collision_penalty, True
        elif self.reaches(q, self._q_goal):
            goal_reward = int(self.np_random.integers(1, 4))  # uniform over {1, 2, 3}
            reward = float(goal_reward)
            self._paths += 1
            info.update(goal_reached=True, goal_reward=goal_reward, paths=self._paths)
            if self.mode == "episodic":
                terminated = True
            else:
                terminated = False
                self._q_goal = self._sample_free(away_from=q)
                self._place(q)  # sampling moved the links; put them back at the arm's pose
        else:
            reward, terminated = 0.0, False
        # max_episode_steps = 0: no limit of the env's own (gymnasium.make's TimeLimit truncates)
        truncated = not terminated and 0 < self.max_episode_steps <= self._steps
        if (terminated or truncated) and self._steps_beyond_end is None:
            self._steps_beyond_end = 0
        return self._get_obs(), reward, terminated, truncated, info

    # ---------------------------------------------------------------- rendering (NumPy raster)
    _SIZE = 400
    _EXTENT = 2.25  # half-width of the drawn workspace

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        size, ext = self._SIZE, self._EXTENT
        if self._background is None:
            c = (np.arange(size) + 0.5) / size * 2 * ext - ext
            self._px, self._py = np.meshgrid(c, -c)  # image rows go down, y goes up
            img = np.full((size, size, 3), 255, dtype=np.uint8)
            reach = sum(self.link_lengths)
            img[self._px ** 2 + self._py ** 2 <= reach ** 2] = (236, 240, 245)
            for o in self.obstacles:
                if o[0] == "circle":
                    mask = (self._px - o[1]) ** 2 + (self._py - o[2]) ** 2 <= o[3] ** 2
                else:
                    mask = ((self._px >= o[1]) & (self._px <= o[3])
                            & (self._py >= o[2]) & (self._py <= o[4]))
                img[mask] = (90, 90, 100)
            self._background = img
        img = self._background.copy()
        self._draw_arm(img, self._q_goal, (120, 200, 120), joint=(60, 140, 60))
        colour = (210, 50, 50) if self._collided else (40, 90, 200)
        self._draw_arm(img, self._q, colour, joint=(20, 20, 40))
        return img

    def _draw_arm(self, img, q, colour, joint):
        pts = [(0.0, 0.0)]
        angle = 0.0
        for qi, length in zip(q, self.link_lengths):
            angle += qi
            x, y = pts[-1]
            pts.append((x + length * math.cos(angle), y + length * math.sin(angle)))
        width = max(LINK_RADIUS, 1.5 * 2 * self._EXTENT / self._SIZE)
        for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:]):
            dx, dy = x1 - x0, y1 - y0
            t = np.clip(((self._px - x0) * dx + (self._py - y0) * dy) / (dx * dx + dy * dy), 0, 1)
            d2 = (self._px - x0 - t * dx) ** 2 + (self._py - y0 - t * dy) ** 2
            img[d2 <= width ** 2] = colour
        for x, y in pts:
            img[(self._px - x) ** 2 + (self._py - y) ** 2 <= (1.6 * width) ** 2] = joint


def _is_int(x):
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _is_real(x):
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) \
        and math.isfinite(x)


def _require(ok, message, value):
    if not ok:
        raise ValueError(f"{message}, got {value!r}")


def _check_obstacle(o):
    try:
        kind, values = o[0], [float(v) for v in o[1:]]
    except (TypeError, ValueError, IndexError, KeyError):
        kind, values = None, []
    if kind == "circle" and len(values) == 3 and values[2] > 0:
        return ("circle", *values)
    if kind == "box" and len(values) == 4 and values[0] < values[2] and values[1] < values[3]:
        return ("box", *values)
    raise ValueError('each obstacle must be ("circle", x, y, r) with r > 0 or '
                     f'("box", x_min, y_min, x_max, y_max) with min < max, got {o!r}')


def registered_arm(mode, **kwargs):
    """The registered ids' entry point: an ArmEnv with no time limit of its own
    (`max_episode_steps=0`), because gymnasium's TimeLimit applies the spec's limit, which
    `gym.make(id, max_episode_steps=N)` overrides; the env's own would cut every episode first."""
    return ArmEnv(mode=mode, max_episode_steps=0, **kwargs)


def _register():
    """Register both ids once: re-importing (or importlib.reload) must not raise. The time limit
    lives in the spec (100 episodic, 5000 continuing), so `gym.make` and `gym.make_vec` wrap it."""
    for env_id, mode in (("PlanarArm-v0", "episodic"), ("PlanarArmContinuing-v0", "continuing")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="arm_env:registered_arm",
                         max_episode_steps=DEFAULT_MAX_STEPS[mode], kwargs={"mode": mode})


_register()


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Write one rendered frame of the planar arm.")
    parser.add_argument("--frame", default="figures/arm_frame.png", help="output PNG path")
    parser.add_argument("--seed", type=int, default=0, help="reset seed for start and goal")
    parser.add_argument("--steps", type=int, default=0,
                        help="steps of a straight-line policy before the frame (it ignores the "
                             "obstacles, so it may collide: the arm is then drawn red)")
    args = parser.parse_args()
    if args.steps < 0:
        parser.error("--steps must be >= 0")
    import matplotlib.pyplot as plt

    env = ArmEnv(render_mode="rgb_array")
    env.reset(seed=args.seed)
    for _ in range(args.steps):
        _, _, terminated, truncated, _ = env.step(np.clip((env.q_goal - env.q) / env.beta, -1, 1))
        if terminated or truncated:
            break
    plt.imsave(args.frame, env.render())
    print(f"wrote {args.frame}")
