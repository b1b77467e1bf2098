"""Tetris for the on-policy experiments of Kim et al. (2022), section 5.1, in plain NumPy.

One step is one whole placement (a "compound action": rotate, shift, hard drop), the observation is
the two 20x10 images of Figure 6, and the reward is Table 1. Three layers, each usable alone:

- `place(board, piece, rotation, column)`: the game's rule, a pure function on one board;
- `TetrisEnv`: a `gymnasium.Env` built on `place`, the reference a reader can follow;
- `TetrisVectorEnv`: N boards advanced by one NumPy call per step, no Python loop over boards,
  tested to behave exactly like N `TetrisEnv`s (it is what `ppo_adg.py` trains on).

    import gymnasium as gym, tetris
    env = gym.make("Tetris-v0")
    envs = gym.make_vec("Tetris-v0", num_envs=256, vectorization_mode="vector_entry_point")
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

ROWS, COLS = 20, 10
HIDDEN = 4  # rows above the visible board, where a placement may stick out before the game ends
PIECES = "IOTSZJL"
N_SLOTS, N_ROTATIONS = 9, 4
N_ACTIONS = N_SLOTS * N_ROTATIONS  # 36 compound actions, as in the paper (after [30])
LINE_REWARD = np.array([0, 1, 3, 6, 10])  # Table 1, for 0-4 lines; a lost game gives -1
GAME_OVER_REWARD = -1
CHUNK = 1024  # pieces drawn from the generator at a time (the vector env refills boards rarely)

# Rotation 0 is the SRS spawn orientation trimmed to its bounding box (I flat, T/J/L flat side
# down, S/Z horizontal); rotation k turns it clockwise k times.
_SPAWN_SHAPES = {
    "I": ["####"],
    "O": ["##", "##"],
    "T": [".#.", "###"],
    "S": [".##", "##."],
    "Z": ["##.", ".##"],
    "J": ["#..", "###"],
    "L": ["..#", "###"],
}
SHAPES = [
    [np.rot90(np.array([[c == "#" for c in row] for row in _SPAWN_SHAPES[p]], np.uint8), -k)
     for k in range(N_ROTATIONS)]
    for p in PIECES
]
SPAWN_COLUMN = [3, 4, 3, 3, 3, 3, 3]  # SRS: I and O centred, the 3-wide pieces left of centre


def _spawn_image(piece):
    image = np.zeros((ROWS, COLS), np.uint8)
    shape = SHAPES[piece][0]
    image[: shape.shape[0], SPAWN_COLUMN[piece]: SPAWN_COLUMN[piece] + shape.shape[1]] = shape
    return image


SPAWN_IMAGES = np.stack([_spawn_image(p) for p in range(len(PIECES))])  # (7, 20, 10)


def _as_int(value, name):
    """`value` as a Python int, or ValueError: truncating 2.7 to 2 would hide a caller's bug.

    Accepted: Python and NumPy integers, and integer arrays holding one value (Gymnasium's
    `Discrete.sample()` gives np.int64, stable-baselines3 may pass a 0-d or 1-element array).
    Rejected: floats, even integral ones like 3.0 (the rule is the dtype, not the value), and
    bools (True is an int to Python, but never a meaningful index here).
    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    array = np.asarray(value)
    if array.dtype.kind in "iu" and array.size == 1:
        return int(array.reshape(()))
    raise ValueError(f"{name} must be an integer, got {value!r}")


def decode_action(action, piece):
    """Compound action -> (rotation, column) of the bounding box's leftmost column.

    `action = 9 * rotation + slot`, slot 0-8 from left to right. The column is `slot`, clamped to
    the right wall for pieces wider than two cells (a real piece stops there). Nine slots cannot
    reach the ten columns of a vertical I, so, as the SRS offsets do, its two vertical rotations
    cover different ranges: rotation 1 sits one column right of its slot (columns 1-9),
    rotation 3 on it (columns 0-8). Every action is legal and every placement is reachable.
    `action` and `piece` must be integers (see `_as_int`: no floats, no bools).
    """
    action, piece = _as_int(action, "action"), _as_int(piece, "piece")
    if not 0 <= action < N_ACTIONS:
        raise ValueError(f"action must be in 0..{N_ACTIONS - 1}, got {action}")
    _check_piece(piece)
    rotation, slot = divmod(action, N_SLOTS)
    width = SHAPES[piece][rotation].shape[1]
    offset = 1 if (PIECES[piece] == "I" and rotation == 1) else 0
    return rotation, min(slot + offset, COLS - width)


