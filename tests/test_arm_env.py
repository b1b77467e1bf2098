"""Tests of arm_env.ArmEnv: API, transition noise, rewards, collisions, modes, determinism."""

import collections
import math
import pathlib
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeLimit

import arm_env
from arm_env import ArmEnv

# A single circle on the +x axis, 1.2..1.8 from the base: q = (0, 0) stretches the arm through it.
ONE_BLOCK = [("circle", 1.5, 0.0, 0.3)]


@pytest.mark.parametrize("env_id", ["PlanarArm-v0", "PlanarArmContinuing-v0"])
def test_check_env_both_modes(env_id):
    # through gymnasium.make so the checker also sees the spec (and tries the render modes)
    check_env(gym.make(env_id, render_mode="rgb_array").unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id,mode", [("PlanarArm-v0", "episodic"),
                                         ("PlanarArmContinuing-v0", "continuing")])
def test_registered_ids_and_reimport(env_id, mode):
    env = gym.make(env_id)
    assert env.unwrapped.mode == mode
    # gymnasium's TimeLimit truncates at the default; the env's own limit is off
    assert env.spec.max_episode_steps == arm_env.DEFAULT_MAX_STEPS[mode]
    assert isinstance(env, TimeLimit) and env.unwrapped.max_episode_steps == 0
    obs, _ = env.reset(seed=3)
    direct, _ = ArmEnv(mode=mode).reset(seed=3)
    np.testing.assert_array_equal(obs, direct)


def test_spaces_and_observation_layout():
    env = ArmEnv(n_links=3, observation="joints")
    assert env.action_space == gym.spaces.Box(-1, 1, (3,), np.float32)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9,) and obs.dtype == np.float32 and env.observation_space.contains(obs)
    q, g = env.q, env.q_goal
    np.testing.assert_allclose(obs, np.concatenate([np.cos(q), np.sin(q), (g - q) / np.pi]),
                               atol=1e-6)


def test_reset_start_and_goal_collision_free_and_apart():
    env = ArmEnv(beta=0.15, max_goal_distance=1.0)  # near goals on the earlier scale
    for seed in range(50):
        env.reset(seed=seed)
        assert not env.collides(env.q) and not env.collides(env.q_goal)
        assert 4 * env.beta <= np.linalg.norm(env.q_goal - env.q) <= env.max_goal_distance == 1.0
        assert np.all(np.abs(env.q) <= np.pi) and np.all(np.abs(env.q_goal) <= np.pi)


def test_transition_noise_statistics():
    beta, std, n = 0.15, 0.03, 4000
    env = ArmEnv(beta=beta, noise_std=std, obstacles=(), max_episode_steps=10 ** 6)
    env.reset(seed=1)
    far_goal = np.array([3.0, 3.0])
    rng = np.random.default_rng(0)
    eps = np.empty((n, 2))
    for i in range(n):
        env.q, env.q_goal = [0.0, 0.0], far_goal  # mid-range: the joint limits never clip
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        env.step(a)
        eps[i] = env.q - beta * a.astype(np.float64)
    # mean within ~4 standard errors, std within ~4 % (its standard error is ~1.1 % here)
    assert np.all(np.abs(eps.mean(axis=0)) < 4 * std / math.sqrt(n))
    np.testing.assert_allclose(eps.std(axis=0), std, rtol=0.04)
    assert abs(np.corrcoef(eps.T)[0, 1]) < 0.1  # independent joints


def test_zero_noise_is_exact_and_actions_are_clipped():
    env = ArmEnv(noise_std=0.0, beta=0.1, obstacles=())
    env.reset(seed=0)
    env.q, env.q_goal = [0.5, -0.5], [3.0, 3.0]
    env.step(np.array([1.0, -0.5], dtype=np.float32))
    np.testing.assert_allclose(env.q, [0.6, -0.55])
    env.step(np.array([5.0, -5.0], dtype=np.float32))  # out of the Box: clipped to +-1
    np.testing.assert_allclose(env.q, [0.7, -0.65])
    env.q = [np.pi - 0.01, -np.pi + 0.01]
    env.step(np.array([1.0, -1.0], dtype=np.float32))  # joint limits clip, no wrap-around
    np.testing.assert_allclose(env.q, [np.pi, -np.pi])


