"""Reference controllers for the planar arm (arm_env.py): a floor and a ceiling for the agents.

    python arm_reference.py runs/RUN/args.json     # both controllers on that run's eval episodes

Both controllers have the trained actor's interface, `act(obs, deterministic=False)`, so
`sac_adg.evaluate(controller, args)` plays them on exactly the evaluation episodes of the agents
(same env kwargs, same seeds `args.seed + sac_adg.EVAL_SEED + k`, same step cap).

* `StraightLine`, the floor: steers straight at the goal in joint space,
  `a = clip((q_goal - q) / beta, -1, 1)`, blind to the obstacles. It reads only the goal offset
  in the observation. Whatever it reaches needs no learning beyond "go towards the goal"; an
  agent below it has not even learned that, and the gap between it and the ceiling is what
  learning to avoid obstacles can win.
* `GridPlanner`, the ceiling: knows the geometry (it asks the env's own pymunk `collides(q)`
  once per cell of a joint-space grid), plans a shortest collision-free path with A* on the
  8-connected grid, keeping a safety margin from the obstacles, and follows it step by step
  under the transition noise. A learned policy is told only the pose and the goal and has to
  learn the geometry from collisions; the planner is given it, so its success and paths per
  episode are about as good as the task allows under its noise.

Both read only the first 3 * n_links entries of the observation, `[cos q, sin q,
(q_goal - q) / pi]`, which `observation="workspace"` keeps in front of its extra features.

`evaluate_reference(name, args)` returns `sac_adg.evaluate`'s rows for one controller and
`summarize(rows)` their means (success, collisions, paths, length), for the tables.
"""

import argparse
import dataclasses
import heapq
import json
import math
import os

import numpy as np

import sac_adg

# Grid and follower settings, chosen by measurement on the default arm (continuing, 5000 steps,
# 20 episodes, seed 1; paths per episode with goals within 1 rad / anywhere):
# margin 1 cell: 144 / 27, 2: 878 / 198, 3: 896 / 204, 4: 870 / 206, 5: 843 / 192;
# lookahead (margin 3) 1.0 beta: 814 / 184, 1.5: 896 / 204 (margin 2, 2.0 beta: 284 / 144).
# Cells of 0.1 rad (margin 1 or 2): up to 2 of 10 1000-step continuing episodes collided (none
# at 0.05) and some goals' nearest nodes all collide; 0.025 (margin 6) was no better for 4x the
# grid-building time and 5-8x the evaluation time.
CELL = 0.05  # rad: grid spacing about this (2 pi / 126 = 0.0499 for [-pi, pi])
# The margin kept clear of obstacles: 3 noise stds of the env, and at least 3 cells. Measured
# best on both scales: 3 cells at noise_std 0.03 (above), and 3 stds (10 cells) at beta 0.8,
# noise_std 0.16, where 5 and 7 stds completed 285 and 122 paths against 312
# (figures/arm_scale.md)
MARGIN_NOISE_STDS = 3.0
MIN_MARGIN = 3  # cells
MARGIN_COST = 10.0  # cost factor per cell of depth into the margin: passable when no other way
LOOKAHEAD = 1.5  # in units of beta: how far along the path the follower aims
# Farther than this from the path, plan anew: 2 cells (not tuned), or half a step where that is
# farther (long noisy steps leave the path by more than 2 cells without being lost)
REPLAN_DISTANCE = 2.0  # cells
REPLAN_BETAS = 0.5  # steps (beta)


def joint_angles(obs, n_links):
    """q from the observation [cos q, sin q, (q_goal - q) / pi]: atan2 keeps the sign of sin,
    so joint stops at +-pi come back as +-pi (float32 rounding never flips the sign)."""
    cos_q = obs[:n_links].astype(np.float64)
    sin_q = obs[n_links:2 * n_links].astype(np.float64)
    return np.arctan2(sin_q, cos_q)


def goal_offset(obs, n_links):
    """q_goal - q (radians) from the observation."""
    return math.pi * obs[2 * n_links:3 * n_links].astype(np.float64)


