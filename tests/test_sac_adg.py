"""Tests of sac_adg.py: the discount rules against hand computation, the Q target at episode edges,
the networks' bookkeeping, the critic sets' roles, bad inputs, and smoke runs as a user types them
(subprocess, tiny budgets): determinism, resume, Ctrl-C / SIGTERM, greedy evaluations, play.py.
The learning checks at the end are `slow` (minutes; run with `python -m pytest -m slow`)."""
import csv
import json
import math
import os
import pickle
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
import ppo_adg  # noqa: E402
import run_folder  # noqa: E402
import sac_adg  # noqa: E402
from sac_adg import Actor, Critics, adapt_discounts, correction, increase_discount, soft_q_target  # noqa: E402
from test_ppo_adg import assert_one_line_error, interrupt_and_resume, snapshot  # noqa: E402

BUDGET = 1500
# small nets and batches keep each smoke run to a few seconds; the code path is the default one
TINY = ["--learning-starts", "500", "--adapt-every", "25", "--hidden", "32,32", "--batch-size", "64", "--no-progress"]
# a large step size c makes gamma1 and gamma2 meet within the tiny budget; 2 greedy episodes every 250 steps
ADAPTIVE = ["--gamma", "adaptive", "--seed", "3", "--env-id", "PlanarArm-v0", "--c", "0.1", *TINY,
            "--eval-every", "250", "--eval-episodes", "2"]
FINAL_KEYS = {"total_steps", "updates", "gamma1", "gamma2", "met_update", "met_step", "wall_time_s"}


def run(*argv, timeout=300):
    return subprocess.run([sys.executable, "sac_adg.py", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def run_many(*arg_lists, timeout=300):
    """Several CLI runs side by side (2 cores; a short run is mostly start-up)."""
    procs = [subprocess.Popen([sys.executable, "sac_adg.py", *argv], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for argv in arg_lists]
    for argv, proc in zip(arg_lists, procs):
        _, err = proc.communicate(timeout=timeout)
        assert proc.returncode == 0, (argv, err)


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def without_sps(path):
    """A log minus its timings (updates.csv's sps, evals.csv's train_cpu_s), the one thing that may differ."""
    return [{k: v for k, v in r.items() if k not in ("sps", "train_cpu_s")} for r in rows(path)]


def assert_same_run(run_dir, ref_dir):
    assert rows(run_dir / "episodes.csv") == rows(ref_dir / "episodes.csv")
    assert without_sps(run_dir / "updates.csv") == without_sps(ref_dir / "updates.csv")
    final, ref = (json.loads((d / "final.json").read_text()) for d in (run_dir, ref_dir))
    assert {k: v for k, v in final.items() if k != "wall_time_s"} == {k: v for k, v in ref.items()
                                                                       if k != "wall_time_s"}


def tiny_sac(run_dir, **kw):
    """A short in-process run (a second or so): updates from step 100, logged every adapt_every."""
    args = dict(total_steps=150, learning_starts=100, adapt_every=25, hidden="16", batch_size=32, buffer_size=1000,
                run_dir=str(run_dir), progress=False)
    return sac_adg.train(sac_adg.Args(**{**args, **kw}))


# ---- the three rules, by hand -----------------------------------------------------------------
def test_correction_by_hand():
    assert correction(None, 0.3) == 1.0
    assert correction(0.5, 0.25) == pytest.approx(1 + 0.25 / 0.25)     # 2.0
    assert correction(0.1, 0.4) == pytest.approx(1 + 0.3 / 0.4)        # 1.75
    assert correction(0.2, 0.2) == 1.0
    big = correction(1.0, 0.0)                                          # delta floored at eps
    assert math.isfinite(big) and big == pytest.approx(1 + 1.0 / 1e-8)
    assert isinstance(correction(0.5, 0.25), float)


def test_adapt_discounts_by_hand():
    # A(gamma1) < A(gamma2): gamma1 goes up by c / sigma
    assert adapt_discounts(0.5, 0.99, -1.0, 2.0, 2.0, 0.1) == pytest.approx((0.55, 0.99))
    # A(gamma1) > A(gamma2): gamma2 goes down by c / sigma
    assert adapt_discounts(0.5, 0.99, 3.0, 2.0, 4.0, 0.1) == pytest.approx((0.5, 0.965))
    assert adapt_discounts(0.5, 0.99, 1.0, 1.0, 1.0, 0.1) == (0.5, 0.99)       # equal means
    assert adapt_discounts(0.7, 0.7, -1.0, 2.0, 1.0, 0.1) == (0.7, 0.7)        # met: over for good
    assert adapt_discounts(0.95, 0.98, -1.0, 2.0, 1.0, 0.1) == (0.98, 0.98)    # stops at gamma2
    assert adapt_discounts(0.95, 0.98, 2.0, -1.0, 1.0, 0.1) == (0.95, 0.95)    # stops at gamma1
    g1, g2 = adapt_discounts(0.5, 0.99, -1.0, 2.0, 2.0, 0.1)
    assert type(g1) is float and type(g2) is float


def test_increase_discount_by_hand():
    assert increase_discount(0.5) == pytest.approx(1 - 0.98 * 0.5)     # 0.51
    assert increase_discount(0.9) == pytest.approx(0.902)
    assert increase_discount(0.9899) == 0.99                            # 0.990102, capped
    assert increase_discount(0.6, final=0.605) == 0.605
    g, k = 0.5, 0
    while g < 0.99:
        g, k = increase_discount(g), k + 1
    assert k == math.ceil(math.log(0.01 / 0.5) / math.log(0.98))       # 194 intervals to the cap


def test_rules_agree_with_ppo_adg():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        g1, g2 = sorted(rng.uniform(0.3, 1.0, 2).tolist())
        if rng.random() < 0.1:
            g2 = g1
        a1, a2 = rng.normal(size=2).tolist()
        if rng.random() < 0.1:
            a2 = a1
        sigma, c = float(rng.uniform(1, 5)), float(rng.uniform(0.001, 0.3))
        assert ppo_adg.adapt_discounts(g1, g2, a1, a2, sigma, c) == adapt_discounts(g1, g2, a1, a2, sigma, c)
        d_prev = None if rng.random() < 0.1 else float(rng.uniform(0, 2))
        d = 0.0 if rng.random() < 0.05 else float(rng.uniform(0, 2))
        assert ppo_adg.correction(d_prev, d) == correction(d_prev, d)
        assert ppo_adg.increase_discount(g1) == increase_discount(g1)
        assert ppo_adg.increase_discount(g1, final=g2) == increase_discount(g1, final=g2)


# ---- bootstrapping and networks ------------------------------------------------------------------
def test_q_target_bootstraps_only_past_non_terminal_steps():
    reward = torch.tensor([1.0, 2.0, -1.0, 3.0])
    terminated = torch.tensor([0.0, 1.0, 1.0, 0.0])   # row 0 ordinary, 1 goal in episodic mode, 2 collision,
    v_next = torch.tensor([[10.0, 10.0, 10.0, 4.0],   # row 3 truncated by the time limit (not terminal)
                           [20.0, 20.0, 20.0, 8.0]])
    gammas = torch.tensor([[0.5], [0.9]])
    expected = torch.tensor([[1 + 0.5 * 10, 2.0, -1.0, 3 + 0.5 * 4],
                             [1 + 0.9 * 20, 2.0, -1.0, 3 + 0.9 * 8]])
    assert torch.equal(soft_q_target(reward, terminated, v_next, gammas), expected)


def by_hand(critics, x, i):
    """Net i of a Critics, layer by layer with plain matmuls."""
    h = x
    for j, (w, b) in enumerate(zip(critics.weights, critics.biases)):
        h = h @ w[i] + b[i]
        h = torch.relu(h) if j < len(critics.weights) - 1 else h
    return h.squeeze(-1)


def test_stacked_critics_first_k_nets_and_independent_gradients():
    torch.manual_seed(0)
    qf = Critics(2, 5, [16, 8])
    assert [tuple(w.shape) for w in qf.weights] == [(2, 5, 16), (2, 16, 8), (2, 8, 1)]
    x = torch.randn(7, 5)
    both, first = qf(x, 2), qf(x, 1)
    assert both.shape == (2, 7) and first.shape == (1, 7)
    assert torch.equal(first[0], both[0])                     # set 1 alone: the first row of both
    assert not torch.allclose(both[0], both[1])               # two different nets
    for i in range(2):
        assert torch.allclose(both[i], by_hand(qf, x, i), atol=1e-6)
    qf(x, 1).sum().backward()                                 # set 1's loss: set 2's gradient exactly 0
    assert all(torch.count_nonzero(p.grad[1]) == 0 and torch.count_nonzero(p.grad[0]) > 0 for p in qf.parameters())
    qf.zero_grad(set_to_none=True)
    qf(x, 2)[1].sum().backward()                              # set 2's loss leaves set 1 alone
    assert all(torch.count_nonzero(p.grad[0]) == 0 and torch.count_nonzero(p.grad[1]) > 0 for p in qf.parameters())
    qf.zero_grad(set_to_none=True)
    xr = x.clone().requires_grad_()                           # detach: Eq. 21 moves the input, not Q
    out = qf(xr, 2, detach=True)
    assert torch.equal(out, both)
    out.sum().backward()
    assert all(p.grad is None for p in qf.parameters()) and xr.grad is not None


def test_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    low, high = np.array([-2.0, -1.0], np.float32), np.array([2.0, 1.0], np.float32)
    actor = Actor(3, 2, [16], low, high)
    obs = torch.randn(64, 3)
    action, logp, mean, log_std = actor.sample(obs)
    assert torch.all(action.abs() <= torch.tensor(high))
    u = torch.atanh(((action - actor.bias) / actor.scale).clamp(-1 + 1e-6, 1 - 1e-6))
    ref = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u)
           - torch.log(actor.scale * (1 - torch.tanh(u) ** 2))).sum(-1)
    assert torch.allclose(logp, ref, atol=1e-3)
    assert torch.allclose(actor.log_prob(mean, log_std, action=action), logp, atol=1e-2)


class ConstantReward(gym.Env):
    """Reward 1 every step, one unchanging observation, a Box action, never terminates."""
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, render_mode=None):
        self.render_mode = render_mode

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 1.0, False, False, {}