def test_goal_reward_in_1_2_3_and_all_occur():
    env = ArmEnv(noise_std=0.0, obstacles=())
    env.reset(seed=0)
    rewards = collections.Counter()
    for _ in range(300):
        env.reset()
        env.q, env.q_goal = [0.0, 0.0], [0.1, 0.0]  # within beta after a zero action
        _, r, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        assert info["goal_reached"] and terminated and not truncated and not info["collision"]
        assert r == info["goal_reward"] and info["paths"] == 1
        rewards[r] += 1
    assert set(rewards) == {1.0, 2.0, 3.0}
    assert min(rewards.values()) > 60  # roughly uniform: 100 expected each


def test_goal_tolerance_is_euclidean_beta():
    env = ArmEnv(noise_std=0.0, beta=0.15, obstacles=())
    env.reset(seed=0)
    env.q, env.q_goal = [0.0, 0.0], [0.1, 0.1]  # max-norm 0.1 but Euclidean 0.141 <= 0.15
    assert env.step(np.zeros(2, dtype=np.float32))[4]["goal_reached"]
    env.reset(seed=0)
    env.q, env.q_goal = [0.0, 0.0], [0.12, 0.12]  # max-norm 0.12 but Euclidean 0.17 > 0.15
    assert not env.step(np.zeros(2, dtype=np.float32))[4]["goal_reached"]


def test_collides_asks_pymunk_and_keeps_state():
    env = ArmEnv(obstacles=ONE_BLOCK)
    env.reset(seed=0)
    q_before, obs_before = env.q, env._get_obs()
    assert env.collides([0.0, 0.0])  # stretched along +x: through the circle
    assert not env.collides([np.pi / 2, 0.0])  # pointing up: clear
    assert not env.collides([0.0, np.pi / 2])  # elbow at (1, 0), forearm up: clear by 0.16
    assert env.collides([0.0, 0.3])  # forearm tilted 0.3 rad still grazes the circle
    np.testing.assert_array_equal(env.q, q_before)
    np.testing.assert_array_equal(env._get_obs(), obs_before)
    # the pymunk link bodies were put back at the env's pose
    assert env.collides(q_before) == bool(env.space.shape_query(env._links[-1])
                                          or env.space.shape_query(env._links[0]))


def test_hand_placed_collision_terminates_with_penalty():
    for mode in ("episodic", "continuing"):
        env = ArmEnv(mode=mode, obstacles=ONE_BLOCK, noise_std=0.0, collision_penalty=2.5)
        env.reset(seed=0)
        env.q, env.q_goal = [0.0, 0.6], [2.0, 2.0]  # clear of the circle; one step away
        _, r, terminated, truncated, info = env.step(np.array([0.0, -1.0], dtype=np.float32))
        assert env.collides(env.q)
        assert info["collision"] and not info["goal_reached"]
        assert r == -2.5 and terminated and not truncated


def test_default_collision_penalty_is_minus_one():
    env = ArmEnv(obstacles=ONE_BLOCK, noise_std=0.0)
    env.reset(seed=0)
    env.q, env.q_goal = [0.0, 0.1], [2.0, 2.0]
    assert env.step(np.zeros(2, dtype=np.float32))[1] == -1.0


def test_continuing_mode_new_goal_and_keeps_going():
    env = ArmEnv(mode="continuing", noise_std=0.0)
    env.reset(seed=4)
    paths = 0
    for _ in range(400):
        old_goal = env.q_goal
        start = env.q
        # go toward the goal along a collision-free direction found by trying a few headings
        direction = np.clip((old_goal - start) / env.beta, -1, 1)
        env.q = old_goal - 0.5 * env.beta * direction / max(np.linalg.norm(direction), 1e-9)
        if env.collides(env.q):
            env.q = old_goal  # the goal itself is always collision-free
        _, r, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        assert info["goal_reached"] and not terminated and not truncated
        assert r in (1.0, 2.0, 3.0)
        paths += 1
        assert info["paths"] == paths
        new_goal = env.q_goal
        assert not np.allclose(new_goal, old_goal)
        assert not env.collides(new_goal)
        assert 4 * env.beta <= np.linalg.norm(new_goal - env.q) <= env.max_goal_distance
    assert paths == 400


