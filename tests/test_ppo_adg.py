"""Tests of ppo_adg.py: the four equation functions by hand, a critic check, CLI smoke runs,
determinism and resume. Learning checks (CartPole solved, Tetris beats random) are marked slow."""
import csv
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import ppo_adg  # noqa: E402
from ppo_adg import adapt_discounts, advantages, correction, increase_discount  # noqa: E402

CARTPOLE = ["--env-id", "CartPole-v1", "--num-envs", "4", "--num-steps", "128", "--hidden", "32,32"]
TETRIS = ["--env-id", "Tetris-v0", "--num-envs", "16", "--num-steps", "32", "--hidden", "32,32"]


def run_cli(*args, check=True):
    proc = subprocess.run([sys.executable, str(ROOT / "ppo_adg.py"), *args, "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def run_many(*arg_lists):
    """Several CLI runs side by side (the machine has 2 cores; most of a short run is start-up)."""
    procs = [subprocess.Popen([sys.executable, str(ROOT / "ppo_adg.py"), *args, "--no-progress"], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for args in arg_lists]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def without_sps(rows):  # sps is wall-clock speed, the only column allowed to differ
    return [{k: v for k, v in row.items() if k != "sps"} for row in rows]


def assert_same_logs(dir_a, dir_b):
    assert read_csv(dir_a / "episodes.csv") == read_csv(dir_b / "episodes.csv")
    assert without_sps(read_csv(dir_a / "updates.csv")) == without_sps(read_csv(dir_b / "updates.csv"))


@pytest.fixture(scope="module")
def cartpole_runs(tmp_path_factory):
    """One short CLI run per mode, shared by the smoke, determinism and resume tests."""
    root = tmp_path_factory.mktemp("cartpole")
    specs = {"0.9": ["--gamma", "0.9"], "increasing": ["--gamma", "increasing"], "adaptive": ["--gamma", "adaptive"],
             "adaptive_again": ["--gamma", "adaptive"], "met": ["--gamma", "adaptive", "--adapt-step", "0.3"]}
    runs = {name: root / name for name in specs}
    run_many(*[[*CARTPOLE, *spec, "--total-steps", "3072", "--run-dir", str(runs[name])] for name, spec in specs.items()])
    return runs


# ---- Eq. 13 -----------------------------------------------------------------------------------
def test_correction_by_hand():
    assert correction(None, 5.0) == 1.0
    assert correction(3.0, 2.0) == pytest.approx(1.5)  # 1 + |3 - 2| / 2
    assert correction(1.0, 4.0) == pytest.approx(1.75)  # 1 + |1 - 4| / 4
    assert correction(2.0, 2.0) == 1.0
    assert isinstance(correction(3.0, 2.0), float)


@pytest.mark.parametrize("delta", [0.0, 1e-300, -0.0])
def test_correction_finite_as_delta_vanishes(delta):
    sigma = correction(1.0, delta)
    assert math.isfinite(sigma) and sigma > 1.0
    assert correction(0.0, delta) == 1.0


# ---- Eq. 12 -----------------------------------------------------------------------------------
def test_adapt_discounts_branches():
    # A(gamma1) < A(gamma2): gamma1 up by c / sigma
    assert adapt_discounts(0.5, 0.99, -1.0, 2.0, 2.0, 0.1) == pytest.approx((0.55, 0.99))
    # A(gamma1) > A(gamma2): gamma2 down by c / sigma
    assert adapt_discounts(0.5, 0.99, 2.0, -1.0, 4.0, 0.1) == pytest.approx((0.5, 0.965))
    # equal means, or already met: nothing
    assert adapt_discounts(0.5, 0.99, 1.0, 1.0, 1.0, 0.1) == (0.5, 0.99)
    assert adapt_discounts(0.7, 0.7, 0.0, 1.0, 1.0, 0.1) == (0.7, 0.7)
    assert adapt_discounts(0.7, 0.7, 1.0, 0.0, 1.0, 0.1) == (0.7, 0.7)


def test_adapt_discounts_meeting_clamp():
    assert adapt_discounts(0.95, 0.99, 0.0, 1.0, 1.0, 0.1) == (0.99, 0.99)  # would cross: stops at gamma2
    assert adapt_discounts(0.5, 0.55, 1.0, 0.0, 1.0, 0.1) == (0.5, 0.5)  # would cross: stops at gamma1
    rng = np.random.default_rng(0)
    gamma1, gamma2 = 0.5, 0.99
    for _ in range(500):
        gamma1, gamma2 = adapt_discounts(gamma1, gamma2, *rng.normal(size=2), 1 + rng.random(), 0.01)
        assert gamma1 <= gamma2 and type(gamma1) is float and type(gamma2) is float
    assert gamma1 == gamma2  # 500 steps of at least 0.005 cover the 0.49 gap


# ---- Eq. 23 -----------------------------------------------------------------------------------
def test_increase_discount_sequence():
    gammas = [0.5]
    for _ in range(300):
        gammas.append(increase_discount(gammas[-1]))
    assert gammas[1] == pytest.approx(0.51) and gammas[2] == pytest.approx(1 - 0.98 * 0.49)
    # 1 - gamma_k = 0.5 * 0.98^k reaches 0.01 at k = ln(0.02) / ln(0.98) = 193.6
    first = gammas.index(0.99)
    assert first == 194
    assert all(g < 0.99 for g in gammas[:first]) and all(g == 0.99 for g in gammas[first:])
    assert increase_discount(0.949, final=0.95) == 0.95 and increase_discount(0.5, final=0.95) == pytest.approx(0.51)


# ---- Eq. 18 -----------------------------------------------------------------------------------
def test_advantages_three_steps_game_over_in_the_middle():
    rewards = np.array([[1.0], [2.0], [3.0]])
    values = np.array([[0.5], [0.4], [0.3]])
    terminated = np.array([[False], [True], [False]])  # step 1 ends the game
    last_value = np.array([0.2])
    gamma = 0.9
    # lam = 1: discounted rewards to the game's end or the rollout's end (+ gamma^k V(s_T)) - V(s_t)
    a2 = 3 + gamma * 0.2 - 0.3
    a1 = 2 - 0.4
    a0 = 1 + gamma * 2 - 0.5
    np.testing.assert_allclose(advantages(rewards, values, last_value, terminated, gamma)[:, 0], [a0, a1, a2])
    # lam = 0.5: GAE, A_t = d_t + gamma lam A_{t+1} inside the game
    d0 = 1 + gamma * 0.4 - 0.5
    gae = advantages(rewards, values, last_value, terminated, gamma, lam=0.5)[:, 0]
    np.testing.assert_allclose(gae, [d0 + gamma * 0.5 * a1, a1, a2])
    # lam = 0: the one-step TD errors
    np.testing.assert_allclose(advantages(rewards, values, last_value, terminated, gamma, lam=0.0)[:, 0],
                               [d0, a1, a2])


def test_advantages_match_eq18_without_game_over():
    rng = np.random.default_rng(1)
    T, N, gamma = 5, 3, 0.7
    rewards, values, last_value = rng.normal(size=(T, N)), rng.normal(size=(T, N)), rng.normal(size=N)
    adv = advantages(rewards, values, last_value, np.zeros((T, N), bool), gamma)
    for t in range(T):
        g = sum(gamma ** (k - t) * rewards[k] for k in range(t, T)) + gamma ** (T - t) * last_value
        np.testing.assert_allclose(adv[t], g - values[t])


# ---- critic check: reward 1 every step, only time-limit cuts -> V = 1 / (1 - gamma) -----------
class ConstantReward(gym.Env):
    """Reward 1 every step, one unchanging observation, never terminates."""
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 1.0, False, False, {}


@pytest.fixture
def restore_torch_settings():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(False)


@pytest.mark.parametrize("gamma", [0.5, 0.9])
def test_critic_converges_to_geometric_sum(gamma, tmp_path, restore_torch_settings):
    if "ConstantReward-v0" not in gym.registry:
        gym.register("ConstantReward-v0", entry_point=ConstantReward, max_episode_steps=16)
    args = ppo_adg.Args(gamma=str(gamma), env_id="ConstantReward-v0", num_envs=4, num_steps=32, hidden="16",
                        lr=0.03, num_minibatches=2, total_steps=128 * 20, run_dir=str(tmp_path), no_progress=True)
    ppo_adg.train(args)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    critic = ppo_adg.mlp(1, [16], 1, 1.0)
    critic.load_state_dict(ckpt["critic1"])
    v = critic(torch.zeros(1, 1)).item()
    # a cut treated as a game over would give about 1/(1-gamma) * (1 - mean_j gamma^j): 4.9 for 0.9
    assert v == pytest.approx(1 / (1 - gamma), rel=0.02)


# ---- the CLI as a user types it ---------------------------------------------------------------
def test_bad_gamma_is_one_line_exit_2():
    proc = run_cli("--gamma", "1.5", check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--gamma" in lines[0] and "1.5" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize("bad", ["foo", "0", "1", "-0.5", "nan"])
def test_bad_gamma_rejected_by_parser(bad, capsys):
    with pytest.raises(SystemExit) as e:
        ppo_adg.parse_args(["--gamma", bad])
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_mode_names_and_parsing():
    assert ppo_adg.parse_gamma("0.90") == 0.9 and ppo_adg.mode_name(0.9) == "fixed0.9"
    assert ppo_adg.parse_args(["--gamma", "increasing"]).gamma == "increasing"


def test_smoke_fixed(cartpole_runs):
    run = cartpole_runs["0.9"]
    updates, episodes = read_csv(run / "updates.csv"), read_csv(run / "episodes.csv")
    assert list(updates[0]) == ppo_adg.UPDATE_COLUMNS and list(episodes[0]) == ppo_adg.EPISODE_COLUMNS
    assert [int(r["update"]) for r in updates] == list(range(1, 7))
    assert all(float(r["gamma1"]) == float(r["gamma2"]) == 0.9 for r in updates)
    assert all(r["adv2_mean"] == r["value_loss2"] == "" for r in updates)
    assert all(float(r["episode_return"]) == int(r["length"]) and r["lines"] == "0" for r in episodes)
    final = json.loads((run / "final.json").read_text())
    assert final["total_steps"] == 3072 and final["met_update"] is None
    assert json.loads((run / "args.json").read_text())["gamma"] == "0.9"


def test_smoke_increasing(cartpole_runs):
    updates = read_csv(cartpole_runs["increasing"] / "updates.csv")
    expected = [0.5]
    for _ in updates[1:]:
        expected.append(increase_discount(expected[-1]))
    assert [float(r["gamma1"]) for r in updates] == expected  # Eq. 23 once per update, from 0.5
    assert all(r["gamma1"] == r["gamma2"] and r["value_loss2"] == "" for r in updates)


def test_smoke_adaptive(cartpole_runs):
    updates = read_csv(cartpole_runs["adaptive"] / "updates.csv")
    g1, g2 = np.array([[float(r["gamma1"]), float(r["gamma2"])] for r in updates]).T
    assert np.all(g1 <= g2) and np.all(np.diff(g1) >= 0) and np.all(np.diff(g2) <= 0)
    first = updates[0]
    assert float(first["sigma"]) == 1.0  # Eq. 13 on the first update
    c = 0.01  # the default --adapt-step, sigma = 1: the first update moves one bound by exactly c
    if float(first["adv1_mean"]) < float(first["adv2_mean"]):
        assert (g1[0], g2[0]) == (0.5 + c, 0.99)
    else:
        assert (g1[0], g2[0]) == (0.5, 0.99 - c)
    for r in updates:  # the logged sigma follows Eq. 13 from the logged deltas
        assert r["adv2_mean"] != "" and r["value_loss2"] != ""
    deltas = [float(r["delta"]) for r in updates]
    for prev, r in zip(deltas, updates[1:]):
        assert float(r["sigma"]) == pytest.approx(correction(prev, float(r["delta"])))


def test_adaptive_meets_then_uses_one_critic(cartpole_runs):
    run = cartpole_runs["met"]  # --adapt-step 0.3
    updates = read_csv(run / "updates.csv")
    final = json.loads((run / "final.json").read_text())
    met = final["met_update"]
    assert met is not None and final["gamma1"] == final["gamma2"]
    for r in updates:
        assert (r["gamma1"] == r["gamma2"]) == (int(r["update"]) >= met)
        assert (r["value_loss2"] == "") == (int(r["update"]) >= met)  # critic 2 retires when they meet
        assert (r["adv2_mean"] == "") == (int(r["update"]) > met)


def test_same_seed_same_logs(cartpole_runs):
    again = cartpole_runs["adaptive_again"]  # the same command, run side by side with the first
    assert_same_logs(cartpole_runs["adaptive"], again)
    other = read_csv(cartpole_runs["0.9"] / "updates.csv")
    assert without_sps(other) != without_sps(read_csv(again / "updates.csv"))


def test_existing_run_dir_needs_resume(cartpole_runs):
    args = ppo_adg.parse_args([*CARTPOLE, "--gamma", "0.9", "--run-dir", str(cartpole_runs["0.9"])])
    with pytest.raises(SystemExit, match="--resume"):
        ppo_adg.train(args)
    with pytest.raises(SystemExit, match="no checkpoint"):
        ppo_adg.train(ppo_adg.parse_args(["--resume", "--run-dir", str(cartpole_runs["0.9"] / "nothing")]))


def test_ctrl_c_then_resume_equals_uninterrupted(cartpole_runs, tmp_path):
    run = tmp_path / "cut"
    cmd = [sys.executable, str(ROOT / "ppo_adg.py"), *CARTPOLE, "--gamma", "adaptive", "--total-steps", "1000000",
           "--run-dir", str(run), "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if (run / "updates.csv").exists() and len((run / "updates.csv").read_text().splitlines()) >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and (run / "checkpoint.pt").exists() and not (run / "final.json").exists()
    done = len(read_csv(run / "updates.csv"))
    assert 1 <= done < 6, "the interrupt arrived too late for this test"
    # rows written after the last checkpoint (as a kill would leave them) must not survive a resume
    with open(run / "updates.csv", "a") as f:
        f.write(f"99999,{done + 1}" + ",0" * 12 + "\n")
    with open(run / "episodes.csv", "a") as f:
        f.write("99999,1.0,0,1\n")
    run_cli("--resume", "--run-dir", str(run), "--total-steps", "3072")
    assert_same_logs(cartpole_runs["adaptive"], run)
    assert json.loads((run / "final.json").read_text())["total_steps"] == 3072


# ---- Tetris -----------------------------------------------------------------------------------
def test_tetris_smoke_resume_and_play(tmp_path):
    pytest.importorskip("tetris")
    full, part = tmp_path / "full", tmp_path / "part"
    run_many([*TETRIS, "--gamma", "adaptive", "--total-steps", "4096", "--run-dir", str(full)],
             [*TETRIS, "--gamma", "adaptive", "--total-steps", "2048", "--run-dir", str(part)])
    episodes = read_csv(full / "episodes.csv")
    assert episodes and list(episodes[0]) == ppo_adg.EPISODE_COLUMNS
    for r in episodes:  # every game ends in a game over (-1), each line is worth at least 1
        ret, lines = float(r["episode_return"]), int(r["lines"])
        assert (ret == -1.0) if lines == 0 else (ret >= lines - 1)
    assert len(read_csv(full / "updates.csv")) == 8
    # a finished short run extended with --resume equals one long run (the vector env is pickled)
    run_cli("--resume", "--run-dir", str(part), "--total-steps", "4096")
    assert_same_logs(full, part)
    proc = run_cli("--play", str(full / "checkpoint.pt"))
    assert "|" in proc.stdout and "lines" in proc.stdout


# ---- slow learning checks ---------------------------------------------------------------------
@pytest.mark.slow
def test_ppo_solves_cartpole(tmp_path):
    run = tmp_path / "solve"
    run_cli("--env-id", "CartPole-v1", "--gamma", "0.99", "--num-envs", "4", "--num-steps", "128", "--hidden", "64,64",
            "--lr", "2.5e-4", "--gae-lambda", "0.95", "--total-steps", "500000", "--run-dir", str(run))
    returns = np.array([float(r["episode_return"]) for r in read_csv(run / "episodes.csv")])
    rolling = np.convolve(returns, np.ones(100) / 100, mode="valid")
    assert rolling.max() >= 475  # solved: mean return over 100 consecutive episodes


@pytest.mark.slow
def test_tetris_adaptive_meets_and_beats_random(tmp_path):
    tetris = pytest.importorskip("tetris")
    run = tmp_path / "tetris"
    run_cli("--gamma", "adaptive", "--total-steps", "600000", "--run-dir", str(run))
    final = json.loads((run / "final.json").read_text())
    assert final["met_update"] is not None and final["gamma1"] == final["gamma2"]
    trained = np.mean([int(r["lines"]) for r in read_csv(run / "episodes.csv")[-200:]])
    # the random policy's lines per game, measured on the same env
    envs = tetris.TetrisVectorEnv(num_envs=16)
    envs.reset(seed=123)
    rng, games, lines = np.random.default_rng(123), 0, 0
    while games < 2000:
        _, _, terminated, _, info = envs.step(rng.integers(0, 36, 16))
        lines += int(info["lines"].sum()) + int(info["final_info"]["lines"].sum() if terminated.any() else 0)
        games += int(terminated.sum())
    assert trained > 3 * max(lines / games, 0.05)
