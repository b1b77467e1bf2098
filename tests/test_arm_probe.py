"""figures/arm_probe.py: its returns by hand, the fold angle against the env's collision check, and
one probe of a tiny trained run."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "figures")]
import arm_probe  # noqa: E402
import sac_adg  # noqa: E402
from arm_env import ArmEnv  # noqa: E402


def test_discounted_returns_by_hand():
    # G2 = 2, G1 = 0 + 0.5 * 2, G0 = 1 + 0.5 * 1
    assert arm_probe.discounted_returns([1.0, 0.0, 2.0], 0.5).tolist() == [1.5, 1.0, 2.0]


def test_fold_angle_is_where_no_shoulder_angle_collides():
    assert arm_probe.fold_angle(ArmEnv(obstacles=())) == 0.0  # nothing to touch: any elbow
    arm = ArmEnv()
    fold = arm_probe.fold_angle(arm)
    assert 1.5 < fold < 2.2
    shoulders = np.linspace(-math.pi, math.pi, 181)
    assert not any(arm.collides([q1, sign * fold]) for q1 in shoulders for sign in (1, -1))
    below = fold - 0.02
    assert any(arm.collides([q1, sign * below]) for q1 in np.linspace(-math.pi, math.pi, 721)
               for sign in (1, -1))


def tiny_run(run_dir, env_id):
    """A 300-step sac_adg run at gamma 0.9 with a 16-unit net, its checkpoint in run_dir."""
    sac_adg.train(sac_adg.Args(env_id=env_id, gamma="0.9", total_steps=300,
                               learning_starts=200, hidden="16", batch_size=32, buffer_size=5000,
                               eval_every=0, run_dir=str(run_dir), progress=False))
    return run_dir


def test_probe_of_a_tiny_run(tmp_path):
    run_dir = tiny_run(tmp_path / "run", "PlanarArmContinuing-v0")
    result = arm_probe.probe(run_dir, 400)
    assert result["trained"] == 300 and result["gamma1"] == pytest.approx(0.9)
    for share in ("folded", "at_stop", "end collision", "end time limit"):
        assert 0.0 <= result[share] <= 1.0
    assert result["episodes"] >= 1
    assert result["states"] == 0 or math.isfinite(result["mean_v"])


class ScriptedArm:
    """A stand-in env whose episodes follow scripts: {step: 'goal' or 'collision'}, and a length at
    which the time limit cuts the episode."""

    def __init__(self, scripts):
        self.scripts = scripts
        self.episode = -1

    def reset(self, seed=None):
        self.episode += 1
        self.t = 0
        return 0.0, {}

    def step(self, action):
        self.t += 1
        events, length = self.scripts[self.episode]
        event = events.get(self.t)
        info = {"goal_reached": event == "goal", "collision": event == "collision"}
        return 0.0, 0.0, event == "collision", self.t == length, info


def test_split_paths_counts_each_ending_once():
    scripts = [({3: "goal", 9: "goal", 12: "collision"}, 5000),  # 2 paths, then a collision
               ({2: "goal"}, 1500),  # a path, then 1,498 steps without a goal: stuck
               ({10: "goal", 600: "goal"}, 1000),  # 2 paths, the last 400 steps before the cut
               ({}, 1000)]  # no goal in 1,000 steps: stuck
    result = arm_probe.split_paths(ScriptedArm(scripts), lambda obs: 0.0, 4, 0)
    assert result["paths"] == 5 / 4 and result["episodes"] == 4
    attempts = 5 + 4
    assert result["completed"] == pytest.approx(5 / attempts)
    assert result["collided"] == pytest.approx(1 / attempts)
    assert result["stuck"] == pytest.approx(2 / attempts)
    assert result["moving"] == pytest.approx(1 / attempts)
    assert result["steps_per_path"] == pytest.approx((3 + 6 + 2 + 10 + 590) / 5)


def test_greedy_continuing_plays_an_episodic_run_on_the_continuing_arm(tmp_path):
    run_dir = tiny_run(tmp_path / "episodic", "PlanarArm-v0")
    result = arm_probe.greedy_continuing(run_dir, 1)
    assert result["trained_on"] == "PlanarArm-v0" and result["trained"] == 300
    assert result["episodes"] == 1 and result["run"] == "episodic"
    # one continuing episode: it ends by a collision or at the continuing id's 5,000 steps
    assert result["collided"] + result["stuck"] + result["moving"] == pytest.approx(
        1 / (result["paths"] + 1))