def test_episodic_terminates_on_goal():
    env = ArmEnv(mode="episodic", noise_std=0.0, obstacles=())
    env.reset(seed=2)
    for _ in range(200):
        action = np.clip((env.q_goal - env.q) / env.beta, -1, 1).astype(np.float32)
        _, r, terminated, truncated, info = env.step(action)
        if terminated:
            break
    assert terminated and not truncated and info["goal_reached"] and info["paths"] == 1
    assert r in (1.0, 2.0, 3.0)


@pytest.mark.parametrize("mode", ["episodic", "continuing"])
def test_truncation_sets_truncated_not_terminated(mode):
    env = ArmEnv(mode=mode, obstacles=(), max_episode_steps=7)
    env.reset(seed=0)
    env.q_goal = [3.0, 3.0]
    for t in range(1, 8):
        env.q = [-3.0, -3.0]  # far from the goal, no obstacles: nothing can end the episode
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert not terminated
        assert truncated == (t == 7)


def test_default_time_limits():
    assert ArmEnv().max_episode_steps == 100
    assert ArmEnv(mode="continuing").max_episode_steps == 5000


def steps_until_truncated(env, limit=20_000):
    """Step with the arm held far from the goal, in a world without obstacles, so nothing but a
    time limit can end the episode; return the step that truncated (None: none within `limit`)."""
    env.reset(seed=0)
    arm = env.unwrapped
    for t in range(1, limit + 1):
        arm.q, arm.q_goal = [-3.0, -3.0], [3.0, 3.0]
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert not terminated
        if truncated:
            return t
    return None


@pytest.mark.parametrize("env_id,limit", [("PlanarArm-v0", 500), ("PlanarArm-v0", 30),
                                          ("PlanarArmContinuing-v0", 7000),
                                          ("PlanarArmContinuing-v0", 50)])
def test_gym_make_honours_max_episode_steps(env_id, limit):
    # larger and smaller than the defaults (100 / 5000): the env's own limit must not cut first
    env = gym.make(env_id, max_episode_steps=limit, obstacles=())
    assert steps_until_truncated(env) == limit


@pytest.mark.parametrize("env_id,mode", [("PlanarArm-v0", "episodic"),
                                         ("PlanarArmContinuing-v0", "continuing")])
def test_default_limits_through_make_and_direct(env_id, mode):
    assert steps_until_truncated(gym.make(env_id, obstacles=())) == {"episodic": 100,
                                                                     "continuing": 5000}[mode]
    assert steps_until_truncated(ArmEnv(mode=mode, obstacles=())) == {"episodic": 100,
                                                                      "continuing": 5000}[mode]
    # max_episode_steps=0: no limit of the env's own (-1 tells gym.make to add no TimeLimit)
    assert steps_until_truncated(ArmEnv(mode=mode, obstacles=(), max_episode_steps=0), 6000) is None
    assert steps_until_truncated(gym.make(env_id, max_episode_steps=-1, obstacles=()), 6000) is None


def step_clone_alongside(env, action, steps, return_clone=False):
    """Pickle env, then step it and its clone with the same action until an episode ends (or `steps`
    steps): every observation, reward, flag and info must agree. Returns whether it ended (or the clone)."""
    clone = pickle.loads(pickle.dumps(env))
    ended = False
    for _ in range(steps):
        ra, rb = env.step(action), clone.step(action)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:5] == rb[1:5]
        ended = ra[2] or ra[3]
        if ended:
            break
    return clone if return_clone else ended


def test_made_env_with_time_limit_pickles_and_continues_identically():
    # sac_adg.py checkpoints pickle the whole made env, TimeLimit included
    env = gym.make("PlanarArmContinuing-v0", max_episode_steps=40)
    env.reset(seed=5)
    action = np.array([0.3, -0.7], dtype=np.float32)
    for _ in range(20):
        env.step(action)
    ended = step_clone_alongside(env, action, 25)
    assert ended  # the clone kept the TimeLimit's count (or both collided alike)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], np.array([-np.inf, 0.5], np.float32)])
def test_nan_or_infinite_action_raises_before_any_draw(bad):
    env = ArmEnv()
    env.reset(seed=0)
    q, rng_state = env.q, env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="action must be 2 finite numbers"):
        env.step(bad)
    assert env.np_random.bit_generator.state == rng_state  # no noise was drawn
    np.testing.assert_array_equal(env.q, q)
    env.step(np.zeros(2, dtype=np.float32))  # the env is still usable


