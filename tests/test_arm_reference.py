"""Tests of arm_reference: the straight-line floor and the grid-planner ceiling of the arm task."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import arm_env  # noqa: F401  (registers the arm ids)
import arm_reference
import sac_adg
from arm_reference import GridPlanner, StraightLine

# A single circle on the +x axis, 1.2..1.8 from the base: q = (0, 0) stretches the arm through
# it, so the straight joint-space line from (0.6, 0) to (-0.6, 0) sweeps the forearm into it.
ONE_BLOCK = [("circle", 1.5, 0.0, 0.3)]


def observe(arm):
    """The observation of the arm's current q and q_goal (as ArmEnv builds it)."""
    q = arm.q
    g = arm.q_goal
    return np.concatenate([np.cos(q), np.sin(q), (g - q) / np.pi]).astype(np.float32)


@pytest.fixture(scope="module")
def planner_and_env():
    env = gym.make("PlanarArm-v0", max_goal_distance=None)  # far goals: detours
    return GridPlanner(env), env


def test_straight_line_action_from_the_observation_alone():
    env = gym.make("PlanarArm-v0", max_goal_distance=None)
    controller = StraightLine(env)
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        arm = env.unwrapped
        expected = np.clip((arm.q_goal - arm.q) / arm.beta, -1, 1)
        action = controller.act(obs)
        assert action.dtype == np.float32 and action.shape == (2,)
        np.testing.assert_allclose(action, expected, atol=1e-5)
    assert np.abs(action).max() == 1.0  # goals anywhere: far goals clip


def test_joint_angles_read_back_including_the_joint_stops():
    env = gym.make("PlanarArm-v0")
    arm = env.unwrapped
    for q in ([0.3, -2.0], [math.pi, -math.pi], [-math.pi, math.pi], [0.0, 3.14159]):
        arm.q = q
        np.testing.assert_allclose(arm_reference.joint_angles(observe(arm), 2), q, atol=1e-6)


def test_planner_path_is_collision_free_between_its_points_and_ends_at_the_goal(planner_and_env):
    planner, env = planner_and_env
    arm = env.unwrapped
    checked = 0
    blocked = 0  # start-goal pairs whose straight joint-space line collides
    for seed in range(10):
        env.reset(seed=seed)
        straight = np.linspace(arm.q, arm.q_goal, 200)
        blocked += any(arm.collides(q) for q in straight)
        path = planner.plan(arm.q, arm.q_goal)
        assert np.linalg.norm(path[0] - arm.q) <= 1.5 * planner.spacing * math.sqrt(2)
        assert np.linalg.norm(path[-1] - arm.q_goal) <= 0.5 * arm.beta
        # every segment sampled every 0.005 rad: the real pymunk check, not the grid's
        for a, b in zip(path[:-1], path[1:]):
            for t in np.linspace(0.0, 1.0, 11):
                assert not arm.collides(a + t * (b - a)), (seed, a, b, t)
                checked += 1
    assert checked > 500 and blocked >= 3


# the planner's geometry on the earlier scale (beta 0.15): at beta 0.8 the goal tolerance (= beta)
# would swallow these short paths
EARLIER_SCALE = dict(beta=0.15, noise_std=0.03)


def test_coarse_grid_reaches_a_goal_whose_nearest_node_collides():
    env = gym.make("PlanarArm-v0", **EARLIER_SCALE)
    arm = env.unwrapped
    planner = GridPlanner(env, cell=0.1, margin=1)
    q = np.array([-2.1445, -2.3567])
    goal = np.array([-2.1596, -1.5497])  # free, 0.016 rad from a colliding node
    assert not arm.collides(goal) and arm.collides(planner.nodes[planner.cell_of(goal)])
    path = planner.plan(q, goal)
    np.testing.assert_array_equal(path[-1], goal)
    for a, b in zip(path[:-1], path[1:]):
        assert not any(arm.collides(a + t * (b - a)) for t in np.linspace(0.0, 1.0, 21))


def test_planner_detours_where_the_straight_line_collides():
    env = gym.make("PlanarArm-v0", beta=0.15, noise_std=0.0, obstacles=ONE_BLOCK)
    arm = env.unwrapped
    outcomes = {}
    for controller in (StraightLine(env), GridPlanner(env)):
        env.reset(seed=0)
        arm.q = [0.6, 0.0]
        arm.q_goal = [-0.6, 0.0]
        obs = observe(arm)
        for _ in range(100):
            obs, _, terminated, _, info = env.step(controller.act(obs))
            if terminated:
                break
        outcomes[type(controller).__name__] = (info["goal_reached"], info["collision"])
    assert outcomes == {"StraightLine": (False, True), "GridPlanner": (True, False)}


def test_planner_keeps_its_path_for_a_goal_and_plans_anew_for_another(planner_and_env):
    planner, env = planner_and_env
    obs, _ = env.reset(seed=3)
    action = planner.act(obs)
    assert action.dtype == np.float32 and action.shape == (2,) and np.abs(action).max() <= 1.0
    path = planner.path
    planner.act(obs)
    assert planner.path is path
    obs, _ = env.reset(seed=4)
    planner.act(obs)
    assert planner.path is not path


def test_planner_refuses_other_link_counts():
    with pytest.raises(ValueError, match="2-link arm only"):
        GridPlanner(gym.make("PlanarArm-v0", n_links=3))


def test_both_read_the_workspace_observation_as_the_joints_one(planner_and_env):
    planner, _ = planner_and_env
    joints = gym.make("PlanarArm-v0", max_goal_distance=None)
    workspace = gym.make("PlanarArm-v0", max_goal_distance=None, observation="workspace")
    obs_joints, _ = joints.reset(seed=5)
    obs_workspace, _ = workspace.reset(seed=5)
    assert obs_workspace.shape == (16,)
    straight = StraightLine(joints)
    np.testing.assert_array_equal(straight.act(obs_workspace), straight.act(obs_joints))
    planner.goal = None  # plan afresh for each: the same path and action
    first = planner.act(obs_joints)
    planner.goal = None
    np.testing.assert_array_equal(planner.act(obs_workspace), first)


@pytest.mark.parametrize("env_id", sac_adg.ARM_IDS)
def test_both_plug_into_sac_adg_evaluate(env_id):
    args = sac_adg.Args(env_id=env_id, env_kwargs='{"max_goal_distance": null}', eval_episodes=3,
                        eval_max_steps=100)
    summaries = {}
    for name in arm_reference.CONTROLLERS:
        rows = arm_reference.evaluate_reference(name, args)
        assert len(rows) == 3 and [row["episode"] for row in rows] == [0, 1, 2]
        summaries[name] = arm_reference.summarize(rows)
    planner = summaries["grid_planner"]
    straight = summaries["straight_line"]
    assert planner["paths"] > straight["paths"]
    if env_id == "PlanarArm-v0":  # continuing: the noise may end an episode (1 of these 3)
        assert planner["success"] == 1.0 and planner["collision"] == 0.0


def test_main_reads_a_run_args_json(tmp_path, capsys):
    args = sac_adg.Args(eval_episodes=2,
                        eval_max_steps=100)
    (tmp_path / "args.json").write_text(json.dumps(vars(args)))
    arm_reference.main([str(tmp_path), "--eval-episodes", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["straight_line", "grid_planner"]
    assert "success=1.000" in lines[1]
