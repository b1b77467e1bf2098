import pickle
import re
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tetris
from tetris import COLS, PIECES, ROWS, SHAPES, TetrisEnv, TetrisVectorEnv, decode_action, place

I, O, T, S, Z, J, L = range(7)
VERTICAL_I_AT = {col: (9 + col - 1 if col >= 1 else 27) for col in range(COLS)}  # rotation 1 or 3


def shape(rows):
    return np.array([[c == "#" for c in r] for r in rows], np.uint8)


def board_from(rows):
    """A 20x10 board from the bottom rows given as strings ('#' block, '.' empty)."""
    board = np.zeros((ROWS, COLS), np.uint8)
    board[ROWS - len(rows):] = shape(rows)
    return board


def test_rotations_are_srs_spawn_then_clockwise():
    assert (SHAPES[I][0] == shape(["####"])).all()
    assert (SHAPES[T][0] == shape([".#.", "###"])).all()  # flat side down
    assert (SHAPES[T][1] == shape(["#.", "##", "#."])).all()  # clockwise: points right
    assert (SHAPES[T][2] == shape(["###", ".#."])).all()
    assert (SHAPES[T][3] == shape([".#", "##", ".#"])).all()
    assert (SHAPES[J][0] == shape(["#..", "###"])).all()
    assert (SHAPES[J][1] == shape(["##", "#.", "#."])).all()
    assert (SHAPES[L][0] == shape(["..#", "###"])).all()
    assert (SHAPES[L][1] == shape(["#.", "#.", "##"])).all()
    assert (SHAPES[S][0] == shape([".##", "##."])).all()
    assert (SHAPES[Z][0] == shape(["##.", ".##"])).all()
    assert (SHAPES[O][1] == shape(["##", "##"])).all()
    for p in range(7):
        for k in range(4):
            assert SHAPES[p][k].sum() == 4
            assert (np.rot90(SHAPES[p][k], -1) == SHAPES[p][(k + 1) % 4]).all()


def test_place_drops_and_never_mutates():
    board = board_from(["#.........", "##........"])
    before = board.copy()
    after, lines, over = place(board, O, 0, 0)
    assert (board == before).all()
    assert lines == 0 and not over
    assert (after[ROWS - 4:] == shape(["##........", "##........", "#.........", "##........"])).all()
    # an overhang stops the piece: a straight drop cannot slide under it
    after, _, _ = place(board_from(["..##......", "..........", ".........."]), I, 1, 2)
    assert after[:, 2].sum() == 4 + 1 and after[ROWS - 3, 2] == 1 and after[ROWS - 4, 2] == 1


@pytest.mark.parametrize("n_lines,reward", [(0, 0), (1, 1), (2, 3), (3, 6), (4, 10)])
def test_table1_rewards_with_a_vertical_i(n_lines, reward):
    env = TetrisEnv()
    env.reset(seed=0)
    env.board = board_from(["#########."] * n_lines) if n_lines else np.zeros((ROWS, COLS), np.uint8)
    env.piece = I
    _, r, terminated, truncated, info = env.step(VERTICAL_I_AT[9])
    assert (r, terminated, truncated, info["lines"], info["total_lines"]) == (reward, False, False, n_lines, n_lines)
    assert env.board.sum() == 4 - n_lines  # the I's cells that were not in a cleared row


def test_line_clear_moves_rows_down():
    board = board_from(["#.........", "########..", "########.#"])
    after, lines, over = place(board, O, 0, 8)
    assert lines == 1 and not over  # the O lands on rows 17-18 and completes row 18
    assert (after == board_from(["#.......##", "########.#"])).all()


def test_game_over_when_a_block_sticks_out_above_the_board():
    env = TetrisEnv()
    env.reset(seed=0)
    env.board = np.zeros((ROWS, COLS), np.uint8)
    env.board[2:, 0] = 1  # column 0 filled up to row 2, nothing else: no line can clear
    env.piece = I
    _, r, terminated, truncated, _ = env.step(VERTICAL_I_AT[0])
    assert (r, terminated, truncated) == (-1, True, False)
    assert place(board_column(0, 2), I, 3, 0)[2]
    assert not place(board_column(0, 4), I, 3, 0)[2]


def board_column(col, from_row):
    board = np.zeros((ROWS, COLS), np.uint8)
    board[from_row:, col] = 1
    return board


def test_game_over_when_the_next_piece_cannot_spawn():
    for next_piece in range(7):
        env = TetrisEnv()
        env.reset(seed=0)
        env.board = board_column(4, 0)  # blocks every piece's spawn cells
        env.piece = O
        env._queue.pieces[env._queue.pos] = next_piece
        _, r, terminated, _, info = env.step(0)  # O on the far left: a legal placement
        assert (r, terminated, info["lines"]) == (-1, True, 0)


