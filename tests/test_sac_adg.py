"""Tests of sac_adg.py: the discount rules against hand computation, the Q target at episode edges,
the networks' bookkeeping, and smoke runs as a user types them (subprocess, tiny budgets).
The learning checks at the end are `slow` (minutes; run with `python -m pytest -m slow`)."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

import sac_adg
from sac_adg import Actor, Critics, adapt_discounts, correction, increase_discount, soft_q_target

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# small nets and batches keep each smoke run to a few seconds; the code path is the default one
TINY = ["--learning-starts", "500", "--adapt-every", "25", "--hidden", "32", "--batch-size", "64", "--no-progress",
        "--total-steps", "1500"]
# a large step size c makes gamma1 and gamma2 meet within the tiny budget
ADAPTIVE = ["--gamma", "adaptive", "--seed", "3", "--env-id", "PlanarArm-v0", "--c", "0.1", *TINY]


def run(*argv, timeout=300):
    return subprocess.run([sys.executable, "sac_adg.py", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def without_sps(path):
    """updates.csv minus its wall-clock column, which is the one thing that may differ."""
    return [{k: v for k, v in r.items() if k != "sps"} for r in rows(path)]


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
    ppo = pytest.importorskip("ppo_adg")
    rng = np.random.default_rng(0)
    for _ in range(2000):
        g1, g2 = sorted(rng.uniform(0.3, 1.0, 2).tolist())
        if rng.random() < 0.1:
            g2 = g1
        a1, a2 = rng.normal(size=2).tolist()
        if rng.random() < 0.1:
            a2 = a1
        sigma, c = float(rng.uniform(1, 5)), float(rng.uniform(0.001, 0.3))
        assert ppo.adapt_discounts(g1, g2, a1, a2, sigma, c) == adapt_discounts(g1, g2, a1, a2, sigma, c)
        d_prev = None if rng.random() < 0.1 else float(rng.uniform(0, 2))
        d = 0.0 if rng.random() < 0.05 else float(rng.uniform(0, 2))
        assert ppo.correction(d_prev, d) == correction(d_prev, d)
        assert ppo.increase_discount(g1) == increase_discount(g1)
        assert ppo.increase_discount(g1, final=g2) == increase_discount(g1, final=g2)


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


def test_stacked_critics_are_independent_and_drop_to_set_one():
    torch.manual_seed(0)
    qf = Critics(2, 5, 16)
    x = torch.randn(7, 5)
    out = qf(x)
    assert out.shape == (2, 7)
    ref = torch.relu(torch.relu(x @ qf.weights[0][0] + qf.biases[0][0]) @ qf.weights[1][0] + qf.biases[1][0])
    assert torch.allclose(out[0], (ref @ qf.weights[2][0] + qf.biases[2][0]).squeeze(-1), atol=1e-6)
    out[1].sum().backward()                                   # set 2's loss leaves set 1 alone
    assert all(p.grad[0].abs().sum() == 0 and p.grad[1].abs().sum() > 0 for p in qf.parameters())
    opt = torch.optim.Adam(qf.parameters(), fused=True)
    opt.step()
    sac_adg.drop_second_set([qf], opt)
    assert qf(x).shape == (1, 7) and torch.equal(qf(x)[0], qf(x)[0])
    assert all(p.shape[0] == 1 and opt.state[p]["exp_avg"].shape == p.shape for p in qf.parameters())
    assert [p for g in opt.param_groups for p in g["params"]] == list(qf.parameters())
    qf(x).sum().backward()
    opt.step()                                                # Adam still runs on the sliced state


def test_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    low, high = np.array([-2.0, -1.0], np.float32), np.array([2.0, 1.0], np.float32)
    actor = Actor(3, 2, 16, low, high)
    obs = torch.randn(64, 3)
    action, logp, mean, log_std = actor.sample(obs)
    assert torch.all(action.abs() <= torch.tensor(high))
    u = torch.atanh(((action - actor.bias) / actor.scale).clamp(-1 + 1e-6, 1 - 1e-6))
    ref = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u)
           - torch.log(actor.scale * (1 - torch.tanh(u) ** 2))).sum(-1)
    assert torch.allclose(logp, ref, atol=1e-3)
    assert torch.allclose(actor.log_prob(mean, log_std, action=action), logp, atol=1e-2)


# ---- command line ----------------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["1.5", "0", "1", "foo", "nan"])
def test_bad_gamma_is_one_argparse_error(bad, capsys):
    with pytest.raises(SystemExit) as e:
        sac_adg.main(["--gamma", bad])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and "--gamma" in err[0] and bad in err[0]


def test_bad_gamma_from_the_shell():
    p = run("--gamma", "1.5", "--seed", "1")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "error:" in p.stderr


@pytest.mark.parametrize("flags", [["--n-links", "0"], ["--beta", "-0.1"], ["--noise-std", "-1"],
                                   ["--collision-penalty", "-2"], ["--max-episode-steps", "0"]])
def test_bad_env_arguments_are_one_line_errors(flags, tmp_path, capsys):
    pytest.importorskip("arm_env")
    with pytest.raises(SystemExit) as e:
        sac_adg.main(["--gamma", "0.9", "--run-dir", str(tmp_path / "r"), *flags])
    assert e.value.code == 2
    assert "error: cannot make env" in capsys.readouterr().err.strip().splitlines()[-1]


def test_other_bad_arguments(tmp_path, capsys):
    for argv in (["--total-steps", "0"], ["--tau", "0"], ["--env-id", "NoSuchEnv-v9"],
                 ["--env-id", "CartPole-v1"], ["--env-id", "Pendulum-v1", "--n-links", "3"]):
        with pytest.raises(SystemExit) as e:
            sac_adg.main(["--gamma", "0.9", "--run-dir", str(tmp_path / "r"), *argv])
        assert e.value.code == 2, argv
    assert "Traceback" not in capsys.readouterr().err


# ---- smoke runs (subprocess, as typed by a user) ---------------------------------------------------
@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    pytest.importorskip("arm_env")
    run_dir = tmp_path_factory.mktemp("sac") / "adaptive"
    p = run(*ADAPTIVE, "--run-dir", str(run_dir))
    assert p.returncode == 0, p.stderr
    return run_dir


def check_logs(run_dir, mode):
    eps, ups = rows(run_dir / "episodes.csv"), rows(run_dir / "updates.csv")
    for name, cols in (("episodes.csv", sac_adg.EPISODE_COLS), ("updates.csv", sac_adg.UPDATE_COLS)):
        assert (run_dir / name).read_text().splitlines()[0] == ",".join(cols)
    assert len(ups) == (1500 - 500) // 25
    assert all(float(r["gamma1"]) <= float(r["gamma2"]) for r in ups)
    assert all(r["goal_reached"] in "01" and r["collision"] in "01" and int(r["paths"]) >= 0 for r in eps)
    final = json.loads((run_dir / "final.json").read_text())
    assert final["total_steps"] == 1500 and final["episodes"] == min(len(eps), 100)
    assert json.loads((run_dir / "args.json").read_text())["gamma"] == mode
    if mode != "adaptive":
        assert all(r["gamma1"] == r["gamma2"] and r["adv2_mean"] == r["q_loss2"] == "" for r in ups)
    return eps, ups, final


def test_adaptive_smoke_meets_and_drops_set_two(adaptive_run):
    eps, ups, final = check_logs(adaptive_run, "adaptive")
    assert len(eps) > 5
    g1, g2 = [float(r["gamma1"]) for r in ups], [float(r["gamma2"]) for r in ups]
    assert np.all(np.diff(g1) >= 0) and np.all(np.diff(g2) <= 0)       # gamma1 only rises, gamma2 only falls
    assert final["met_step"] is not None and final["gamma1"] == final["gamma2"]
    before = [r for r in ups if int(r["global_step"]) < final["met_step"]]
    after = [r for r in ups if int(r["global_step"]) > final["met_step"]]
    assert before and after and all(r["q_loss2"] != "" for r in before)
    assert all(r["q_loss2"] == r["v_loss2"] == r["adv2_mean"] == "" and r["gamma1"] == r["gamma2"] for r in after)


@pytest.mark.parametrize("gamma,env_id", [("0.9", "PlanarArm-v0"), ("increasing", "PlanarArmContinuing-v0")])
def test_fixed_and_increasing_smoke(gamma, env_id, tmp_path):
    pytest.importorskip("arm_env")
    extra = ["--no-twin-q"] if gamma == "0.9" else []                 # the paper-literal one-Q-per-set path
    p = run("--gamma", gamma, "--seed", "1", "--env-id", env_id, *TINY, *extra, "--runs-root", str(tmp_path))
    assert p.returncode == 0, p.stderr
    mode = "fixed0.9" if gamma == "0.9" else gamma
    eps, ups, final = check_logs(tmp_path / f"{env_id}__{mode}__s1", float(gamma) if gamma == "0.9" else gamma)
    if gamma == "increasing":                                           # Eq. 23 once per interval
        g = [float(r["gamma1"]) for r in ups]
        assert g[0] == pytest.approx(0.51) and g[1] == pytest.approx(1 - 0.98 * 0.49)


def test_continuing_adaptive_smoke_and_bootstrap_rows(tmp_path):
    """Continuing arm with a short time limit: the buffer holds `terminated` only for collisions,
    and a truncated step's next_obs is the true final observation, not the reset one."""
    pytest.importorskip("arm_env")
    run_dir = tmp_path / "cont"
    p = run("--gamma", "adaptive", "--seed", "2", "--env-id", "PlanarArmContinuing-v0", "--max-episode-steps",
            "60", *TINY, "--run-dir", str(run_dir))
    assert p.returncode == 0, p.stderr
    check_logs(run_dir, "adaptive")
    buf = torch.load(run_dir / "checkpoint.pt", weights_only=False)["buffer"]
    n_obs = (buf.shape[1] - 4) // 2                                       # obs | 2 actions | r | term | next
    obs, term, next_obs = buf[:, :n_obs], buf[:, n_obs + 3], buf[:, n_obs + 4:]
    ends = {int(r["global_step"]) - 1: r for r in rows(run_dir / "episodes.csv")}  # buffer row of each end
    assert any(r["collision"] == "0" for r in ends.values()) and any(r["collision"] == "1" for r in ends.values())
    for t in range(len(buf) - 1):
        if t in ends:
            assert term[t] == float(ends[t]["collision"])                # truncation is not terminal
            assert not np.array_equal(next_obs[t], obs[t + 1])          # reset obs is not the successor
        else:
            assert term[t] == 0 and np.array_equal(next_obs[t], obs[t + 1])