@pytest.mark.parametrize("bad", [np.zeros(3), [0.1], [], 0.5, ["a", "b"], [1 + 2j, 0]])
def test_wrong_shaped_or_non_numeric_action_raises(bad):
    env = ArmEnv()
    env.reset(seed=0)
    rng_state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="action must be 2 finite numbers"):
        env.step(bad)
    assert env.np_random.bit_generator.state == rng_state


def test_actions_holding_n_links_numbers_keep_working():
    # what step accepted before its checks (NumPy reshapes them), so it must still accept
    results = []
    for action in ([0.3, -0.2], np.array([[0.3, -0.2]]), np.array([[0.3], [-0.2]]), (0.3, -0.2)):
        env = ArmEnv()
        env.reset(seed=0)
        results.append(env.step(action))
    for r in results[1:]:
        np.testing.assert_array_equal(r[0], results[0][0])
        assert r[1:] == results[0][1:]


def _ended_by(how):
    env = ArmEnv(obstacles=ONE_BLOCK, noise_std=0.0, max_episode_steps=3)
    env.reset(seed=0)
    if how == "terminated":
        env.q, env.q_goal = [0.0, 0.1], [2.0, 2.0]  # through the circle: a collision
        assert env.step(np.zeros(2, dtype=np.float32))[2]
    else:
        for _ in range(3):
            env.q, env.q_goal = [np.pi / 2, 0.0], [-2.0, -2.0]  # clear of the circle, goal far
            _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert truncated and not terminated
    return env


@pytest.mark.parametrize("how", ["terminated", "truncated"])
def test_step_after_the_end_warns_once_then_steps_as_before(how):
    env = _ended_by(how)
    twin = pickle.loads(pickle.dumps(env))
    twin._steps_beyond_end = None  # the same state, but not known to have ended: no warning
    action = np.array([0.5, -0.5], dtype=np.float32)
    with pytest.warns(UserWarning, match="already returned terminated = True or truncated = True"):
        result = env.step(action)
    expected = twin.step(action)
    np.testing.assert_array_equal(result[0], expected[0])
    assert result[1:] == expected[1:]  # the warning changes nothing else
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per episode, as CartPole
        env.step(action)
        env.reset()
        env.q, env.q_goal = [np.pi / 2, 0.0], [-2.0, -2.0]
        env.step(action)  # reset cleared the end: no warning


def test_reimport_does_not_raise():
    # in a fresh interpreter: reloading here would swap arm_env.ArmEnv under the other tests
    code = "import importlib, arm_env; importlib.reload(arm_env); import arm_env; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=pathlib.Path(__file__).resolve().parents[1])
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def _rollout(seed, mode, n=300):
    env = ArmEnv(mode=mode)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, terminated, truncated, info = env.step(env.action_space.sample())
        out.append(np.append(obs, [r, terminated, truncated, info["paths"]]))
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return out


@pytest.mark.parametrize("mode", ["episodic", "continuing"])
def test_same_seed_same_trajectory(mode):
    a, b, c = _rollout(11, mode), _rollout(11, mode), _rollout(12, mode)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not (len(a) == len(c) and all(np.array_equal(x, y) for x, y in zip(a, c)))


def test_pickle_round_trip_continues_identically():
    env = ArmEnv(mode="continuing")
    env.reset(seed=5)
    for _ in range(20):
        if any(env.step(env.action_space.sample())[2:4]):
            env.reset()
    clone = step_clone_alongside(env, np.array([0.3, -0.7], dtype=np.float32), 20, return_clone=True)
    assert clone.collides(clone.q) == env.collides(env.q)


def test_default_free_joint_space_is_connected():
    """Every goal must be reachable: flood-fill the collision-free grid of the 2-link arm."""
    env = ArmEnv()
    n = 90
    grid = np.linspace(-np.pi, np.pi, n)
    blocked = np.array([[env.collides([a, b]) for b in grid] for a in grid])
    assert 0.05 < blocked.mean() < 0.4  # obstacles matter, most of joint space is free
    seen = np.zeros_like(blocked)
    start = tuple(np.argwhere(~blocked)[0])
    todo, seen[start] = [start], True
    while todo:
        i, j = todo.pop()
        for x, y in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= x < n and 0 <= y < n and not blocked[x, y] and not seen[x, y]:
                seen[x, y] = True
                todo.append((x, y))
    assert seen.sum() == (~blocked).sum()