def test_a_full_stack_below_the_top_is_not_game_over():
    env = TetrisEnv()
    env.reset(seed=0)
    env.board = board_column(0, 4)
    env.piece = I
    _, r, terminated, _, _ = env.step(VERTICAL_I_AT[0])  # fills rows 0-3 of column 0 exactly
    assert (r, terminated) == (0, False)


def test_action_decoding_at_both_walls():
    assert decode_action(0, T) == (0, 0)
    assert decode_action(8, T) == (0, 7)  # T is 3 wide: slots 7 and 8 both stop at the wall
    assert decode_action(7, T) == (0, 7)
    assert decode_action(8, O) == (0, 8)
    assert decode_action(8, I) == (0, 6)
    assert decode_action(9 + 0, I) == (1, 1) and decode_action(9 + 8, I) == (1, 9)
    assert decode_action(27 + 0, I) == (3, 0) and decode_action(27 + 8, I) == (3, 8)
    assert decode_action(9 + 8, T) == (1, 8)  # T vertical is 2 wide
    for p in range(7):
        for a in range(36):
            rotation, column = decode_action(a, p)
            place(np.zeros((ROWS, COLS), np.uint8), p, rotation, column)  # always legal


@pytest.mark.parametrize("piece", range(7))
def test_every_distinct_placement_is_reachable(piece):
    empty = np.zeros((ROWS, COLS), np.uint8)
    by_action = {place(empty, piece, *decode_action(a, piece))[0].tobytes() for a in range(36)}
    possible = {place(empty, piece, r, c)[0].tobytes()
                for r in range(4) for c in range(COLS - SHAPES[piece][r].shape[1] + 1)}
    assert by_action == possible
    assert len(possible) == {"I": 17, "O": 9, "S": 17, "Z": 17}.get(PIECES[piece], 34)


def test_bad_input_raises_clear_errors():
    empty = np.zeros((ROWS, COLS), np.uint8)
    with pytest.raises(ValueError, match="piece"):
        place(empty, 7, 0, 0)
    with pytest.raises(ValueError, match="rotation"):
        place(empty, T, 4, 0)
    with pytest.raises(ValueError, match="column"):
        place(empty, T, 0, 8)
    with pytest.raises(ValueError, match="column"):
        place(empty, I, 0, -1)
    with pytest.raises(ValueError, match="shape"):
        place(np.zeros((10, 20)), T, 0, 0)
    with pytest.raises(ValueError, match="action"):
        decode_action(36, T)
    with pytest.raises(ValueError, match="render_mode"):
        TetrisEnv(render_mode="human")
    with pytest.raises(ValueError, match="randomizer"):
        TetrisEnv(randomizer="nes")
    with pytest.raises(ValueError, match="num_envs"):
        TetrisVectorEnv(0)


# Floats are rejected even when integral (the rule is "an integer", not "an integral value");
# bools too: True is an int to Python, but never a meaningful piece or action.
NON_INTEGERS = [2.7, 3.5, 3.0, np.float64(3.0), np.float32(1.0), np.array(3.0), np.array([2.0]),
                True, np.bool_(False), "3", None, [3.0], [1, 2]]
INTEGERS = [3, np.int64(3), np.int32(3), np.uint8(3), np.array(3), np.array([3]), np.array([[3]], np.int16), [3]]


@pytest.mark.parametrize("bad", NON_INTEGERS, ids=repr)
def test_non_integers_raise_instead_of_truncating(bad):
    empty = np.zeros((ROWS, COLS), np.uint8)
    for call, name in [(lambda: decode_action(bad, T), "action"), (lambda: decode_action(0, bad), "piece"),
                       (lambda: place(empty, bad, 0, 0), "piece"), (lambda: place(empty, T, bad, 0), "rotation"),
                       (lambda: place(empty, T, 0, bad), "column")]:
        with pytest.raises(ValueError, match=f"{name} must be an integer"):
            call()
    env = TetrisEnv()
    env.reset(seed=0)
    board, piece = env.board.copy(), env.piece
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(bad)
    assert (env.board == board).all() and env.piece == piece  # nothing moved, no piece drawn


@pytest.mark.parametrize("good", INTEGERS, ids=repr)
def test_python_and_numpy_integers_are_accepted(good):
    # Discrete.sample() gives np.int64, stable-baselines3 may pass a 0-d or 1-element array
    empty = np.zeros((ROWS, COLS), np.uint8)
    assert decode_action(good, T) == decode_action(3, T) and decode_action(9, good) == decode_action(9, 3)
    expected = place(empty, 3, 1, 3)
    for args in [(good, 1, 3), (3, np.int64(1), good), (np.array(3), np.uint8(1), 3)]:
        after, lines, over = place(empty, *args)
        assert (after == expected[0]).all() and (lines, over) == expected[1:]
    a, b = TetrisEnv(), TetrisEnv()
    a.reset(seed=0), b.reset(seed=0)
    ra, rb = a.step(good), b.step(3)
    assert (ra[0] == rb[0]).all() and ra[1:] == rb[1:]