class StraightLine:
    """The floor: a = clip((q_goal - q) / beta, -1, 1), from the observation alone."""

    def __init__(self, env):
        self.beta = env.unwrapped.beta
        self.n_links = env.unwrapped.n_links

    def act(self, obs, deterministic=False):
        """The action towards the goal (deterministic either way: there is no randomness)."""
        offset = goal_offset(np.asarray(obs), self.n_links)
        return np.clip(offset / self.beta, -1.0, 1.0).astype(np.float32)


class GridPlanner:
    """The ceiling: A* on a joint-space grid of the env's geometry, followed under the noise.

    The grid has nodes at `linspace(-pi, pi, n)` per joint (n - 1 = ceil(2 pi / cell)); a node
    is colliding when the env's `collides` says so (n^2 pymunk checks, once per planner). A*
    never enters a colliding node; entering a node within `margin` nodes (8-neighbourhood) of
    one costs `1 + margin_cost * depth` times the step length, depth = margin + 1 - its
    distance in nodes to the nearest colliding node. Paths keep `margin` cells of clearance
    wherever the free space allows, yet a start or goal close to an obstacle (or a narrow gap)
    is still reachable, by the way that goes least deep. A path runs from the free nodes around
    the current q to the cheapest node within beta / 2 of the goal: arriving there reaches the
    goal (tolerance beta) even under noise, and that node may lie farther from an obstacle
    than the goal itself. (If no free node is that near, as on a coarse grid, the path goes
    through the goal's nearest free node to the goal.)

    Following: each step, q is read from the observation, the nearest path point is searched a
    little ahead of the last one (never a later loop of the path), and the action aims at the
    path point `lookahead * beta` further along: `a = clip((target - q) / beta, -1, 1)`. The
    path is kept for its goal (a new goal plans a new one) and replanned from q when the noise
    has pushed the arm more than `REPLAN_DISTANCE` cells (or half a step, if more) away from it.
    The margin defaults to MARGIN_NOISE_STDS noise stds of the env, in cells, at least
    MIN_MARGIN cells.
    """

    def __init__(self, env, cell=CELL, margin=None, margin_cost=MARGIN_COST,
                 lookahead=LOOKAHEAD):
        arm = env.unwrapped
        if arm.n_links != 2:
            raise ValueError(f"GridPlanner plans for a 2-link arm only, this env has "
                             f"{arm.n_links} links (a grid of 3 joints is {int(2 * math.pi / cell)}"
                             "^3 collision checks)")
        self.beta = arm.beta
        self.n = math.ceil(2.0 * math.pi / cell) + 1
        self.nodes = np.linspace(-math.pi, math.pi, self.n)
        self.spacing = self.nodes[1] - self.nodes[0]
        self.lookahead = lookahead * self.beta
        if margin is None:
            margin = margin_cells(arm.noise_std, MARGIN_NOISE_STDS, cell)
        self.margin = margin
        # how far the arm may stray from the path before a replan, and how far ahead along the
        # path its nearest point is looked for: a few cells, or more where steps are long
        self.replan_distance = max(REPLAN_DISTANCE * self.spacing, REPLAN_BETAS * self.beta)
        self.window = max(WINDOW, math.ceil(WINDOW_BETAS * self.beta / self.spacing))
        colliding = np.zeros((self.n, self.n), dtype=bool)
        for i, q0 in enumerate(self.nodes):
            for j, q1 in enumerate(self.nodes):
                colliding[i, j] = arm.collides((q0, q1))
        self.colliding = colliding
        self.clearance = clearance(colliding, margin + 1)
        # Entering a node costs its factor times the step length: 1 in the open, and more the
        # closer to an obstacle, so paths (and their ends near the goal) keep the deepest
        # clearance they can. A flat Python list: A* runs in plain Python, where list
        # indexing is far cheaper than NumPy scalar access. None marks a colliding node.
        depth = np.maximum(margin + 1 - self.clearance, 0)
        factor = (1.0 + margin_cost * depth).ravel().tolist()
        self.cost = [None if c else f for c, f in zip(colliding.ravel().tolist(), factor)]
        self.path = None
        self.arc = None
        self.goal = None
        self.index = 0

    # ---------------------------------------------------------------- planning
    def plan(self, q, q_goal):
        """Cheapest grid path from q to within beta / 2 of q_goal: an (m, 2) array of points.

        A* with a Euclidean heuristic (admissible for 8-connected steps of length 1 and sqrt 2).
        Raises RuntimeError if the goal cannot be reached through non-colliding nodes."""
        n = self.n
        goal_cell = (np.asarray(q_goal) + math.pi) / self.spacing
        # In cells: end within beta / 2 of the goal, or at the goal's nearest free node if none
        # is that near (a coarse grid, a goal in a corner of an obstacle); q_goal is then the
        # path's last point.
        goal_nodes = self.start_nodes(q_goal)
        if not goal_nodes:
            raise RuntimeError(f"no collision-free grid node next to the goal {q_goal}")
        nearest_free = min(distance for _, distance in goal_nodes)
        radius = max(0.5 * self.beta / self.spacing, nearest_free) + 1e-9  # rounding: include it
        # Heuristic in cells; consistent: it changes by at most the length of a step.
        def heuristic(index):
            di = index // n - goal_cell[0]
            dj = index % n - goal_cell[1]
            return max(0.0, math.sqrt(di * di + dj * dj) - radius)

        came_from = {}
        best = {}
        frontier = []
        for index, distance in self.start_nodes(q):
            best[index] = distance
            came_from[index] = None
            heapq.heappush(frontier, (distance + heuristic(index), distance, index))
        end = None
        while frontier:
            _, g, index = heapq.heappop(frontier)
            if g > best[index]:
                continue  # a stale entry: a shorter way to this node was found after it
            if heuristic(index) == 0.0:
                end = index
                break
            i, j = divmod(index, n)
            for di, dj, length in NEIGHBOURS:
                ni = i + di
                nj = j + dj
                if ni < 0 or nj < 0 or ni >= n or nj >= n:
                    continue  # joint stops: no wrap-around
                neighbour = ni * n + nj
                factor = self.cost[neighbour]
                if factor is None:
                    continue
                new_g = g + length * factor
                if new_g < best.get(neighbour, math.inf):
                    best[neighbour] = new_g
                    came_from[neighbour] = index
                    heapq.heappush(frontier, (new_g + heuristic(neighbour), new_g, neighbour))
        if end is None:
            raise RuntimeError(f"no collision-free grid path from {q} to {q_goal}")
        cells = []
        while end is not None:
            cells.append(divmod(end, n))
            end = came_from[end]
        cells.reverse()
        path = self.nodes[np.array(cells)]
        if math.dist(path[-1], q_goal) > 0.5 * self.beta:
            path = np.vstack([path, q_goal])
        return path

    def start_nodes(self, q):
        """(node, distance in cells) pairs of the non-colliding nodes of the 3 x 3 block around
        q's nearest node: where a path from q starts (q itself is free, its nearest node may not
        be) and the goal's nearest free node."""
        ci, cj = self.cell_of(q)
        starts = []
        for i in range(max(ci - 1, 0), min(ci + 2, self.n)):
            for j in range(max(cj - 1, 0), min(cj + 2, self.n)):
                if self.cost[i * self.n + j] is None:
                    continue
                distance = math.dist(q, (self.nodes[i], self.nodes[j])) / self.spacing
                starts.append((i * self.n + j, distance))
        return starts

    def cell_of(self, q):
        """Indices of the grid node nearest to q."""
        cell = np.rint((np.asarray(q) + math.pi) / self.spacing).astype(int)
        return np.clip(cell, 0, self.n - 1)

    # ---------------------------------------------------------------- following
    def act(self, obs, deterministic=False):
        """The action towards the path point `lookahead` ahead (the planner draws no random
        numbers, so deterministic changes nothing)."""
        obs = np.asarray(obs)
        q = joint_angles(obs, 2)
        q_goal = q + goal_offset(obs, 2)
        # The goal as read back from float32 observations wobbles by ~1e-7 rad from step to
        # step: compare at 1e-4 rad, far below the 4 beta between consecutive goals.
        goal = tuple(np.round(q_goal, 4))
        if goal != self.goal:
            self.replan(q, q_goal, goal)
        window = self.path[self.index:self.index + self.window]
        distances = np.linalg.norm(window - q, axis=1)
        nearest = int(np.argmin(distances))
        if distances[nearest] > self.replan_distance:
            self.replan(q, q_goal, goal)
            nearest = 0
        self.index = self.index + nearest
        target = point_at(self.path, self.arc, self.arc[self.index] + self.lookahead)
        return np.clip((target - q) / self.beta, -1.0, 1.0).astype(np.float32)

    def replan(self, q, q_goal, goal):
        """A new path from q, its arc lengths, and the progress along it back to the start."""
        self.path = self.plan(q, q_goal)
        steps = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(steps)])
        self.goal = goal
        self.index = 0