def test_same_seed_same_logs(adaptive_run, tmp_path):
    p = run(*ADAPTIVE, "--run-dir", str(tmp_path / "again"))
    assert p.returncode == 0, p.stderr
    assert rows(tmp_path / "again" / "episodes.csv") == rows(adaptive_run / "episodes.csv")
    assert without_sps(tmp_path / "again" / "updates.csv") == without_sps(adaptive_run / "updates.csv")


def test_resume_equals_uninterrupted(adaptive_run, tmp_path):
    """Stop after 1100 steps (past the meeting point), then --resume to 1500."""
    run_dir = tmp_path / "resumed"
    argv = [*ADAPTIVE, "--run-dir", str(run_dir)]
    assert run(*argv, "--total-steps", "1100").returncode == 0         # the last --total-steps wins
    assert not (run_dir / "final.json").exists() or json.loads((run_dir / "final.json").read_text())["total_steps"] == 1100
    assert run(*argv, "--resume").returncode == 0
    assert rows(run_dir / "episodes.csv") == rows(adaptive_run / "episodes.csv")
    assert without_sps(run_dir / "updates.csv") == without_sps(adaptive_run / "updates.csv")
    final, ref = (json.loads((d / "final.json").read_text()) for d in (run_dir, adaptive_run))
    assert {k: v for k, v in final.items() if k != "wall_time"} == {k: v for k, v in ref.items() if k != "wall_time"}