def test_vector_env_rejects_float_actions_and_takes_any_integer_dtype():
    envs = TetrisVectorEnv(4)
    envs.reset(seed=0)
    state = pickle.dumps(envs)
    for bad in [np.full(4, 3.0), [1.0, 2.0, 3.0, 4.0], np.array([1, 2, 3, 4.5]), np.zeros(4, bool)]:
        with pytest.raises(ValueError, match="actions must be an integer array"):
            envs.step(bad)
    assert pickle.dumps(envs) == state  # rejected before anything moved
    results = []
    for actions in [np.array([1, 9, 20, 35]), [1, 9, 20, 35], np.array([1, 9, 20, 35], np.uint8),
                    np.array([1, 9, 20, 35], np.int32)]:
        copy = pickle.loads(state)
        results.append(copy.step(actions))
    for r in results[1:]:
        for x, y in zip(r[:4], results[0][:4]):
            assert (x == y).all()


def test_step_after_game_over_warns_once_then_plays_as_before():
    env = TetrisEnv()
    env.reset(seed=0)
    env.board, env.piece = board_column(4, 0), O  # blocks every spawn: the next step loses
    assert env.step(0)[2]
    twin = pickle.loads(pickle.dumps(env))
    twin._steps_beyond_end = None  # the same state, not known to be over: no warning
    with pytest.warns(UserWarning, match="already returned terminated = True"):
        result = env.step(5)
    expected = twin.step(5)
    assert (result[0] == expected[0]).all() and result[1:] == expected[1:]  # nothing else changed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(5)  # once per game, as CartPole
        env.reset()
        env.step(5)  # reset cleared the game over


@pytest.mark.parametrize("render_mode", ["rgb_array", "ansi"])
def test_vector_env_renders_every_board_like_sync(render_mode):
    batched = gymnasium.make_vec("Tetris-v0", num_envs=4, vectorization_mode="vector_entry_point",
                                 render_mode=render_mode)
    sync = gymnasium.make_vec("Tetris-v0", num_envs=4, vectorization_mode="sync", render_mode=render_mode,
                              vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP})
    assert isinstance(batched, TetrisVectorEnv) and batched.render_mode == sync.render_mode == render_mode
    batched.reset(seed=7), sync.reset(seed=7)
    rng, games = np.random.default_rng(0), 0
    for _ in range(60):
        actions = rng.integers(0, 36, 4)
        games += batched.step(actions)[2].sum()
        sync.step(actions)
    assert games > 0  # some boards were reset along the way
    frames, expected = batched.render(), sync.render()
    assert isinstance(frames, tuple) and len(frames) == 4
    for frame, other in zip(frames, expected):
        assert (np.asarray(frame) == np.asarray(other)).all()
    assert len({str(f) for f in frames}) > 1  # four different boards, not one frame four times
    assert TetrisVectorEnv(2).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        TetrisVectorEnv(2, render_mode="human")


def test_env_files_share_one_convention():
    """Both env classes document themselves in Gymnasium's classic-control sections, in order,
    with Markdown single backticks; both files import and register alike."""
    import arm_env

    sections = ["## Description", "## Action Space", "## Observation Space", "## Rewards",
                "## Starting State", "## Episode End", "## Arguments"]
    for cls in (TetrisEnv, arm_env.ArmEnv):
        found = re.findall(r"^\s*(## [A-Z][A-Za-z ]+)$", cls.__doc__, re.M)
        assert found[:len(sections)] == sections, cls
    root = Path(__file__).resolve().parents[1]
    for name in ("tetris.py", "arm_env.py"):
        source = (root / name).read_text()
        assert "``" not in source, name
        assert "import gymnasium as gym\n" in source and "from gymnasium import spaces\n" in source
        assert re.search(r"^def _register\(\):\n(.*\n)*?.*if .* not in gym\.registry:\n\s+gym\.register\(id=",
                         source, re.M), name
        assert re.search(r"^_register\(\)$", source, re.M), name
    assert not hasattr(TetrisVectorEnv, "boards")  # removed: nothing used it


def pieces_after(seed, n=200, randomizer="uniform"):
    env = TetrisEnv(randomizer=randomizer)
    env.reset(seed=seed)
    seq = [env.piece]
    for _ in range(n):
        env.board[:] = 0  # keep the game going: only the draws matter here
        env.step(0)
        seq.append(env.piece)
    return seq