def _check_piece(piece):
    if not 0 <= piece < len(PIECES):
        raise ValueError(f"piece must be an index 0..{len(PIECES) - 1} into PIECES={PIECES!r}, "
                         f"got {piece}")


def place(board, piece, rotation, column):
    """Hard-drop `piece` (index into PIECES) at `rotation`, its box's left edge at `column`.

    Returns `(board_after, lines_cleared, game_over)` and never mutates `board`. The piece falls
    straight down from above the board until a cell would overlap a block or the floor; full rows
    are cleared and the rows above move down. `game_over` is True when a block is left above the
    20 visible rows after the clear (the stack has reached the top). `piece`, `rotation` and
    `column` must be integers (see `_as_int`: no floats, no bools).
    """
    board = np.asarray(board)
    if board.shape != (ROWS, COLS):
        raise ValueError(f"board must have shape ({ROWS}, {COLS}), got {board.shape}")
    piece = _as_int(piece, "piece")
    rotation, column = _as_int(rotation, "rotation"), _as_int(column, "column")
    _check_piece(piece)
    if not 0 <= rotation < N_ROTATIONS:
        raise ValueError(f"rotation must be in 0..{N_ROTATIONS - 1}, got {rotation}")
    shape = SHAPES[piece][rotation]
    height, width = shape.shape
    if not 0 <= column <= COLS - width:
        raise ValueError(f"column {column} puts {PIECES[piece]} (rotation {rotation}, "
                         f"width {width}) outside the board: use 0..{COLS - width}")
    filled = board != 0
    top = np.where(filled.any(0), filled.argmax(0), ROWS)  # first block in each column
    cells_r, cells_c = np.nonzero(shape)
    row = int(np.min(top[column + cells_c] - 1 - cells_r))  # box's top row at rest; < 0: sticks out
    grid = np.zeros((HIDDEN + ROWS, COLS), np.uint8)
    grid[HIDDEN:] = filled
    grid[HIDDEN + row + cells_r, column + cells_c] = 1
    full = grid.all(1)
    lines = int(full.sum())
    if lines:
        grid = np.concatenate([np.zeros((lines, COLS), np.uint8), grid[~full]])
    return grid[HIDDEN:].copy(), lines, bool(grid[:HIDDEN].any())