def test_each_critic_set_learns_at_its_own_discount(tmp_path):
    """Reward 1 every step, cut by a 16-step time limit (not terminal), alpha = 0, the discounts held
    (c tiny): V_psi_i and both Q_theta_i twins -> 1/(1 - gamma_i), 2 for set 1 and 5 for set 2."""
    if "ConstantRewardBox-v0" not in gym.registry:
        gym.register("ConstantRewardBox-v0", entry_point=ConstantReward, max_episode_steps=16)
    final = tiny_sac(tmp_path, env_id="ConstantRewardBox-v0", gamma1_init=0.5, gamma2_init=0.8, c=1e-9, alpha=0.0,
                     total_steps=1000, adapt_every=100, batch_size=64, tau=0.1, q_lr=0.01)
    assert final["gamma1"] == pytest.approx(0.5) and final["gamma2"] == pytest.approx(0.8)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    vf, qf = Critics(2, 1, [16]), Critics(4, 2, [16])
    vf.load_state_dict(ckpt["vf"])
    qf.load_state_dict(ckpt["qf"])
    with torch.no_grad():
        v, q = vf(torch.zeros(1, 1), 2)[:, 0], qf(torch.zeros(1, 2), 4)[:, 0]
    assert v.tolist() == pytest.approx([2.0, 5.0], rel=0.02)
    assert q.tolist() == pytest.approx([2.0, 2.0, 5.0, 5.0], rel=0.02)


def test_a_constant_second_critic_set_moves_only_a_gamma2(tmp_path, monkeypatch):
    """The same seed twice, once with critic set 2 (V_psi2, its target, and both Q_theta2 twins)
    zeroed right after the same init, so every random number is drawn as before: on the first
    logged step only A(gamma2) may change, set 1's advantage, TD error and losses not at all."""
    kw = dict(adapt_every=1, total_steps=103)  # logged from the first gradient step on
    tiny_sac(tmp_path / "ref", **kw)
    real_init, zeroed = Critics.__init__, []

    def init(self, k, n_in, hidden):
        real_init(self, k, n_in, hidden)
        per_set = k // 2  # V: 1 net per set; Q: 2 twins per set, set i in nets i*2, i*2+1
        with torch.no_grad():
            for p in [*self.weights, *self.biases]:
                p[per_set:].zero_()
        zeroed.append(k)

    monkeypatch.setattr(Critics, "__init__", init)
    tiny_sac(tmp_path / "const", **kw)
    assert sorted(zeroed) == [2, 4]  # vf (2 sets) and qf (2 sets x 2 twins); vf_target is vf's copy
    ref, const = rows(tmp_path / "ref" / "updates.csv")[0], rows(tmp_path / "const" / "updates.csv")[0]
    for col in ("delta", "adv1_mean", "q_loss1", "v_loss1", "policy_loss"):
        assert const[col] == ref[col], col
    assert float(const["adv2_mean"]) != float(ref["adv2_mean"])
    assert const["q_loss2"] != ref["q_loss2"] and const["v_loss2"] != ref["v_loss2"]


# ---- command line ----------------------------------------------------------------------------
def test_parse_args_only_parses_and_the_run_checks():
    args = sac_adg.parse_args(["--tau", "0", "--env-kwargs", '{"noise_std": 0.1}', "--hidden", "64,32"])
    assert isinstance(args, sac_adg.Args) and args.tau == 0.0 and args.env_kwargs == '{"noise_std": 0.1}'
    assert args.hidden == "64,32" and args.total_steps == 60_000 and args.c == 0.01 and args.device == "cpu"
    assert (args.eval_every, args.eval_episodes, args.eval_max_steps) == (5000, 10, 1000)
    assert issubclass(sac_adg.UserError, ValueError)
    with pytest.raises(sac_adg.UserError, match="--tau"):
        run_folder.check_fields(args)  # --tau's positive=True, declared in Args
    with pytest.raises(sac_adg.UserError, match="--tau must be <= 1"):
        run_folder.check_fields(sac_adg.Args(tau=1.5))
    run_folder.check_fields(sac_adg.Args())  # the defaults pass
    sac_adg.check_relations(sac_adg.Args())
    with pytest.raises(sac_adg.UserError, match="--batch-size 512"):
        sac_adg.check_relations(sac_adg.Args(batch_size=512, buffer_size=256, learning_starts=100))
    with pytest.raises(sac_adg.UserError, match="--gamma1-init"):
        sac_adg.check_relations(sac_adg.Args(gamma1_init=0.9, gamma2_init=0.8))
    assert sac_adg.parse_args(["--resume"]).total_steps is None
    assert sac_adg.parse_args(["--resume", "--total-steps", "7"]).total_steps == 7


def test_resume_budget_flag_is_not_dropped_when_abbreviated():
    """argparse accepts unambiguous prefixes (`--total-step 5000`); a resume must then either use
    that budget or reject the flag, never silently fall back to the run's own budget."""
    try:
        args = sac_adg.parse_args(["--resume", "--total-step", "5000"])
    except SystemExit:
        return  # rejected: fine
    assert args.total_steps == 5000