def test_seeding_gives_the_same_pieces():
    assert pieces_after(3) == pieces_after(3)
    assert pieces_after(3) != pieces_after(4)
    counts = np.bincount(pieces_after(0, 7000), minlength=7)
    assert counts.min() > 850 and counts.max() < 1150  # uniform: 1000 each, sd ~ 30


def test_bag_randomizer_deals_each_piece_once_per_seven():
    seq = pieces_after(0, 699, randomizer="bag")
    assert all(sorted(seq[i:i + 7]) == list(range(7)) for i in range(0, 700, 7))


def test_observation_channels_and_render():
    env = TetrisEnv(render_mode="ansi")
    obs, info = env.reset(seed=1)
    assert obs.shape == (2, ROWS, COLS) and obs.dtype == np.uint8
    assert obs[0].sum() == 0 and obs[1].sum() == 4 and obs[1, 2:].sum() == 0
    assert info == {"lines": 0, "total_lines": 0}
    text = env.render()
    assert text.count("o") == 4 and len(text.splitlines()) == ROWS + 1
    image = TetrisEnv(render_mode="rgb_array")
    image.reset(seed=1)
    assert image.render().shape == (ROWS * 16, COLS * 16, 3)


@pytest.mark.parametrize("render_mode", ["ansi", "rgb_array"])
def test_check_env(render_mode):
    check_env(gymnasium.make("Tetris-v0", render_mode=render_mode).unwrapped, skip_render_check=False)


def test_make_vec_returns_the_batched_env():
    envs = gymnasium.make_vec("Tetris-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(envs, TetrisVectorEnv) and envs.num_envs == 4
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 2, ROWS, COLS) and envs.observation_space.contains(obs)


def greedy_actions(obs, rng, eps=0.1):
    """A cheap line-clearing policy (drop where the piece rests lowest), read from observations
    only, so games last long and clear single to four lines; eps of the actions are random."""
    board = obs[:, 0].astype(bool)
    piece = (obs[:, 1].reshape(len(obs), 1, -1) == tetris.SPAWN_IMAGES.reshape(1, 7, -1)).all(2).argmax(1)
    top = np.where(board.any(1), board.argmax(1), ROWS)
    rest = np.min(top[:, None, :] - 1 - tetris.LOWEST[piece], axis=2) + tetris.CELL_ROWS[piece].max(2)
    actions = (rest + 0.01 * rng.random(rest.shape)).argmax(1)
    explore = rng.random(len(obs)) < eps
    actions[explore] = rng.integers(0, 36, explore.sum())
    return actions


@pytest.mark.parametrize("max_episode_steps", [None, 37])
def test_vector_env_equals_independent_envs(max_episode_steps):
    n, steps = 16, 1000
    single = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make("Tetris-v0", max_episode_steps=max_episode_steps)] * n,
        autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)
    batched = TetrisVectorEnv(n, max_episode_steps=max_episode_steps)
    obs1, _ = single.reset(seed=11)
    obs2, _ = batched.reset(seed=11)
    assert (obs1 == obs2).all()
    rng = np.random.default_rng(0)
    seen_lines, games, truncations = np.zeros(5, int), 0, 0
    for t in range(steps):
        actions = greedy_actions(obs2, rng)
        obs1, r1, term1, trunc1, info1 = single.step(actions)
        obs2, r2, term2, trunc2, info2 = batched.step(actions)
        assert (obs1 == obs2).all() and (r1 == r2).all(), t
        assert (term1 == term2).all() and (trunc1 == trunc2).all(), t
        for key in ("lines", "total_lines"):
            assert (info1[key] == info2[key]).all(), (t, key)
        assert ("final_obs" in info1) == ("final_obs" in info2), t
        if "final_obs" in info1:
            ended = info1["_final_obs"]
            assert (ended == info2["_final_obs"]).all() and (ended == (term1 | trunc1)).all()
            for i in np.flatnonzero(ended):
                assert (info1["final_obs"][i] == info2["final_obs"][i]).all()
            for key in ("lines", "total_lines"):
                assert (info1["final_info"][key] == info2["final_info"][key]).all(), (t, key)
        seen_lines += np.bincount(info2["lines"], minlength=5)
        games += term2.sum()
        truncations += trunc2.sum()
    assert games + truncations > 100 and (seen_lines[1:4] > 0).all()
    assert (truncations > 0) == (max_episode_steps is not None)


def test_vector_reset_seeds_board_i_with_seed_plus_i():
    batched = TetrisVectorEnv(5)
    obs, _ = batched.reset(seed=100)
    for i in range(5):
        single_obs, _ = TetrisEnv().reset(seed=100 + i)
        assert (single_obs == obs[i]).all()