def test_render_rgb_array_shows_arm_goal_and_obstacles():
    env = ArmEnv(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert {(90, 90, 100), (120, 200, 120), (40, 90, 200)} <= colours
    assert ArmEnv().render() is None


@pytest.mark.parametrize("kwargs,match", [
    (dict(beta=0.0), "beta"), (dict(beta=-0.1), "beta"), (dict(beta=float("nan")), "beta"),
    (dict(noise_std=-0.01), "noise_std"), (dict(n_links=0), "n_links"),
    (dict(n_links=1.5), "n_links"), (dict(mode="forever"), "mode"),
    (dict(collision_penalty=-1.0), "collision_penalty"),
    (dict(max_episode_steps=-1), "max_episode_steps"), (dict(max_episode_steps=2.5), "max_episode_steps"),
    (dict(render_mode="human"), "render_mode"),
    (dict(max_goal_distance=0.5), "max_goal_distance"), (dict(link_lengths=[1.0]), "link_lengths"),
    (dict(obstacles=[("triangle", 0, 0, 1)]), "obstacle"),
    (dict(obstacles=[("circle", 0, 0, -1)]), "obstacle"), (dict(obstacles=[3]), "obstacle"),
])
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ArmEnv(**kwargs)


def test_bad_state_raises():
    env = ArmEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="q must be 2"):
        env.q = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="q_goal"):
        env.q_goal = [np.nan, 0.0]


def test_unbounded_goal_distance_is_the_default():
    """The paper's random goals: anywhere in the free joint space, both modes, both ids."""
    assert ArmEnv().max_goal_distance == math.inf
    for env_id in ("PlanarArm-v0", "PlanarArmContinuing-v0"):
        assert gym.make(env_id).unwrapped.max_goal_distance == math.inf
    env = ArmEnv()
    dists = []
    for seed in range(200):
        env.reset(seed=seed)
        dists.append(np.linalg.norm(env.q_goal - env.q))
    assert min(dists) >= 4 * env.beta and max(dists) > 3.0  # goals anywhere in joint space


def test_workspace_observation():
    """observation="workspace": the joints observation, then q / pi and the link ends of the pose
    and of the goal pose (x, y over the reach), checked by forward kinematics."""
    env = ArmEnv()  # the default
    assert env.observation == "workspace"
    obs, _ = env.reset(seed=3)
    assert obs.shape == (16,) and env.observation_space.contains(obs)
    q, g = env.q, env.q_goal
    joints = np.concatenate([np.cos(q), np.sin(q), (g - q) / np.pi])
    np.testing.assert_allclose(obs[:6], joints, atol=1e-6)
    np.testing.assert_allclose(obs[6:8], q / np.pi, atol=1e-6)
    for offset, pose in ((8, q), (12, g)):
        elbow = np.array([np.cos(pose[0]), np.sin(pose[0])])  # links of 1.0 each, reach 2.0
        tip = elbow + np.array([np.cos(pose[0] + pose[1]), np.sin(pose[0] + pose[1])])
        np.testing.assert_allclose(obs[offset:offset + 4], np.concatenate([elbow, tip]) / 2.0,
                                   atol=1e-6)
    with pytest.raises(ValueError, match="observation"):
        ArmEnv(observation="pixels")


def test_three_links_and_one_link_run():
    for n in (1, 3):
        env = ArmEnv(n_links=n)
        env.reset(seed=0)
        for _ in range(50):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
    assert ArmEnv(n_links=1).obstacles == ()


def test_make_vec_works_for_both_ids_with_the_spec_time_limit():
    """The registered ids keep their limit in the spec, so gym.make_vec (sync) wraps each copy in it."""
    for env_id, limit in (("PlanarArm-v0", 100), ("PlanarArmContinuing-v0", 5000)):
        envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 16)  # 2 copies of the workspace observation of a 2-link arm
        assert [e.spec.max_episode_steps for e in envs.envs] == [limit, limit]
        envs.step(np.zeros((2, 2), np.float32))
        envs.close()