@pytest.mark.parametrize("bad", ["1.5", "0", "1", "foo", "nan"])
def test_bad_gamma_is_one_line_error(bad, capsys, tmp_path):
    assert_one_line_error(capsys, ["--gamma", bad, "--run-dir", str(tmp_path / "r")], "--gamma", bad,
                          main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert not (tmp_path / "r").exists()


def test_bad_gamma_from_the_shell():
    p = run("--gamma", "1.5", "--seed", "1")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sac_adg.py: error:") and "--gamma" in lines[0], p.stderr


@pytest.mark.parametrize("flags,words", [
    (["--env-kwargs", '{"n_links": 0}'], ["cannot make env", "n_links"]),
    (["--env-kwargs", '{"beta": -0.1}'], ["cannot make env", "beta"]),
    (["--env-kwargs", '{"noise_std": -1}'], ["cannot make env", "noise_std"]),
    (["--env-kwargs", '{"collision_penalty": -2}'], ["cannot make env", "collision_penalty"]),
    (["--env-kwargs", '{"no_such_argument": 1}'], ["cannot make env", "no_such_argument"]),
    (["--env-kwargs", "[1]"], ["--env-kwargs", "[1]"]),
    (["--env-kwargs", "{noise_std: 0.1}"], ["--env-kwargs"]),
    (["--env-id", "NoSuchEnv-v9"], ["NoSuchEnv-v9"]),
    (["--env-id", "CartPole-v1"], ["Box", "CartPole-v1"]),
    (["--env-id", "Pendulum-v1", "--env-kwargs", '{"n_links": 3}'], ["cannot make env", "n_links"]),
    (["--max-episode-steps", "0"], ["--max-episode-steps"]),
    (["--total-steps", "0"], ["--total-steps"]),
    (["--tau", "0"], ["--tau"]),
    (["--hidden", "32x"], ["--hidden", "32x"]),
    (["--resume"], ["--resume", "no checkpoint"]),
    (["--eval-every", "-1"], ["--eval-every"]),
    (["--eval-episodes", "0"], ["--eval-episodes", "0"]),
    (["--eval-max-steps", "-3"], ["--eval-max-steps", "-3"]),
    (["--device", "tpu"], ["--device", "tpu"]),
    (["--seed", "-1"], ["--seed", "-1"]),
    (["--learning-starts", "100000", "--total-steps", "100"], ["--learning-starts 100000", "--total-steps 100"]),
    (["--batch-size", "512", "--buffer-size", "256", "--learning-starts", "100"], ["--batch-size", "--buffer-size"]),
    (["--buffer-size", "1000", "--learning-starts", "2000"], ["--buffer-size 1000", "--learning-starts 2000"]),
    (["--env-id", "Tetris-v0"], ["Box", "Tetris-v0", "ppo_adg.py"]),
    (["--run-dir", "/dev/null/x"], ["--run-dir /dev/null/x", "not a folder"]),
    (["--her-relabels", "-1"], ["--her-relabels", "-1"]),
    (["--her-relabels", "2", "--env-id", "Pendulum-v1"], ["--her-relabels", "Pendulum-v1"]),
])
def test_bad_input_is_one_line_and_leaves_no_run_folder(flags, words, capsys, tmp_path):
    run_dir = tmp_path / "r"
    assert_one_line_error(capsys, ["--gamma", "0.9", "--run-dir", str(run_dir), "--no-progress", *flags], *words,
                          main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert not run_dir.exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_device_cuda_without_a_gpu_is_one_line(capsys, tmp_path):
    assert_one_line_error(capsys, ["--device", "cuda", "--run-dir", str(tmp_path / "r"), "--no-progress"],
                          "--device cuda", "no CUDA device", torch.__version__, main=sac_adg.main,
                          prefix="sac_adg.py: error: ")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("flag", ["--eval-every", "--eval-episodes", "--eval-max-steps"])
@pytest.mark.parametrize("value", ["nan", "-2", "1.5"])
def test_bad_eval_flags_are_one_line(flag, value, capsys, tmp_path):
    """From the command line (nan and 1.5 are not integers: argparse's line) and from Python (nan, inf)."""
    line = assert_one_line_error(capsys, [flag, value, "--run-dir", str(tmp_path / "r")], flag, main=sac_adg.main,
                                 prefix="")
    assert ": error: " in line and not (tmp_path / "r").exists()
    for bad in (math.nan, math.inf, -1):
        with pytest.raises(sac_adg.UserError, match=flag):
            run_folder.check_fields(sac_adg.Args(**{flag[2:].replace("-", "_"): bad}))


def test_bad_env_in_the_default_folder_leaves_nothing(capsys, tmp_path):
    assert_one_line_error(capsys, ["--env-kwargs", '{"n_links": 0}', "--runs-root", str(tmp_path / "runs")],
                          "n_links", main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert not (tmp_path / "runs").exists()


def test_ppo_checkpoint_is_refused_and_left_alone(capsys, tmp_path):
    ppo_dir = tmp_path / "ppo"
    ppo_adg.train(ppo_adg.Args(env_id="CartPole-v1", num_envs=2, num_steps=16, num_minibatches=2, hidden="8",
                               total_steps=32, run_dir=str(ppo_dir), progress=False))
    before = snapshot(ppo_dir)
    assert "checkpoint.pt" in before and "updates.csv" in before
    assert_one_line_error(capsys, ["--resume", "--run-dir", str(ppo_dir)], "not a checkpoint of this version of sac_adg.py",
                          main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert snapshot(ppo_dir) == before


def test_a_new_run_needs_a_budget(tmp_path):
    """total_steps=None means "the run's own budget" on a resume; a new run from Python with it must
    be a UserError (one line from main), not a crash, and leave no run folder behind."""
    with pytest.raises(sac_adg.UserError, match="total"):
        tiny_sac(tmp_path / "run", total_steps=None)
    assert not (tmp_path / "run").exists()


def time_limits(env):
    limits = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            limits.append(env._max_episode_steps)
        env = env.env
    return limits


@pytest.mark.parametrize("env_id,default", [("PlanarArm-v0", 100), ("PlanarArmContinuing-v0", 5000)])
def test_max_episode_steps_is_honoured(env_id, default):
    assert time_limits(sac_adg.make_env(sac_adg.Args(env_id=env_id))) == [default]
    args = sac_adg.parse_args(["--env-id", env_id, "--max-episode-steps", "500", "--env-kwargs",
                               '{"noise_std": 0.0}'])
    env = sac_adg.make_env(args)
    assert time_limits(env) == [500] and env.spec.max_episode_steps == 500
    # with no noise and no motion the arm neither collides nor reaches its goal: only the limit ends it
    env.reset(seed=0)
    for step in range(1, 1000):
        _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        if terminated or truncated:
            break
    assert (step, terminated, truncated) == (500, False, True)


def test_continuing_training_episodes_run_until_a_collision_or_the_env_limit():
    """Section 5.2: the continuing episode continues until the agent collides; training episodes
    end there or at the env id's own limit (5000), as evaluations do, and `train(Args(...))`
    trains on the same episodes as the command line. --max-episode-steps 200 keeps the earlier
    200-step cut as an option; the episodic arm keeps its own 100."""
    continuing = sac_adg.parse_args(["--env-id", "PlanarArmContinuing-v0"])
    assert continuing.max_episode_steps is None
    assert time_limits(sac_adg.make_env(continuing)) == [5000]
    assert time_limits(sac_adg.make_env(sac_adg.Args(env_id="PlanarArmContinuing-v0"))) == [5000]
    cut = sac_adg.parse_args(["--env-id", "PlanarArmContinuing-v0", "--max-episode-steps", "200"])
    assert time_limits(sac_adg.make_env(cut)) == [200]
    assert time_limits(sac_adg.make_env(sac_adg.parse_args(["--env-id", "PlanarArm-v0"]))) == [100]
    # a run made while the cut was the default states 200 in its args.json: it stays another run
    saved = {**vars(continuing), "max_episode_steps": 200}
    assert run_folder.sac_args_as_today(saved)["max_episode_steps"] == 200
    assert run_folder.sac_args_as_today(vars(continuing))["max_episode_steps"] is None


# ---- smoke runs (subprocess, as typed by a user) ---------------------------------------------------
@pytest.fixture(scope="module")
def sac_runs(tmp_path_factory):
    """Every smoke run of this file, side by side."""
    root = tmp_path_factory.mktemp("sac")
    runs = {"adaptive": root / "adaptive", "again": root / "again", "part": root / "part", "cont": root / "cont",
            "fixed": root / "PlanarArm-v0__fixed0.9__s1", "increasing": root / "PlanarArmContinuing-v0__increasing__s1"}
    run_many([*ADAPTIVE, "--total-steps", str(BUDGET), "--run-dir", str(runs["adaptive"])],
             [*ADAPTIVE, "--total-steps", str(BUDGET), "--run-dir", str(runs["again"])],
             [*ADAPTIVE, "--total-steps", "1100", "--run-dir", str(runs["part"])],
             # continuing arm, a short time limit and a buffer smaller than the run: it wraps around;
             # the paper's replay (no hindsight copies), so that row (step - 1) mod 1000 is step's
             ["--gamma", "adaptive", "--seed", "2", "--env-id", "PlanarArmContinuing-v0", "--max-episode-steps", "60",
              "--buffer-size", "1000", "--her-relabels", "0", *TINY, "--total-steps", str(BUDGET), "--run-dir", str(runs["cont"]),
              "--eval-every", "500", "--eval-episodes", "3", "--eval-max-steps", "40"],
             # the paper-literal one-Q-per-set path; default folder names
             ["--gamma", "0.9", "--seed", "1", "--env-id", "PlanarArm-v0", "--no-twin-q", *TINY,
              "--total-steps", str(BUDGET), "--runs-root", str(root)],
             ["--gamma", "increasing", "--seed", "1", "--env-id", "PlanarArmContinuing-v0", *TINY,
              "--total-steps", str(BUDGET), "--runs-root", str(root)])
    return runs


def check_logs(run_dir, mode, budget=BUDGET):
    eps, ups = rows(run_dir / "episodes.csv"), rows(run_dir / "updates.csv")
    for name, cols in sac_adg.LOG_COLUMNS.items():
        assert (run_dir / f"{name}.csv").read_text().splitlines()[0] == ",".join(cols)
    assert len(ups) == (budget - 500) // 25
    assert [int(r["update"]) for r in ups] == list(range(25, budget - 500 + 1, 25))
    assert [int(r["global_step"]) for r in ups] == [500 + int(r["update"]) for r in ups]
    assert all(float(r["gamma1"]) <= float(r["gamma2"]) for r in ups)
    assert all(r["goal_reached"] in "01" and r["collision"] in "01" and int(r["paths"]) >= 0 for r in eps)
    final_path = run_dir / "final.json"
    assert final_path.exists()
    final = json.loads(final_path.read_text())
    assert set(final) == FINAL_KEYS and final["total_steps"] == budget and final["updates"] == budget - 500
    args = json.loads((run_dir / "args.json").read_text())
    assert args["gamma"] == mode and args["total_steps"] == budget
    if mode != "adaptive":
        assert all(r["gamma1"] == r["gamma2"] and r["adv2_mean"] == r["q_loss2"] == r["v_loss2"] == "" for r in ups)
    return eps, ups, final


def check_sigma_and_eq12(ups, c, start=(0.5, 0.99)):
    """Every logged sigma is Eq. 13 of the logged deltas (6 significant digits), and every logged move
    of the discounts is Eq. 12 with the logged means and sigma, from the previous row's discounts."""
    assert float(ups[0]["sigma"]) == 1.0
    for prev, r in zip(ups, ups[1:]):
        d_prev, d = float(prev["delta"]), float(r["delta"])
        expected = 1 + abs(d_prev - d) / d
        assert float(r["sigma"]) == pytest.approx(expected, rel=1e-5, abs=2e-5 * (d_prev + d) / d), r
    assert any(float(r["sigma"]) > 1.0 for r in ups[1:])
    g = start
    for r in ups:
        if r["adv2_mean"] != "":
            g = adapt_discounts(*g, float(r["adv1_mean"]), float(r["adv2_mean"]), float(r["sigma"]), c)
        assert (float(r["gamma1"]), float(r["gamma2"])) == pytest.approx(g, rel=1e-5), r
        g = float(r["gamma1"]), float(r["gamma2"])  # from the logged (exact) values on


def test_adaptive_smoke_meets_and_drops_set_two(sac_runs):
    eps, ups, final = check_logs(sac_runs["adaptive"], "adaptive")
    assert len(eps) > 5
    g1, g2 = [float(r["gamma1"]) for r in ups], [float(r["gamma2"]) for r in ups]
    assert np.all(np.diff(g1) >= 0) and np.all(np.diff(g2) <= 0)       # gamma1 only rises, gamma2 only falls
    assert final["met_step"] is not None and final["gamma1"] == final["gamma2"]
    assert final["met_step"] == 500 + final["met_update"]
    before = [r for r in ups if int(r["global_step"]) <= final["met_step"]]
    after = [r for r in ups if int(r["global_step"]) > final["met_step"]]
    assert before and after and all(r["q_loss2"] != "" and r["adv2_mean"] != "" for r in before)
    assert all(r["q_loss2"] == r["v_loss2"] == r["adv2_mean"] == "" and r["gamma1"] == r["gamma2"] for r in after)
    check_sigma_and_eq12(ups, 0.1)
    ckpt = torch.load(sac_runs["adaptive"] / "checkpoint.pt", weights_only=False)
    assert ckpt["agent"] == "sac_adg" and {"actor", "qf", "vf", "vf_target", "optimizer", "env", "state", "args",
                                           "log_sizes", "torch_rng"} <= set(ckpt)
    assert ckpt["state"]["global_step"] == BUDGET and ckpt["state"]["met_step"] == final["met_step"]
    assert [tuple(w.shape) for w in ckpt["qf"].values()] == [(4, 18, 32), (4, 32, 32), (4, 32, 1),  # --hidden 32,32
                                                             (4, 1, 32), (4, 1, 32), (4, 1, 1)]  # 2 sets x 2 twins


def test_fixed_smoke(sac_runs):
    eps, _, _ = check_logs(sac_runs["fixed"], "0.9")
    assert eps and all(int(r["length"]) <= 100 for r in eps)  # the episodic arm's default limit
    args = json.loads((sac_runs["fixed"] / "args.json").read_text())
    assert args["twin_q"] is False and args["run_dir"] == str(sac_runs["fixed"])
    qf = torch.load(sac_runs["fixed"] / "checkpoint.pt", weights_only=False)["qf"]
    assert qf["weights.0"].shape[0] == 1  # one set, one Q net


def test_increasing_smoke(sac_runs):
    _, ups, _ = check_logs(sac_runs["increasing"], "increasing")
    g = [float(r["gamma1"]) for r in ups]                               # Eq. 23 once per interval
    expected = [0.51]
    for _ in g[1:]:
        expected.append(increase_discount(expected[-1]))
    assert g == pytest.approx(expected, rel=1e-12)


def test_continuing_smoke_time_limit_and_replay_rows(sac_runs):
    """Continuing arm, --max-episode-steps 60, --buffer-size 1000: every episode a collision does not
    end runs exactly 60 steps; in the replay memory (checkpoint["state"]["replay"], row (step - 1) mod
    1000) the buffer holds `terminated` only for collisions, and a truncated step's next_obs is the
    true final observation, not the reset one."""
    run_dir = sac_runs["cont"]
    eps, _, _ = check_logs(run_dir, "adaptive")
    assert all(int(r["length"]) == 60 for r in eps if r["collision"] == "0")
    assert all(int(r["length"]) <= 60 for r in eps)
    assert any(r["collision"] == "0" for r in eps) and any(r["collision"] == "1" for r in eps)
    assert sum(int(r["length"]) for r in eps) <= BUDGET
    buf = torch.load(run_dir / "checkpoint.pt", weights_only=False)["state"]["replay"]
    assert buf.shape[0] == 1000
    n_obs = (buf.shape[1] - 4) // 2                                       # obs | 2 actions | r | term | next
    row = {s: buf[(s - 1) % 1000] for s in range(BUDGET - 999, BUDGET + 1)}  # the steps still held
    ends = {int(r["global_step"]): r for r in eps}
    assert any(s in ends for s in row)
    for s in range(BUDGET - 999, BUDGET):
        obs_next, term, next_obs = row[s + 1][:n_obs], row[s][n_obs + 3], row[s][n_obs + 4:]
        if s in ends:
            assert term == float(ends[s]["collision"])                   # truncation is not terminal
            assert not np.array_equal(next_obs, obs_next)               # the reset obs is not the successor
        else:
            assert term == 0 and np.array_equal(next_obs, obs_next)
        assert np.all(np.abs(row[s][n_obs:n_obs + 2]) <= 1.0)          # the action, in its box


def test_same_seed_same_logs(sac_runs):
    assert_same_run(sac_runs["again"], sac_runs["adaptive"])
    assert without_sps(sac_runs["again"] / "evals.csv") == without_sps(sac_runs["adaptive"] / "evals.csv")


def test_resume_equals_uninterrupted(sac_runs):
    """A finished 1100-step run (past the meeting point), extended by --resume --total-steps 1500."""
    run_dir = sac_runs["part"]
    final_path = run_dir / "final.json"
    assert final_path.exists() and json.loads(final_path.read_text())["total_steps"] == 1100
    assert json.loads((run_dir / "args.json").read_text())["total_steps"] == 1100
    p = run("--resume", "--run-dir", str(run_dir), "--total-steps", str(BUDGET), "--no-progress")
    assert p.returncode == 0, p.stderr
    assert json.loads((run_dir / "args.json").read_text())["total_steps"] == BUDGET
    assert_same_run(run_dir, sac_runs["adaptive"])
    evals = without_sps(run_dir / "evals.csv")  # the 1100-step run's last evaluation stays, the rest as unbroken
    assert [r for r in evals if r["global_step"] != "1100"] == without_sps(sac_runs["adaptive"] / "evals.csv")
    assert [r["episode"] for r in evals if r["global_step"] == "1100"] == ["0", "1"]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    def run_folder(argv):
        return sac_adg.open_run(sac_adg.parse_args(argv))

    return interrupt_and_resume(tmp_path_factory.mktemp("signals"), "sac_adg.py",
                                [*ADAPTIVE, "--total-steps", str(BUDGET)], BUDGET, run_folder,
                                (("99999,99" + ",0" * 12 + "\n") * 20000, "99999,1.0,1,0,0,0\n" * 20000))


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_checkpoints_then_resume_equals_uninterrupted(sig, code, interrupted, sac_runs):
    """Stopped right after the first logged row, wherever it then is: exit 128 + signal, one line, a
    checkpoint that matches the logs, no final.json; --resume (SIGINT: --total-steps 1500, SIGTERM:
    none, keeping the run's 1500) equals the unbroken run, rows logged after the checkpoint dropped."""
    info = interrupted[sig]
    assert info["returncode"] == code, info["stderr"]
    lines = info["stderr"].strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted:") and "--resume" in lines[0], info["stderr"]
    assert lines[0].endswith(f"continue with: python sac_adg.py --resume --run-dir {info['dir']}"), lines[0]
    assert info["checkpoint"] and not info["final"]
    ckpt = info["ckpt"]
    state = ckpt["state"]
    assert 500 + 25 <= state["global_step"] <= BUDGET and state["update"] == state["global_step"] - 500
    assert len(info["rows"]) == state["update"] // 25 >= 1
    assert {n: ckpt["log_sizes"][n] for n in info["sizes"]} == info["sizes"]  # evals.csv's too: see the Ctrl-C test
    assert f"step {state['global_step']} " in lines[0]
    if sig == signal.SIGTERM:
        assert info["budget_kept"] == BUDGET
    assert_same_run(info["dir"], sac_runs["adaptive"])
    assert without_sps(info["dir"] / "evals.csv") == without_sps(sac_runs["adaptive"] / "evals.csv")
    args = json.loads((info["dir"] / "args.json").read_text())
    assert args["total_steps"] == BUDGET


# ---- greedy evaluation ----------------------------------------------------------------------------
@pytest.mark.parametrize("env_id,limit", [("PlanarArm-v0", None), ("PlanarArmContinuing-v0", 60)])
def test_evals_leave_training_unchanged(env_id, limit, tmp_path):
    """One seed with and without evaluations: the same logs, and at the end the same random states
    (torch's, the loop's generator, the training env's), replay memory and nets."""
    kw = dict(env_id=env_id, max_episode_steps=limit, total_steps=300, eval_episodes=2)
    tiny_sac(tmp_path / "none", eval_every=0, **kw)
    tiny_sac(tmp_path / "evals", eval_every=50, **kw)
    assert_same_run(tmp_path / "evals", tmp_path / "none")
    assert rows(tmp_path / "none" / "evals.csv") == [] and len(rows(tmp_path / "evals" / "evals.csv")) == 6 * 2
    a, b = (torch.load(tmp_path / d / "checkpoint.pt", weights_only=False) for d in ("none", "evals"))
    assert torch.equal(a["torch_rng"], b["torch_rng"]) and np.array_equal(a["state"]["replay"], b["state"]["replay"])
    assert a["state"]["np_rng"].bit_generator.state == b["state"]["np_rng"].bit_generator.state
    envs = [pickle.loads(ck["env"]).unwrapped for ck in (a, b)]
    assert envs[0].np_random.bit_generator.state == envs[1].np_random.bit_generator.state
    assert all(torch.equal(a[net][k], b[net][k]) for net in ("actor", "qf", "vf", "vf_target") for k in a[net])


def test_evals_csv_steps_episodes_and_caps(sac_runs, tmp_path):
    """K rows (episodes 0..K-1) every --eval-every steps and at the end; the cap is the smaller of
    --eval-max-steps and the time limit, and an episode it cuts short is `capped`, one that ends
    (episodic arm: goal or collision; continuing arm: collision) is not."""
    tiny_sac(tmp_path / "cap", total_steps=230, eval_every=100, eval_episodes=3, eval_max_steps=15)
    runs = {"cap": (tmp_path / "cap", [100, 200, 230], 3, 15), "adaptive": (sac_runs["adaptive"], range(250, 1501, 250),
            2, 100), "cont": (sac_runs["cont"], [500, 1000, 1500], 3, 40)}  # (run, steps, K, cap): 100, 60 the limits
    for name, (run_dir, steps, k, cap) in runs.items():
        evals = rows(run_dir / "evals.csv")
        assert [(int(r["global_step"]), int(r["episode"])) for r in evals] == [(s, i) for s in steps for i in range(k)]
        for r in evals:
            ended = r["collision"] == "1" or (name != "cont" and r["goal_reached"] == "1")
            assert r["capped"] == str(not ended) and (int(r["length"]) == cap if r["capped"] == "True"
                                                      else 0 < int(r["length"]) <= cap), (name, r)
        cpu = [float(r["train_cpu_s"]) for r in evals]
        assert cpu == sorted(cpu) and cpu[-1] > 0
    assert any(r["capped"] == "True" for r in rows(tmp_path / "cap" / "evals.csv"))


def test_evaluate_is_greedy_seeded_apart_and_draws_no_training_random_numbers():
    args = sac_adg.Args(eval_episodes=3, eval_max_steps=30)
    env = sac_adg.make_env(args)
    torch.manual_seed(0)
    actor = Actor(env.observation_space.shape[0], env.action_space.shape[0], [16], env.action_space.low,
                  env.action_space.high)
    torch_state, np_state = torch.get_rng_state(), np.random.get_state()[1].copy()
    first, summary = sac_adg.evaluate(actor, args)
    assert torch.equal(torch.get_rng_state(), torch_state) and np.array_equal(np.random.get_state()[1], np_state)
    assert sac_adg.evaluate(actor, args) == (first, summary) and len(first) == 3
    assert [r["episode"] for r in first] == [0, 1, 2] and list(first[0]) == sac_adg.LOG_COLUMNS["evals"][1:-1]
    assert len({tuple(r.values())[1:] for r in first}) > 1
    success = np.mean([r["goal_reached"] for r in first])
    assert summary == f"success {success:.2f}, {np.mean([r['paths'] for r in first]):.2f} paths per episode"
    env.close()
    env = sac_adg.make_env(sac_adg.Args(max_episode_steps=30))
    obs, _ = env.reset(seed=args.seed + sac_adg.EVAL_SEED + 2)  # episode 2 by hand: the tanh of the mean action
    ret, length, done = 0.0, 0, False
    while not done:
        with torch.no_grad():
            mean, _ = actor.dist(torch.as_tensor(obs)[None])
        obs, reward, terminated, truncated, _ = env.step((torch.tanh(mean) * actor.scale + actor.bias)[0].numpy())
        ret, length, done = ret + reward, length + 1, terminated or truncated
    assert (first[2]["episode"], first[2]["episode_return"]) == (2, f"{ret:.6g}")
    assert (first[2]["length"], first[2]["capped"]) == (length, truncated and not terminated)


def test_ctrl_c_in_an_evaluation_then_resume_keeps_evals_exact(tmp_path, monkeypatch, capsys):
    """Ctrl-C while the evaluation at step 150 runs: the run stops after that step with the evaluation
    in its checkpoint; rows a kill would leave after it are appended to every log; the resume cuts
    them off and evals.csv equals the unbroken run's."""
    kw = dict(total_steps=300, eval_every=50, eval_episodes=2)
    tiny_sac(tmp_path / "full", **kw)
    real_evaluate = sac_adg.evaluate

    def evaluate(actor, args):
        if evaluate.calls == 2:  # the third evaluation
            os.kill(os.getpid(), signal.SIGINT)
        evaluate.calls += 1
        return real_evaluate(actor, args)

    evaluate.calls = 0
    monkeypatch.setattr(sac_adg, "evaluate", evaluate)
    with pytest.raises(SystemExit) as e:
        tiny_sac(tmp_path / "part", **kw)
    monkeypatch.undo()
    assert e.value.code == 130 and "interrupted: checkpoint at step 150 " in capsys.readouterr().err
    part = tmp_path / "part"
    assert [r["global_step"] for r in rows(part / "evals.csv")] == ["50", "50", "100", "100", "150", "150"]
    for name, line in (("evals", "99999,0,9,1,1,9,9,True,9\n"), ("episodes", "99999,9,9,1,1,9\n"),
                       ("updates", "99999,99" + ",0" * 14 + "\n")):
        with open(part / f"{name}.csv", "a") as f:
            f.write(line * 500)
    assert sac_adg.main(["--resume", "--run-dir", str(part), "--no-progress"])["total_steps"] == 300
    assert_same_run(part, tmp_path / "full")
    assert without_sps(part / "evals.csv") == without_sps(tmp_path / "full" / "evals.csv")


def test_resume_refuses_a_flag_that_would_change_the_run(tmp_path, capsys):
    """--resume --q-lr 0.5 used to exit 0 with the flag ignored: it is refused, in one line naming the
    flags a resume may change; the run's own values (as grid.py passes them) are accepted."""
    run_dir = tmp_path / "run"
    tiny_sac(run_dir)
    logs = snapshot(run_dir)
    line = assert_one_line_error(capsys, ["--resume", "--run-dir", str(run_dir), "--q-lr", "0.5", "--total-steps",
                                          "200"], "--q-lr 0.5", main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert "--total-steps" in line and "--device" in line
    assert snapshot(run_dir) == logs
    final = sac_adg.main(["--resume", "--run-dir", str(run_dir), "--q-lr", "0.001", "--hidden", "16",
                          "--total-steps", "200", "--no-progress"])
    assert final["total_steps"] == 200


def test_resume_of_a_finished_run_needs_a_larger_budget(tmp_path, capsys):
    """A finished 150-step run resumed with no --total-steps, or one at or below 150: refused in one
    line (not the default 60,000, not a silent no-op that rewrites args.json); the folder is left
    alone. A larger budget extends it."""
    run_dir = tmp_path / "run"
    tiny_sac(run_dir)
    logs = snapshot(run_dir)
    for budget in ([], ["--total-steps", "150"], ["--total-steps", "100"]):
        assert_one_line_error(capsys, ["--resume", "--run-dir", str(run_dir), *budget], "already run 150 steps",
                              main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert snapshot(run_dir) == logs
    assert sac_adg.open_run(sac_adg.parse_args(["--resume", "--run-dir", str(run_dir), "--total-steps",
                                                "200"])).args.total_steps == 200

def test_signal_handlers_are_restored(tmp_path):
    def mine(signum, frame):
        pass

    old_int = signal.getsignal(signal.SIGINT)
    old_term = signal.signal(signal.SIGTERM, mine)
    try:
        before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
        tiny_sac(tmp_path / "run", total_steps=110)
        assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)


def test_existing_run_needs_resume(sac_runs, capsys):
    before = snapshot(sac_runs["adaptive"])
    assert_one_line_error(capsys, [*ADAPTIVE, "--run-dir", str(sac_runs["adaptive"])], "--resume",
                          main=sac_adg.main, prefix="sac_adg.py: error: ")
    assert snapshot(sac_runs["adaptive"]) == before


def test_play_writes_png_and_gif(sac_runs, tmp_path):
    run_dir = tmp_path / "play"
    shutil.copytree(sac_runs["adaptive"], run_dir)  # play.py writes beside the checkpoint
    p = subprocess.run([sys.executable, "play.py", str(run_dir / "checkpoint.pt"), "--episodes", "1"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert (run_dir / "play.png").stat().st_size > 1000 and (run_dir / "play.gif").stat().st_size > 1000


# ---- learning checks (slow) ------------------------------------------------------------------
def learning_summary(run_dir):
    """final.json, and the goal-reached ratio over the last 100 episodes."""
    final = json.loads((run_dir / "final.json").read_text())
    goals = [int(r["goal_reached"]) for r in rows(run_dir / "episodes.csv")[-100:]]
    return final, float(np.mean(goals))


@pytest.mark.slow
def test_fixed_098_learns_the_episodic_arm_with_goals_anywhere(tmp_path):
    """The default learner (hindsight copies, workspace observation) at gamma = 0.98 on the
    paper's goals: greedy success on 50 evaluation episodes at 40k steps reaches half of the
    episodic goal of 0.85 (on the beta = 0.8 scale the issue 37 search's seed 1 scored 0.94 at 25k
    and 0.98 at 50k; the straight line 0.38 on its evaluation episodes)."""
    p = run("--gamma", "0.98", "--seed", "1", "--env-id", "PlanarArm-v0", "--no-progress", "--run-dir",
            str(tmp_path / "f"), "--total-steps", "40000", "--eval-every", "40000",
            "--eval-episodes", "50", timeout=4 * 3600)
    assert p.returncode == 0, p.stderr
    evals = rows(tmp_path / "f" / "evals.csv")
    success = np.mean([int(r["goal_reached"]) for r in evals])
    assert len(evals) == 50 and success >= 0.85 / 2, success


@pytest.mark.slow
def test_fixed_099_reaches_half_the_continuing_goal(tmp_path):
    """The default learner at gamma = 0.99, seed 1, on the continuing arm: its eval score at 150k
    steps (the mean of its evaluations in the last 20%: 125k and 150k, 10 whole episodes each)
    reaches half of issue 37's goal, 12.5% of the grid planner's paths on the same evaluation
    episodes (the planner's committed row, figures/references.py; the issue 37 search's run of
    this command, fix_nocut_a0015, scored 49.2 there, the planner 252.4)."""
    planner_log = (ROOT / "figures" / "data" / "search37_arm_continuing" / "references"
                   / "grid_planner__s1.csv")
    planner = np.mean([int(r["paths"]) for r in rows(planner_log)])
    p = run("--gamma", "0.99", "--seed", "1", "--env-id", "PlanarArmContinuing-v0", "--no-progress",
            "--run-dir", str(tmp_path / "c"), "--total-steps", "150000", "--eval-every", "25000",
            "--eval-episodes", "10", "--eval-max-steps", "5000", timeout=4 * 3600)
    assert p.returncode == 0, p.stderr
    evals = rows(tmp_path / "c" / "evals.csv")
    last = [int(r["paths"]) for r in evals if int(r["global_step"]) > 0.8 * 150_000]
    assert len(last) == 20 and np.mean(last) >= 0.125 * planner, (np.mean(last), planner)


@pytest.mark.slow
def test_adaptive_meets_on_the_episodic_arm(tmp_path):
    p = run("--gamma", "adaptive", "--seed", "1", "--env-id", "PlanarArm-v0", "--no-progress", "--run-dir",
            str(tmp_path / "a"), "--total-steps", "20000", timeout=4 * 3600)
    assert p.returncode == 0, p.stderr
    final = json.loads((tmp_path / "a" / "final.json").read_text())
    ups = rows(tmp_path / "a" / "updates.csv")
    assert final["met_step"] is not None and 0.5 < final["gamma1"] == final["gamma2"] < 0.99, final
    assert all(float(r["gamma1"]) <= float(r["gamma2"]) for r in ups)


# ---- options of the arm-learner search --------------------------------------------------------
def test_gradient_steps_per_env_step(tmp_path):
    """--gradient-steps 3: three gradient steps (updates) per env step after learning starts, and
    updates.csv's rows every --adapt-every of them."""
    final = tiny_sac(tmp_path / "run", gradient_steps=3)
    assert final["updates"] == 3 * (150 - 100)
    assert [int(r["update"]) for r in rows(tmp_path / "run" / "updates.csv")] == list(range(25, 151, 25))


def test_autotune_alpha_moves_alpha_and_the_default_keeps_it(tmp_path):
    tiny_sac(tmp_path / "tuned", autotune_alpha=True, alpha=0.1)
    tiny_sac(tmp_path / "fixed", alpha=0.1)
    tuned, fixed = (torch.load(tmp_path / d / "checkpoint.pt", weights_only=False) for d in ("tuned", "fixed"))
    assert "temperature" not in fixed and "temperature_optimizer" not in fixed
    assert tuned["temperature"]["log_alpha"].item() != pytest.approx(math.log(0.1), abs=1e-4)
    assert "temperature_optimizer" in tuned


def test_evaluation_episodes_are_not_cut_at_the_training_time_limit(tmp_path):
    """--max-episode-steps is training's limit (bootstrapped); evaluation episodes run to
    --eval-max-steps (here 50 on the continuing arm)."""
    tiny_sac(tmp_path / "run", env_id="PlanarArmContinuing-v0", max_episode_steps=20, eval_every=150,
             eval_episodes=3, eval_max_steps=50)
    assert max(int(r["length"]) for r in rows(tmp_path / "run" / "episodes.csv")) <= 20
    evals = rows(tmp_path / "run" / "evals.csv")
    assert any(int(r["length"]) > 20 for r in evals) and max(int(r["length"]) for r in evals) <= 50


# ---- --her-relabels: hindsight copies of the arm's transitions ------------------------------------
def walk(mode, actions, seed=0):
    """A segment of (q, a, q', collision) from an arm env stepped with `actions`, and its goal."""
    import arm_env
    env = arm_env.ArmEnv(mode=mode)
    env.reset(seed=seed)
    goal = env.q_goal
    segment = []
    for action in actions:
        pose = env.q
        _obs, _reward, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        segment.append((pose, np.asarray(action, np.float32), env.q, info["collision"]))
        if terminated or truncated or info["goal_reached"]:
            break
    return env, segment, goal


def split_row(row, n_obs, n_act=2):
    """obs, action, reward, terminated, next_obs of a replay row."""
    return np.split(row, np.cumsum([n_obs, n_act, 1, 1]))


def pose_and_goal(obs, n_links=2):
    """q and q_goal back from an observation [cos q, sin q, (q_goal - q) / pi, ...]."""
    q = np.arctan2(obs[n_links:2 * n_links].astype(np.float64), obs[:n_links].astype(np.float64))
    return q, q + np.pi * obs[2 * n_links:3 * n_links].astype(np.float64)


def hindsight_rows(segment, arm, relabels, rng, goal_rng, arrival_goal="drawn", sent_goal=None):
    """The copies HindsightCopies makes of a finished segment, its goals drawn from goal_rng."""
    hindsight = sac_adg.HindsightCopies(relabels, arrival_goal, seed=0)
    hindsight.goal_rng = goal_rng
    return hindsight.copies(segment, arm, rng, sent_goal)


def assert_drawn_as_the_env_draws(env, q, goal):
    """The env's goal rule (arm_env.ArmEnv, Starting State): free, at least 4 beta from q."""
    assert not env.collides(goal)
    assert np.linalg.norm(goal - q) >= env.min_goal_distance - 1e-5
    assert np.all(np.abs(goal) <= np.pi + 1e-6)


@pytest.mark.parametrize("mode", ["episodic", "continuing"])
@pytest.mark.parametrize("actions", [[[1.0, -0.5]] * 12, [[0.3, 1.0]] * 40])
def test_hindsight_rows_take_later_free_poses_as_goals_and_the_envs_rewards(mode, actions):
    env, segment, goal = walk(mode, actions)
    n_obs = env.observation_space.shape[0]
    relabels = 3
    copies = hindsight_rows(segment, env, relabels, np.random.default_rng(0),
                                    np.random.default_rng(1))
    assert len(copies) == relabels * len(segment)
    reached_last = 0
    for index, row in enumerate(copies):
        t = index // relabels
        pose, action, pose_next, collision = segment[t]
        obs, act, reward, terminated, next_obs = split_row(row, n_obs)
        new_goal = pose + obs[4:6].astype(np.float64) * np.pi
        assert not env.collides(new_goal)  # never a colliding pose
        if collision:  # the colliding step: a goal as the env draws one from its start
            assert_drawn_as_the_env_draws(env, pose, new_goal)
        else:  # one of the free poses reached at t or later
            later = [np.abs(new_goal - segment[f][2]).max() < 1e-5 for f in range(t, len(segment))
                     if not segment[f][3]]
            assert any(later)
        assert np.allclose(obs, env.observe(pose, new_goal), atol=1e-6)
        assert np.array_equal(act, action)
        reached = env.reaches(pose_next, new_goal)
        next_pose, next_goal = pose_and_goal(next_obs)
        assert np.allclose(next_pose, pose_next, atol=1e-5)
        if collision:
            assert reward[0] == -env.collision_penalty and terminated[0] == 1
        elif reached:
            reached_last += t == len(segment) - 1
            assert reward[0] in (1.0, 2.0, 3.0)
            assert terminated[0] == (mode == "episodic")
        else:
            assert reward[0] == 0.0 and terminated[0] == 0
        if reached and mode == "continuing" and not collision:
            # the env draws the next goal from the arrival pose: free, at least 4 beta away
            assert_drawn_as_the_env_draws(env, pose_next, next_goal)
        else:
            assert np.allclose(next_goal, new_goal, atol=1e-5)
    if not segment[-1][3]:  # the last step's copies can only take its own next pose: reached
        assert reached_last == relabels


def test_continuing_arrivals_real_and_relabelled_are_followed_by_goals_the_env_could_draw():
    """Replays continuing segments as train() cuts them (straight-line steps, so many arrive and
    some collide) and checks every stored row: an arrival's next goal is drawn by the env's rule,
    any other row keeps its goal; the goal draws leave np_rng's stream as it was."""
    import arm_env
    import arm_reference
    env = arm_env.ArmEnv(mode="continuing", max_episode_steps=400)
    controller = arm_reference.StraightLine(env)
    n_obs = env.observation_space.shape[0]
    rng = np.random.default_rng(0)
    twin_rng = np.random.default_rng(0)  # the same stream, with other goal draws
    rows = []
    arrivals = {"real": 0, "relabelled": 0}
    for episode in range(48):
        obs = env.reset(seed=episode)[0]
        segment = []
        done = False
        while not done:
            pose = env.q
            action = controller.act(obs) + 0.3 * rng.standard_normal(2).astype(np.float32)
            action = np.clip(action, -1, 1)
            next_obs, reward, terminated, truncated, info = env.step(action)
            rows.append(("real", sac_adg.replay_row(obs, action, reward, terminated, next_obs)))
            segment.append((pose, action, env.q, info["collision"]))
            done = terminated or truncated
            if done or info["goal_reached"]:
                state = rng.bit_generator.state
                copies = hindsight_rows(segment, env, 4, rng, np.random.default_rng(1))
                twin_rng.bit_generator.state = state
                hindsight_rows(segment, env, 4, twin_rng, np.random.default_rng(99))
                assert rng.bit_generator.state == twin_rng.bit_generator.state
                rows += [("relabelled", row) for row in copies]
                segment = []
            obs = next_obs
    for kind, row in rows:
        obs, _act, reward, terminated, next_obs = split_row(row, n_obs)
        _pose, goal = pose_and_goal(obs)
        next_pose, next_goal = pose_and_goal(next_obs)
        if reward[0] > 0:
            assert terminated[0] == 0
            assert_drawn_as_the_env_draws(env, next_pose, next_goal)
            arrivals[kind] += 1
        else:
            assert np.allclose(next_goal, goal, atol=1e-5)
    assert arrivals["real"] >= 15 and arrivals["relabelled"] >= 100, arrivals


def test_hindsight_step_is_the_env_step_and_copies_each_segment_at_its_end():
    """HindsightCopies.step, as the loop calls it: the env step's own results; the segment's steps
    recorded until it ends (an arrival, a collision, the time limit), then its copies, the rows
    copies() makes of the same segment with the same generators; nothing in between."""
    import arm_env
    import arm_reference
    env, twin = (arm_env.ArmEnv(mode="continuing", max_episode_steps=80) for _ in range(2))
    controller = arm_reference.StraightLine(twin)  # toward the goal, so that some steps arrive
    hindsight = sac_adg.HindsightCopies(2, "drawn", seed=4)
    rng, twin_rng = np.random.default_rng(0), np.random.default_rng(0)
    twin_goal_rng = np.random.default_rng([4, sac_adg.HINDSIGHT_GOAL_STREAM])
    actions = np.random.default_rng(5)
    ends = []
    for episode in range(6):
        env.reset(seed=episode)
        obs = twin.reset(seed=episode)[0]
        segment = []
        done = False
        while not done:
            action = controller.act(obs) + 0.3 * actions.standard_normal(2).astype(np.float32)
            action = np.clip(action, -1, 1)
            pose = twin.q
            obs, reward, terminated, truncated, info = twin.step(action)
            segment.append((pose, action, twin.q, info["collision"]))
            *result, copies = hindsight.step(env, action, rng)
            assert np.array_equal(result[0], obs) and result[1:] == [reward, terminated, truncated, info]
            done = terminated or truncated
            if done or info["goal_reached"]:
                expected = hindsight_rows(segment, twin, 2, twin_rng, twin_goal_rng)
                assert len(copies) == 2 * len(segment) == len(expected)
                assert all(np.array_equal(a, b) for a, b in zip(copies, expected))
                assert hindsight.segment == []
                ends.append(info["collision"])
                segment = []
            else:
                assert copies == [] and len(hindsight.segment) == len(segment)
    assert len(ends) > 6 and any(ends) and not all(ends)  # arrivals and collisions among them
    plain = sac_adg.HindsightCopies(0, "drawn", seed=4)  # no copies: the env step alone
    pendulum = gym.make("Pendulum-v1")
    pendulum.reset(seed=0)
    assert plain.step(pendulum, np.zeros(1, np.float32), rng)[-1] == [] and plain.segment == []


def test_sent_arrival_goal_makes_the_copies_before_issue_37():
    """--her-arrival-goal sent: goals from any later pose (a colliding one too) and an arrival
    followed by the goal the arm was sent to, as the copies of the committed runs before."""
    env, segment, goal = walk("continuing", [[0.3, 1.0]] * 40)
    n_obs = env.observation_space.shape[0]
    copies = hindsight_rows(segment, env, 3, np.random.default_rng(0),
                                    np.random.default_rng(1), "sent", goal)
    rng = np.random.default_rng(0)
    for index, row in enumerate(copies):
        t = index // 3
        pose, _action, pose_next, collision = segment[t]
        later = rng.integers(t, len(segment))
        new_goal = segment[later][2]
        reached = env.reaches(pose_next, new_goal)
        if not collision and reached:
            rng.integers(1, 4)  # the goal reward's draw
        obs, _act, _reward, _terminated, next_obs = split_row(row, n_obs)
        assert np.allclose(obs, env.observe(pose, new_goal), atol=1e-6)
        next_goal = new_goal
        if reached:  # the old copies: also after a collision (masked in Eq. 20's target)
            next_goal = goal
        assert np.allclose(next_obs, env.observe(pose_next, next_goal), atol=1e-5)


def test_runs_made_before_issue_37_are_stated_with_their_copies_and_scale():
    today = vars(sac_adg.parse_args(["--env-id", "PlanarArmContinuing-v0"]))
    assert run_folder.sac_args_as_today(today) == today
    before = {k: v for k, v in today.items() if k != "her_arrival_goal"}
    stated = run_folder.sac_args_as_today(before)
    assert stated["her_arrival_goal"] == "sent"
    assert json.loads(stated["env_kwargs"]) == {"beta": 0.15, "noise_std": 0.03,
                                                "swept_check": False}
    kept = run_folder.sac_args_as_today({**before, "env_kwargs": '{"beta": 0.5}'})
    assert json.loads(kept["env_kwargs"])["beta"] == 0.5  # what a run spelt out stays


def test_her_run_stores_the_copies_and_the_papers_replay_none(tmp_path):
    tiny_sac(tmp_path / "her", her_relabels=2)
    tiny_sac(tmp_path / "plain", her_relabels=0)
    her_ckpt, plain_ckpt = (torch.load(tmp_path / d / "checkpoint.pt", weights_only=False) for d in ("her", "plain"))
    her, plain = her_ckpt["state"], plain_ckpt["state"]
    assert plain["stored"] == 150 and not plain["replay"][150:].any() and plain_ckpt["hindsight"]["segment"] == []
    open_segment = len(her_ckpt["hindsight"]["segment"])
    assert open_segment > 0  # the episode in progress: its copies come at its segment's end
    assert her["stored"] == 150 + 2 * (150 - open_segment)  # every closed segment's copies
    assert her["replay"][:her["stored"]].any(1).all()


def test_continuing_hindsight_run_resumes_as_uninterrupted(tmp_path):
    """The copies' own goal stream (goal_rng) is saved and restored with the checkpoint: a
    continuing run with copies, stopped and resumed, logs what an unbroken one does."""
    kw = dict(env_id="PlanarArmContinuing-v0", her_relabels=2, max_episode_steps=60,
              env_kwargs='{"beta": 0.8, "noise_std": 0.16}', eval_every=0)
    tiny_sac(tmp_path / "whole", **{**kw, "total_steps": 400})
    tiny_sac(tmp_path / "part", **{**kw, "total_steps": 250})
    tiny_sac(tmp_path / "part", **{**kw, "total_steps": 400, "resume": True})
    assert_same_run(tmp_path / "part", tmp_path / "whole")
    saved = torch.load(tmp_path / "whole" / "checkpoint.pt", weights_only=False)["hindsight"]
    fresh = np.random.default_rng([1, sac_adg.HINDSIGHT_GOAL_STREAM])
    assert saved["goal_rng"].bit_generator.state != fresh.bit_generator.state  # it drew goals
    episodes = rows(tmp_path / "whole" / "episodes.csv")
    assert sum(int(r["paths"]) for r in episodes) > 0  # arrivals, whose copies drew next goals


def test_hindsight_copies_default_to_4_on_the_arm_and_0_elsewhere():
    assert sac_adg.hindsight_copies(sac_adg.Args()) == 4
    assert sac_adg.hindsight_copies(sac_adg.Args(env_id="PlanarArmContinuing-v0")) == 4
    assert sac_adg.hindsight_copies(sac_adg.Args(env_id="Pendulum-v1")) == 0
    assert sac_adg.hindsight_copies(sac_adg.Args(her_relabels=0)) == 0