def test_ctrl_c_saves_and_resume_equals_uninterrupted(adaptive_run, tmp_path):
    run_dir = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "sac_adg.py", *ADAPTIVE, "--run-dir", str(run_dir)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(rows(run_dir / "updates.csv") if (run_dir / "updates.csv").exists() else []) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in out and not (run_dir / "final.json").exists() and (run_dir / "checkpoint.pt").exists()
    p = run(*ADAPTIVE, "--run-dir", str(run_dir), "--resume")
    assert p.returncode == 0, p.stderr
    assert rows(run_dir / "episodes.csv") == rows(adaptive_run / "episodes.csv")
    assert without_sps(run_dir / "updates.csv") == without_sps(adaptive_run / "updates.csv")


def test_existing_run_needs_resume(adaptive_run, capsys):
    with pytest.raises(SystemExit) as e:
        sac_adg.main([*ADAPTIVE, "--run-dir", str(adaptive_run)])
    assert e.value.code == 2 and "--resume" in capsys.readouterr().err


def test_play_writes_png_and_gif(adaptive_run):
    p = run("--play", str(adaptive_run / "checkpoint.pt"), "--play-episodes", "1")
    assert p.returncode == 0, p.stderr
    assert (adaptive_run / "play.png").stat().st_size > 1000 and (adaptive_run / "play.gif").stat().st_size > 1000


# ---- learning checks (slow) ------------------------------------------------------------------
@pytest.mark.slow
def test_fixed_098_learns_the_episodic_arm(tmp_path):
    pytest.importorskip("arm_env")
    p = run("--gamma", "0.98", "--seed", "1", "--env-id", "PlanarArm-v0", "--no-progress", "--run-dir",
            str(tmp_path / "f"), timeout=4 * 3600)
    assert p.returncode == 0, p.stderr
    final = json.loads((tmp_path / "f" / "final.json").read_text())
    assert final["episodes"] == 100 and final["success_ratio"] >= 0.8, final


@pytest.mark.slow
def test_adaptive_meets_on_the_episodic_arm(tmp_path):
    pytest.importorskip("arm_env")
    p = run("--gamma", "adaptive", "--seed", "1", "--env-id", "PlanarArm-v0", "--no-progress", "--run-dir",
            str(tmp_path / "a"), timeout=4 * 3600)
    assert p.returncode == 0, p.stderr
    final = json.loads((tmp_path / "a" / "final.json").read_text())
    ups = rows(tmp_path / "a" / "updates.csv")
    assert final["met_step"] is not None and 0.5 < final["gamma1"] == final["gamma2"] < 0.99, final
    assert all(float(r["gamma1"]) <= float(r["gamma2"]) for r in ups)