def test_elbow_limit_stops_the_elbow_and_keeps_starts_and_goals_inside():
    env = ArmEnv(mode="continuing", elbow_limit=1.7)
    assert env.joint_limits == [np.pi, 1.7]
    env.reset(seed=4)
    elbows = []
    for _ in range(400):
        assert abs(env.q_goal[1]) <= 1.7
        env.step(np.array([0.3, 1.0], np.float32))  # the elbow pushed against its stop
        elbows.append(env.q[1])
        if env._collided:
            env.reset()
            assert abs(env.q[1]) <= 1.7
    assert max(np.abs(elbows)) == pytest.approx(1.7)
    assert ArmEnv().joint_limits == [np.pi, np.pi]
    for bad in (0, -1.0, 4.0, float("nan")):
        with pytest.raises(ValueError, match="elbow_limit"):
            ArmEnv(elbow_limit=bad)


# ---- the swept collision check ----------------------------------------------------------------
def penetration(env, q):
    """How deep (workspace units) the links of pose q reach into an obstacle; 0 when free.
    (pymunk 7 reports a segment's overlap with a circle as a positive distance, with a polygon
    as a negative one: the size is the depth.)"""
    env._place(list(q))
    depth = 0.0
    for link in env._links:
        for hit in env.space.shape_query(link):
            for point in hit.contact_point_set.points:
                depth = max(depth, abs(point.distance))
    return depth


@pytest.mark.parametrize("beta,n_links", [(0.15, 2), (0.6, 2), (0.8, 2), (0.8, 3)])
def test_swept_check_finds_every_pass_through_a_25_times_finer_sweep_finds(beta, n_links):
    env = arm_env.ArmEnv(beta=beta, n_links=n_links)
    env.reset(seed=0)  # seeded start poses: unseeded, beta 0.6 once passed 5 unseen, the bound below
    rng = np.random.default_rng(0)
    caught = 0
    passed_unseen_at_the_end_pose = 0
    motions = 400
    if beta < 0.3:  # short steps seldom touch anything: more of them
        motions = 1500
    for _ in range(motions):
        q_from = env._sample_free()
        step = beta * rng.uniform(-1, 1, n_links) + 0.2 * beta * rng.standard_normal(n_links)
        q_to = np.clip(np.array(q_from) + step, -np.pi, np.pi)
        stop = env.sweep(q_from, q_to)
        bound = sum(abs(b - a) * r for a, b, r in zip(q_from, q_to, env._reach_beyond))
        pieces = 25 * max(1, math.ceil(bound / arm_env.SWEEP_SPACING))
        fine = [np.array(q_from) + k / pieces * (q_to - np.array(q_from))
                for k in range(1, pieces + 1)]
        depths = [penetration(env, q) for q in fine]
        deepest = max(depths)
        if deepest > arm_env.SWEEP_SPACING / 2:
            assert stop is not None  # entered deeper than half the spacing: found
            caught += 1
            passed_unseen_at_the_end_pose += depths[-1] == 0
        if stop is not None:  # a touching pose within one of its pieces after the first one
            first = next(k for k, d in enumerate(depths) if d > 0)
            piece = np.linalg.norm(q_to - np.array(q_from)) * 25 / pieces
            assert np.linalg.norm(fine[first] - stop) <= piece + 1e-9
            assert penetration(env, stop) > 0
    assert caught > 10
    if beta >= 0.6:  # long steps pass through obstacles that a check of q_{t+1} alone misses
        assert passed_unseen_at_the_end_pose > 5


def test_a_step_that_sweeps_through_an_obstacle_collides_and_stops_at_it():
    # stretched out, the arm touches the circle at (1.3, 0.8) for shoulder angles of about
    # 0.36-0.74 rad: a step from 0.25 to 0.85 sweeps across it, both ends clear
    envs = {}
    for swept in (True, False):
        env = arm_env.ArmEnv(beta=0.6, noise_std=0.0, swept_check=swept)
        env.reset(seed=0)
        env.q = [0.25, 0.0]
        envs[swept] = env
    assert not envs[True].collides([0.25, 0.0]) and not envs[True].collides([0.85, 0.0])
    _, reward, terminated, _, info = envs[False].step([1.0, 0.0])
    assert not terminated and not info["collision"]  # q_{t+1} alone: unseen
    _, reward, terminated, _, info = envs[True].step([1.0, 0.0])
    assert terminated and info["collision"] and reward == -envs[True].collision_penalty
    stop = envs[True].q
    assert 0.25 < stop[0] < 0.45 and envs[True].collides(stop)  # stopped where it first touched
    assert np.allclose(envs[True].sweep([0.25, 0.0], [0.85, 0.0]), stop)