# 8-connected moves (row step, column step, length in cells)
NEIGHBOURS = tuple((di, dj, math.hypot(di, dj))
                   for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj)
# How far ahead of the last nearest path point the next one is looked for: 12 points (~0.6 rad
# of path), or three steps' worth where that is more (a long step can pass 12 points)
WINDOW = 12  # path points
WINDOW_BETAS = 3.0  # steps (beta)


def margin_cells(noise_std, noise_stds, cell=CELL):
    """A safety margin of noise_stds noise stds in grid cells (of the spacing a planner with this
    cell size has), at least MIN_MARGIN cells."""
    n = math.ceil(2.0 * math.pi / cell) + 1
    spacing = 2.0 * math.pi / (n - 1)
    return max(MIN_MARGIN, round(noise_stds * noise_std / spacing))


def dilate(mask, cells):
    """mask grown by `cells` nodes in the 8-neighbourhood (no wrap-around at the edges)."""
    grown = mask.copy()
    for _ in range(cells):
        padded = np.pad(grown, 1)
        rows, cols = grown.shape
        for di in (0, 1, 2):
            for dj in (0, 1, 2):
                grown = grown | padded[di:di + rows, dj:dj + cols]
    return grown


def clearance(colliding, cap):
    """Per node, the 8-neighbourhood distance in nodes to the nearest colliding node (0 on
    one), capped at `cap`."""
    distance = np.full(colliding.shape, cap)
    reached = colliding.copy()
    for d in range(cap):
        distance[reached & (distance == cap)] = d
        reached = dilate(reached, 1)
    return distance