class _PieceQueue:
    """Pieces drawn CHUNK at a time from one generator: uniform (default) or 7-bag."""

    def __init__(self, rng, randomizer):
        self.rng, self.randomizer, self.pieces, self.pos = rng, randomizer, None, CHUNK

    def refill(self):
        if self.randomizer == "bag":
            bags = -(-CHUNK // len(PIECES))
            self.pieces = np.concatenate([self.rng.permutation(len(PIECES))
                                          for _ in range(bags)])[:CHUNK]
        else:
            self.pieces = self.rng.integers(0, len(PIECES), size=CHUNK)
        self.pos = 0

    def next(self):
        if self.pos == CHUNK:
            self.refill()
        self.pos += 1
        return int(self.pieces[self.pos - 1])


def _check_randomizer(randomizer):
    if randomizer not in ("uniform", "bag"):
        raise ValueError(f"randomizer must be 'uniform' or 'bag', got {randomizer!r}")


class TetrisEnv(gym.Env):
    """Tetris with compound actions: one step places one piece.

    ## Description
    The 10-wide, 20-high Tetris of Kim et al. (2022), section 5.1. The agent sees the stack and
    the piece to place, and chooses where it goes: rotation and column in one action, then a
    hard drop. Tetris is a continuing task that ends only when the stack reaches the top.

    ## Action Space
    `Discrete(36)`: `action = 9 * rotation + slot`, see `decode_action` (rotation 0-3 clockwise
    from the SRS spawn orientation, slot 0-8 the left column of the piece, clamped at the wall;
    the vertical I reaches all ten columns). Every action is legal in every state. An action
    must be an integer (Python or NumPy, or an integer array holding one value): a float, even
    3.0, or a bool raises `ValueError` instead of being truncated.

    ## Observation Space
    `Box(0, 1, (2, 20, 10), uint8)`, row 0 at the top (Figure 6): channel 0 the stacked blocks
    without the falling piece, channel 1 the falling piece alone at its spawn position.

    ## Rewards
    Table 1: 0, 1, 3, 6, 10 for clearing 0, 1, 2, 3, 4 lines; -1 when the game is lost.

    ## Starting State
    An empty board and a random piece.

    ## Episode End
    `terminated=True` (with reward -1) when the next piece cannot spawn or a placement leaves a
    block above the 20 visible rows. The env never truncates: a time limit belongs to a wrapper
    (`gym.make("Tetris-v0", max_episode_steps=...)`). Calling `step()` after the game is over
    without `reset()` warns once, as gymnasium's CartPole does, and then plays on as usual.

    ## Arguments
    `TetrisEnv(render_mode=None, randomizer="uniform")`

    * `render_mode=None`: or "ansi" (text board) or "rgb_array".
    * `randomizer="uniform"`: every piece independent and equally likely, or "bag" (the 7-bag of
      modern Tetris).

    ## Info
    `lines`: lines cleared by this step; `total_lines`: lines cleared so far this game.

    ## State
    `board` (20x10 uint8, 1 = block) and `piece` (index into PIECES) can be read and set.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}
    # None while the game runs, then the steps taken after it ended (CartPole's counter). A class
    # attribute, so envs pickled before it existed (ppo_adg.py checkpoints) still step.
    _steps_beyond_end = None

    def __init__(self, render_mode=None, randomizer="uniform"):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        _check_randomizer(randomizer)
        self.render_mode, self.randomizer = render_mode, randomizer
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.Box(0, 1, (2, ROWS, COLS), np.uint8)
        self.board = np.zeros((ROWS, COLS), np.uint8)
        self.piece, self.total_lines, self._queue = 0, 0, None

    def _obs(self):
        return np.stack([self.board, SPAWN_IMAGES[self.piece]])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self._queue is None or seed is not None:
            self._queue = _PieceQueue(self.np_random, self.randomizer)
        self.board = np.zeros((ROWS, COLS), np.uint8)
        self.piece, self.total_lines = self._queue.next(), 0
        self._steps_beyond_end = None
        return self._obs(), {"lines": 0, "total_lines": 0}

    def step(self, action):
        rotation, column = decode_action(action, self.piece)
        if self._steps_beyond_end is not None:
            if self._steps_beyond_end == 0:
                gym.logger.warn(
                    "You are calling 'step()' even though this environment has already returned "
                    "terminated = True. You should always call 'reset()' once you receive "
                    "'terminated = True' -- any further steps are undefined behavior.")
            self._steps_beyond_end += 1
        self.board, lines, topped_out = place(self.board, self.piece, rotation, column)
        self.total_lines += lines
        self.piece = self._queue.next()
        cannot_spawn = bool((self.board & SPAWN_IMAGES[self.piece]).any())
        terminated = topped_out or cannot_spawn
        reward = GAME_OVER_REWARD if terminated else int(LINE_REWARD[lines])
        if terminated and self._steps_beyond_end is None:
            self._steps_beyond_end = 0
        return self._obs(), reward, terminated, False, {"lines": lines,
                                                        "total_lines": self.total_lines}

    def render(self):
        if self.render_mode == "ansi":
            return render_ansi(self.board, self.piece)
        if self.render_mode == "rgb_array":
            return render_rgb(self.board, self.piece)
        return None


def render_ansi(board, piece):
    """Text board: '#' blocks, 'o' the falling piece at its spawn position, '.' empty."""
    chars = np.where(board != 0, "#", np.where(SPAWN_IMAGES[piece] != 0, "o", "."))
    return "\n".join("|" + "".join(row) + "|" for row in chars) + "\n+" + "-" * COLS + "+\n"


def render_rgb(board, piece, cell=16):
    """RGB image (20*cell, 10*cell, 3): grey blocks, the falling piece in orange, a dark grid."""
    colors = np.array([[24, 24, 32], [170, 170, 180], [255, 140, 0]], np.uint8)
    index = np.where(board != 0, 1, np.where(SPAWN_IMAGES[piece] != 0, 2, 0))
    image = colors[index].repeat(cell, 0).repeat(cell, 1)
    image[::cell, :] = image[:, ::cell] = 0
    return image


# ---- the batched stepper ----------------------------------------------------------------------
# For every (piece, action): the piece's lowest and highest occupied row in each board column, so a
# drop is a few (N, 10) array operations: rest row = min over columns of (top - 1 - lowest cell).
_FAR = 99
CELL_ROWS = np.zeros((len(PIECES), N_ACTIONS, 4), np.int64)  # row offsets of the four cells
CELL_COLS = np.zeros((len(PIECES), N_ACTIONS, 4), np.int64)  # absolute columns of the four cells
LOWEST = np.full((len(PIECES), N_ACTIONS, COLS), -_FAR, np.int64)
HIGHEST = np.full((len(PIECES), N_ACTIONS, COLS), _FAR, np.int64)
for _p in range(len(PIECES)):
    for _a in range(N_ACTIONS):
        _rot, _col = decode_action(_a, _p)
        _r, _c = np.nonzero(SHAPES[_p][_rot])
        CELL_ROWS[_p, _a], CELL_COLS[_p, _a] = _r, _col + _c
        np.maximum.at(LOWEST[_p, _a], _col + _c, _r)
        np.minimum.at(HIGHEST[_p, _a], _col + _c, _r)
# every spawn cell lies in rows 0-1, columns 3-6
SPAWN_WINDOW = SPAWN_IMAGES[:, :2, 3:7].astype(bool)


class TetrisVectorEnv(gym.vector.VectorEnv):
    """N independent Tetris boards stepped together with NumPy; autoreset in the same step.

    Behaves exactly like `gym.vector.SyncVectorEnv` over N `TetrisEnv`s with
    `autoreset_mode=SAME_STEP`: `reset(seed=s)` seeds board i as `TetrisEnv().reset(seed=s + i)`;
    a board whose game ends returns the next game's first observation, and the last one of the
    finished game is in `info["final_obs"]` (its info in `info["final_info"]`). `step` takes an
    integer array of N actions; a float array (even of integral values) raises `ValueError`.

    Arguments: `num_envs`; `max_episode_steps` (None: never truncate; set by `make_vec` when the
    id is registered or made with one); `randomizer` ("uniform" or "bag"); `render_mode` (None,
    "ansi" or "rgb_array": `render()` returns a tuple of every board's frame, as `SyncVectorEnv`
    does with its envs' frames).
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP,
                "render_modes": ["ansi", "rgb_array"]}

    def __init__(self, num_envs=1, max_episode_steps=None, randomizer="uniform", render_mode=None):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if max_episode_steps is not None and int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1 or None, got {max_episode_steps}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        _check_randomizer(randomizer)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.randomizer = randomizer
        self.render_mode = render_mode
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.single_observation_space = spaces.Box(0, 1, (2, ROWS, COLS), np.uint8)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        # hidden rows on top, then the visible board, then a full floor row that stops every drop
        self.grid = np.zeros((n, HIDDEN + ROWS + 1, COLS), np.uint8)
        self.grid[:, -1] = 1
        self.top = np.full((n, COLS), ROWS, np.int64)  # first block per column, in visible rows
        self.piece = np.zeros(n, np.int64)
        self.total_lines = np.zeros(n, np.int64)
        self.steps = np.zeros(n, np.int64)
        self._queues = [None] * n
        self._queued = np.zeros((n, CHUNK), np.int64)  # a copy of every board's queue, for gathers
        self._pos = np.full(n, CHUNK, np.int64)

    def _draw(self, idx):
        """Next piece for boards `idx`: one gather; the Python loop runs once per CHUNK steps."""
        for i in idx[self._pos[idx] == CHUNK]:
            self._queues[i].refill()
            self._queued[i], self._pos[i] = self._queues[i].pieces, 0
        self._pos[idx] += 1
        return self._queued[idx, self._pos[idx] - 1]

    def _reset_boards(self, idx):
        self.grid[idx, :-1] = 0
        self.top[idx] = ROWS
        self.total_lines[idx] = self.steps[idx] = 0
        self.piece[idx] = self._draw(idx)

    def _write_obs(self, obs, idx=slice(None)):
        obs[idx, 0] = self.grid[idx, HIDDEN:HIDDEN + ROWS]
        obs[idx, 1] = SPAWN_IMAGES[self.piece[idx]]
        return obs

    def reset(self, *, seed=None, options=None):
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None or self._queues[i] is None:
                self._queues[i] = _PieceQueue(seeding.np_random(s)[0], self.randomizer)
                self._pos[i] = CHUNK
        everyone = np.arange(self.num_envs)
        self._reset_boards(everyone)
        zeros = np.zeros(self.num_envs, np.int64)
        mask = np.ones(self.num_envs, bool)
        obs = self._write_obs(np.empty((self.num_envs, 2, ROWS, COLS), np.uint8))
        return obs, {"lines": zeros, "_lines": mask, "total_lines": zeros.copy(),
                     "_total_lines": mask}

    def step(self, actions):
        n, everyone = self.num_envs, np.arange(self.num_envs)
        actions = np.asarray(actions)
        if actions.dtype.kind not in "iu":  # as _as_int: truncating floats would hide a bug
            raise ValueError("actions must be an integer array, "
                             f"got dtype {actions.dtype}: {actions}")
        actions = actions.astype(np.int64, copy=False).reshape(n)
        if actions.min() < 0 or actions.max() >= N_ACTIONS:
            raise ValueError(f"actions must be in 0..{N_ACTIONS - 1}, got {actions}")
        p = self.piece
        # box's top row at rest; < 0: sticks out
        row = np.min(self.top - 1 - LOWEST[p, actions], axis=1)
        cells_r = HIDDEN + row[:, None] + CELL_ROWS[p, actions]
        cells_c = CELL_COLS[p, actions]
        self.grid[everyone[:, None], cells_r, cells_c] = 1
        self.top = np.minimum(self.top, row[:, None] + HIGHEST[p, actions])
        # only a row the piece touched can have become full
        touched_full = self.grid[everyone[:, None], cells_r].all(axis=2).any(axis=1)
        lines = np.zeros(n, np.int64)
        topped_out = row < 0
        if touched_full.any():
            cleared = np.flatnonzero(touched_full)
            g = self.grid[cleared, :-1]
            full = g.all(axis=2)
            lines[cleared] = full.sum(axis=1)
            order = np.argsort(~full, axis=1, kind="stable")  # full rows first, the rest in order
            g = np.take_along_axis(g, order[:, :, None], axis=1)
            g[np.arange(HIDDEN + ROWS)[None, :] < lines[cleared, None]] = 0
            self.grid[cleared, :-1] = g
            filled = self.grid[cleared, HIDDEN:].astype(bool)
            self.top[cleared] = filled.argmax(axis=1)
            topped_out[cleared] = g[:, :HIDDEN].any(axis=(1, 2))
        self.total_lines += lines
        self.steps += 1
        self.piece = self._draw(everyone)
        window = self.grid[:, HIDDEN:HIDDEN + 2, 3:7].astype(bool)
        cannot_spawn = (window & SPAWN_WINDOW[self.piece]).any(axis=(1, 2))
        terminated = topped_out | cannot_spawn
        truncated = np.zeros(n, bool)
        if self.max_episode_steps is not None:
            # as TimeLimit: may coincide with terminated
            truncated = self.steps >= self.max_episode_steps
        rewards = np.where(terminated, GAME_OVER_REWARD, LINE_REWARD[lines]).astype(np.float64)
        obs = self._write_obs(np.empty((n, 2, ROWS, COLS), np.uint8))
        mask = np.ones(n, bool)
        infos = {"lines": lines, "_lines": mask, "total_lines": self.total_lines.copy(),
                 "_total_lines": mask}
        done = terminated | truncated
        if done.any():
            ended = np.flatnonzero(done)
            final_obs = np.full(n, None, dtype=object)
            final_obs[ended] = list(obs[ended])  # copies: obs[ended] is a new array
            infos["final_info"] = {"lines": np.where(done, lines, 0), "_lines": done,
                                   "total_lines": np.where(done, self.total_lines, 0),
                                   "_total_lines": done}
            infos["final_obs"], infos["_final_obs"], infos["_final_info"] = final_obs, done, done
            self._reset_boards(ended)
            self._write_obs(obs, ended)
            infos["lines"][ended] = 0
            infos["total_lines"][ended] = 0
        return obs, rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode is None:
            return None
        draw = render_ansi if self.render_mode == "ansi" else render_rgb
        return tuple(draw(board, piece)
                     for board, piece in zip(self.grid[:, HIDDEN:HIDDEN + ROWS], self.piece))


def _register():
    """Register the id once: re-importing (or importlib.reload) must not raise."""
    if "Tetris-v0" not in gym.registry:
        gym.register(id="Tetris-v0", entry_point="tetris:TetrisEnv",
                     vector_entry_point="tetris:TetrisVectorEnv")


_register()


if __name__ == "__main__":  # a short random-play demo
    import argparse

    parser = argparse.ArgumentParser(
        description="Play Tetris-v0 with random placements and print the boards.")
    parser.add_argument("--games", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--show", action="store_true",
                        help="print every board, not only the last of each game")
    args = parser.parse_args()
    env = TetrisEnv(render_mode="ansi")
    env.action_space.seed(args.seed)
    for game in range(args.games):
        env.reset(seed=args.seed + game)
        done, steps, info = False, 0, {}
        while not done:
            board = env.render()
            _, _, done, _, info = env.step(env.action_space.sample())
            steps += 1
            if args.show:
                print(board)
        print(board)
        print(f"game {game}: {steps} placements, {info['total_lines']} lines")