def point_at(path, arc, s):
    """The point at arc length s along the path (its last point beyond the end)."""
    if s >= arc[-1]:
        return path[-1]
    k = int(np.searchsorted(arc, s, side="right"))
    fraction = (s - arc[k - 1]) / (arc[k] - arc[k - 1])
    return path[k - 1] + fraction * (path[k] - path[k - 1])


CONTROLLERS = {"straight_line": StraightLine, "grid_planner": GridPlanner}


def evaluate_reference(name, args):
    """sac_adg.evaluate's rows for the controller `name` (a key of CONTROLLERS) on the
    evaluation episodes of args; the controller sees the env that evaluate will make."""
    env = sac_adg.make_env(args)
    controller = CONTROLLERS[name](env)
    env.close()
    rows, _summary = sac_adg.evaluate(controller, args)
    return rows


def summarize(rows):
    """Means over sac_adg.evaluate's rows: success (goal reached), collision, paths, length."""
    columns = np.array([[row["goal_reached"], row["collision"], row["paths"], row["length"]]
                        for row in rows], dtype=float)
    success, collision, paths, length = columns.mean(axis=0).tolist()
    return {"success": success, "collision": collision, "paths": paths, "length": length}


def load_args(path):
    """sac_adg.Args from a run's args.json (or its folder); unknown keys are left out."""
    if os.path.isdir(path):
        path = os.path.join(path, "args.json")
    with open(path) as f:
        saved = json.load(f)
    names = {f.name for f in dataclasses.fields(sac_adg.Args)}
    return sac_adg.Args(**{k: v for k, v in saved.items() if k in names})


def main(argv=None):
    parser = argparse.ArgumentParser(description="Both reference controllers on a run's "
                                                 "evaluation episodes.")
    parser.add_argument("run", help="a run folder or its args.json")
    parser.add_argument("--eval-episodes", type=int, help="override the run's")
    parser.add_argument("--eval-max-steps", type=int, help="override the run's")
    options = parser.parse_args(argv)
    args = load_args(options.run)
    if options.eval_episodes:
        args = dataclasses.replace(args, eval_episodes=options.eval_episodes)
    if options.eval_max_steps:
        args = dataclasses.replace(args, eval_max_steps=options.eval_max_steps)
    for name in CONTROLLERS:
        summary = summarize(evaluate_reference(name, args))
        print(name, " ".join(f"{k}={v:.3f}" for k, v in summary.items()))


if __name__ == "__main__":
    main()
