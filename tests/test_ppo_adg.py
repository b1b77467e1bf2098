"""Tests of ppo_adg.py: the four equation functions by hand, a critic check, the critics' roles,
bad inputs, CLI smoke runs, determinism, Ctrl-C / SIGTERM and resume. Learning checks (CartPole
solved, Tetris beats random) are marked slow."""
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
import run_folder  # noqa: E402
import sac_adg  # noqa: E402
from ppo_adg import adapt_discounts, advantages, correction, increase_discount  # noqa: E402

CARTPOLE = ["--env-id", "CartPole-v1", "--num-envs", "4", "--num-steps", "128", "--hidden", "32,32"]
TETRIS = ["--env-id", "Tetris-v0", "--num-envs", "16", "--num-steps", "32", "--hidden", "32,32"]
SHORT = 3072  # 6 updates of CARTPOLE
REF = 16384  # 32 updates: the reference of the signal tests, long enough to be interrupted midway
FINAL_KEYS = {"total_steps", "updates", "gamma1", "gamma2", "met_update", "met_step", "wall_time_s"}


def run_cli(*args, check=True, timeout=300):
    proc = subprocess.run([sys.executable, str(ROOT / "ppo_adg.py"), *args, "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def start(*args, script="ppo_adg.py"):
    return subprocess.Popen([sys.executable, str(ROOT / script), *args, "--no-progress"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def run_many(*arg_lists):
    """Several CLI runs side by side (the machine has 2 cores; most of a short run is start-up)."""
    procs = [start(*args) for args in arg_lists]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def without_sps(rows):  # timings (sps, train_cpu_s) are the only columns allowed to differ
    return [{k: v for k, v in row.items() if k not in ("sps", "train_cpu_s")} for row in rows]


def assert_same_logs(dir_a, dir_b):
    assert read_csv(dir_a / "episodes.csv") == read_csv(dir_b / "episodes.csv")
    assert without_sps(read_csv(dir_a / "updates.csv")) == without_sps(read_csv(dir_b / "updates.csv"))


def snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}


def assert_one_line_error(capsys, argv, *words, main=ppo_adg.main, prefix="ppo_adg.py: error: "):
    """main(argv) exits 2 with exactly one stderr line that starts with prefix and names words."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(prefix), err
    for word in words:
        assert word in lines[0], (word, err)
    return lines[0]


def tiny_ppo(run_dir, **kw):
    """A one-update CartPole run in-process (a second or so)."""
    args = dict(env_id="CartPole-v1", num_envs=4, num_steps=128, hidden="16", total_steps=512,
                run_dir=str(run_dir), progress=False)
    return ppo_adg.train(ppo_adg.Args(**{**args, **kw}))


@pytest.fixture(scope="module")
def cartpole_runs(tmp_path_factory):
    """One short CLI run per mode, shared by the smoke, determinism and resume tests."""
    root = tmp_path_factory.mktemp("cartpole")
    specs = {"0.9": ["--gamma", "0.9", "--total-steps", str(SHORT)],
             "increasing": ["--gamma", "increasing", "--total-steps", str(SHORT)],
             "adaptive": ["--gamma", "adaptive", "--total-steps", str(REF)],
             "adaptive_again": ["--gamma", "adaptive", "--total-steps", str(REF)],
             "met": ["--gamma", "adaptive", "--c", "0.3", "--total-steps", str(SHORT)]}
    runs = {name: root / name for name in specs}
    run_many(*[[*CARTPOLE, *spec, "--run-dir", str(runs[name])] for name, spec in specs.items()])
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


def test_td_critic_target_by_hand_at_both_kinds_of_episode_end():
    """Eq. 17's target, as train() builds it (--critic-target td): A(gamma, lam=0) + V on the rollout
    with a time-limit cut's gamma * V(final obs) added to its reward, is r + gamma V(s') except where
    a game ended (r alone) and where a time limit cut the episode (r + gamma V(final obs))."""
    gamma = 0.9
    rewards = np.array([[1.0, 0.0], [2.0, 1.0], [0.0, 3.0]])
    values = np.array([[0.5, 0.1], [0.4, 0.2], [0.3, 0.7]])
    last_value = np.array([0.25, 0.6])  # V(s_T), after the rollout
    done = np.array([[False, False], [True, False], [False, True]])  # env 0: game over at t=1; env 1: cut at t=2
    boot = np.zeros_like(values)
    boot[2, 1] = 5.0  # V(final obs) of env 1's cut episode
    targets = advantages(rewards + gamma * boot, values, last_value, done, gamma, lam=0.0) + values
    expected = np.array([[1 + gamma * 0.4, 0 + gamma * 0.2],
                         [2.0, 1 + gamma * 0.7],                # game over: nothing bootstrapped
                         [0 + gamma * 0.25, 3 + gamma * 5.0]])  # rollout end: V(s_T); cut: V(final obs)
    np.testing.assert_allclose(targets, expected)


def test_critic_target_flag(tmp_path, capsys):
    assert ppo_adg.Args().critic_target == "td"  # Eq. 17 by default
    with pytest.raises(SystemExit) as e:
        ppo_adg.main(["--critic-target", "gae", "--run-dir", str(tmp_path / "r")])
    assert e.value.code == 2 and "--critic-target" in capsys.readouterr().err and not (tmp_path / "r").exists()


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


def register_constant_reward():
    if "ConstantReward-v0" not in gym.registry:
        gym.register("ConstantReward-v0", entry_point=ConstantReward, max_episode_steps=16)


def constant_reward_run(run_dir, updates=20, **kw):
    args = ppo_adg.Args(env_id="ConstantReward-v0", num_envs=4, num_steps=32, hidden="16", lr=0.03,
                        num_minibatches=2, total_steps=128 * updates, run_dir=str(run_dir), progress=False, **kw)
    assert ppo_adg.train(args)["total_steps"] == 128 * updates
    ckpt = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    values = {}
    for name in ("critic1", "critic2"):
        if name in ckpt:
            critic = ppo_adg.mlp(1, [16], 1, 1.0)
            critic.load_state_dict(ckpt[name])
            values[name] = critic(torch.zeros(1, 1)).item()
    return values


@pytest.mark.parametrize("target,updates", [("mc", 20), ("td", 80)])  # a TD target moves 1 step per fit
@pytest.mark.parametrize("gamma", [0.5, 0.9])
def test_critic_converges_to_geometric_sum(gamma, target, updates, tmp_path):
    """Both critic targets have the same fixed point, V = 1 / (1 - gamma), with time-limit cuts bootstrapped."""
    register_constant_reward()
    v = constant_reward_run(tmp_path, updates, gamma=str(gamma), critic_target=target)
    # a cut treated as a game over would give about 1/(1-gamma) * (1 - mean_j gamma^j): 4.9 for 0.9
    assert list(v) == ["critic1"] and v["critic1"] == pytest.approx(1 / (1 - gamma), rel=0.02)


def test_each_critic_learns_at_its_own_discount(tmp_path):
    """Adaptive, with the discounts held (c tiny): critic 1 -> 1/(1-gamma1), critic 2 -> 1/(1-gamma2)."""
    register_constant_reward()
    v = constant_reward_run(tmp_path, 80, gamma="adaptive", gamma1_init=0.5, gamma2_init=0.8, c=1e-9)
    assert v["critic1"] == pytest.approx(2.0, rel=0.02) and v["critic2"] == pytest.approx(5.0, rel=0.02)


# ---- the critics' roles: each advantage comes from its own critic -----------------------------
@pytest.mark.parametrize("constant", ["critic1", "critic2"])
def test_a_constant_critic_moves_only_its_own_advantage(constant, tmp_path, monkeypatch):
    """The same seed twice, once with one critic built as the constant 0 (all weights zeroed after
    the same init, so every random number is drawn as before): on the first update only that
    critic's advantage (and, for critic 1, Eq. 13's delta) may change."""
    tiny_ppo(tmp_path / "ref")
    real_mlp, built = ppo_adg.mlp, []

    def mlp(*a, **kw):
        net = real_mlp(*a, **kw)
        built.append(net)
        if len(built) == {"critic1": 2, "critic2": 3}[constant]:  # built in order actor, critic1, critic2
            with torch.no_grad():
                for p in net.parameters():
                    p.zero_()
        return net

    monkeypatch.setattr(ppo_adg, "mlp", mlp)
    tiny_ppo(tmp_path / "const")
    assert len(built) == 3
    ref, const = read_csv(tmp_path / "ref" / "updates.csv")[0], read_csv(tmp_path / "const" / "updates.csv")[0]
    own, other = ("adv1_mean", "adv2_mean") if constant == "critic1" else ("adv2_mean", "adv1_mean")
    assert const[other] == ref[other]
    assert float(const[own]) != float(ref[own])
    assert (const["delta"] == ref["delta"]) == (constant == "critic2")  # delta: critic 1's TD error only
    if constant == "critic2" and (const["gamma1"], const["gamma2"]) == (ref["gamma1"], ref["gamma2"]):
        # the discounts moved alike: the actor and critic 1 were updated exactly alike
        for col in ("policy_loss", "value_loss1", "entropy", "approx_kl"):
            assert const[col] == ref[col], col


# ---- arguments: parse_args parses, the run checks (each arg()'s constraint, then the relations) --
def test_parse_args_only_parses_and_the_run_checks():
    args = ppo_adg.parse_args(["--lr", "-1", "--hidden", "64,32", "--c", "0.05", "--no-progress"])
    assert isinstance(args, ppo_adg.Args) and args.lr == -1.0 and args.hidden == "64,32" and args.c == 0.05
    assert args.progress is False and args.total_steps == 2_000_000 and args.resume is False
    assert issubclass(ppo_adg.UserError, ValueError)
    with pytest.raises(ppo_adg.UserError, match="--lr"):
        run_folder.check_fields(args)  # --lr's positive=True, declared in Args
    run_folder.check_fields(ppo_adg.Args())  # the defaults pass
    ppo_adg.check_relations(ppo_adg.Args())
    with pytest.raises(ppo_adg.UserError, match="--num-minibatches"):
        ppo_adg.check_relations(ppo_adg.Args(num_minibatches=3))
    resumed = ppo_adg.parse_args(["--resume", "--no-progress"])  # flags not given: the run's own
    assert resumed.total_steps is None and resumed.lr is None and resumed.progress is False
    assert ppo_adg.parse_args(["--resume", "--total-steps", "5000"]).total_steps == 5000
    assert ppo_adg.parse_args(["--resume", "--total-steps=5000"]).total_steps == 5000


def test_resume_budget_flag_is_not_dropped_when_abbreviated():
    """argparse accepts unambiguous prefixes (`--total-step 5000`); a resume must then either use
    that budget or reject the flag, never silently fall back to the run's own budget."""
    try:
        args = ppo_adg.parse_args(["--resume", "--total-step", "5000"])
    except SystemExit:
        return  # rejected: fine
    assert args.total_steps == 5000


def test_bad_gamma_is_one_line_exit_2():
    proc = run_cli("--gamma", "1.5", check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("ppo_adg.py: error:") and "--gamma" in lines[0] and "1.5" in lines[0]


@pytest.mark.parametrize("bad", ["foo", "0", "1", "-0.5", "nan"])
def test_bad_gamma_is_one_line(bad, capsys, tmp_path):
    assert_one_line_error(capsys, ["--gamma", bad, "--run-dir", str(tmp_path / "run")], "--gamma", bad)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("flags,words", [
    (["--env-id", "Nope-v0"], ["--env-id", "Nope-v0"]),
    (["--env-id", "Pendulum-v1"], ["Discrete", "Pendulum-v1"]),
    (["--hidden", "12x"], ["--hidden", "12x"]),
    (["--hidden", "32,,32"], ["--hidden"]),
    (["--lr", "-1"], ["--lr", "-1"]),
    (["--max-episode-steps", "-5"], ["--max-episode-steps", "-5"]),
    (["--total-steps", "0"], ["--total-steps", "0"]),
    (["--total-steps", "-1"], ["--total-steps", "-1"]),
    (["--num-minibatches", "3"], ["--num-minibatches"]),
    (["--resume"], ["--resume", "no checkpoint"]),
    (["--net", "cnn"], ["--net", "cnn"]),
    (["--net", "columns"], ["--net columns", "Tetris"]),  # CartPole has no board
    (["--eval-every", "-1"], ["--eval-every"]),
    (["--eval-episodes", "0"], ["--eval-episodes", "0"]),
    (["--eval-max-steps", "-3"], ["--eval-max-steps", "-3"]),
    (["--seed", "-1"], ["--seed", "-1"]),
    (["--run-dir", "/dev/null/x"], ["--run-dir /dev/null/x", "not a folder"]),
])
def test_bad_input_is_one_line_and_leaves_no_run_folder(flags, words, capsys, tmp_path):
    run = tmp_path / "run"
    assert_one_line_error(capsys, [*CARTPOLE, "--run-dir", str(run), "--no-progress", *flags], *words)
    assert not run.exists()


def test_bad_input_in_the_default_folder_leaves_nothing(capsys, tmp_path):
    assert_one_line_error(capsys, ["--env-id", "Nope-v0", "--runs-root", str(tmp_path / "runs")], "Nope-v0")
    assert not (tmp_path / "runs").exists()


def test_sac_checkpoint_is_refused_and_left_alone(capsys, tmp_path):
    sac_dir = tmp_path / "sac"
    sac_adg.train(sac_adg.Args(total_steps=20, learning_starts=10, adapt_every=5, hidden="8", batch_size=8,
                               buffer_size=100, run_dir=str(sac_dir), progress=False))
    before = snapshot(sac_dir)
    assert "checkpoint.pt" in before and "updates.csv" in before
    assert_one_line_error(capsys, ["--resume", "--run-dir", str(sac_dir)],
                          "not a checkpoint of this version of ppo_adg.py")
    assert snapshot(sac_dir) == before  # no log cut back, no args.json rewritten


def test_a_run_cut_off_before_its_first_checkpoint_starts_over(tmp_path):
    """Logs but no checkpoint.pt (a kill in the first minutes): nothing to resume, so the same
    command starts the run afresh instead of refusing the folder."""
    run_dir = tmp_path / "cut"
    run_dir.mkdir()
    (run_dir / "updates.csv").write_text("global_step,update\n2048,1\n")
    (run_dir / "episodes.csv").write_text("global_step,episode_return,lines,length\n")
    assert tiny_ppo(run_dir)["updates"] == 1
    rows = read_csv(run_dir / "updates.csv")
    assert list(rows[0]) == ppo_adg.LOG_COLUMNS["updates"] and len(rows) == 1


def test_checkpoint_of_an_older_version_is_refused(capsys, tmp_path):
    """A checkpoint written before --critic-target existed would otherwise resume with today's default
    (Eq. 17 critics) in the middle of a T-step run: it is refused instead."""
    run_dir = tmp_path / "old"
    tiny_ppo(run_dir)
    checkpoint = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    del checkpoint["args"]["critic_target"]
    torch.save(checkpoint, run_dir / "checkpoint.pt")
    assert_one_line_error(capsys, ["--resume", "--run-dir", str(run_dir)], "not a checkpoint of this version")


def test_default_run_folder_name(tmp_path):
    run = ppo_adg.open_run(ppo_adg.parse_args(["--gamma", "0.90", "--env-id", "CartPole-v1",
                                                "--runs-root", str(tmp_path), "--seed", "7"]))
    assert Path(run.dir) == tmp_path / "CartPole-v1__fixed0.9__s7" and run.args.run_dir == run.dir
    assert not Path(run.dir).exists()  # made by open_logs, when the run starts
    for gamma in ("adaptive", "increasing"):
        run = ppo_adg.open_run(ppo_adg.parse_args(["--gamma", gamma, "--runs-root", str(tmp_path)]))
        assert Path(run.dir) == tmp_path / f"Tetris-v0__{gamma}__s1"


def test_budget_rounds_up_to_whole_updates(tmp_path, capsys):
    run = tmp_path / "round"
    final = ppo_adg.main([*CARTPOLE, "--gamma", "0.9", "--total-steps", "1000", "--run-dir", str(run),
                          "--no-progress"])  # 4 envs x 128 steps = 512 per update
    assert final["total_steps"] == 1024 and final["updates"] == 2 and set(final) == FINAL_KEYS
    assert json.loads((run / "final.json").read_text()) == final
    assert [int(r["global_step"]) for r in read_csv(run / "updates.csv")] == [512, 1024]
    # the run is finished: a resume at or below the steps it ran is refused, the folder left alone
    before = snapshot(run)
    for budget in ([], ["--total-steps", "1024"], ["--total-steps", "600"]):
        assert_one_line_error(capsys, ["--resume", "--run-dir", str(run), *budget], "already run 1,024 steps",
                              "--total-steps above 1024")
    assert snapshot(run) == before


def test_resume_refuses_a_flag_that_would_change_the_run(tmp_path, capsys):
    """--resume --lr 0.5 used to exit 0 with the flag ignored: it is refused, in one line naming the
    flags a resume may change, and the folder is left alone; the run's own values are accepted."""
    run = tmp_path / "run"
    tiny_ppo(run)
    before = snapshot(run)
    line = assert_one_line_error(capsys, ["--resume", "--run-dir", str(run), "--lr", "0.5", "--total-steps", "1024"],
                                 "--lr 0.5", "--lr 0.001")
    assert "--total-steps" in line and "--torch-threads" in line
    assert snapshot(run) == before
    final = ppo_adg.main(["--resume", "--run-dir", str(run), "--lr", "0.001", "--env-id", "CartPole-v1",
                          "--total-steps", "1024", "--no-progress"])
    assert final["updates"] == 2


def test_max_episode_steps_is_honoured(tmp_path):
    tiny_ppo(tmp_path / "run", max_episode_steps=20)
    lengths = [int(r["length"]) for r in read_csv(tmp_path / "run" / "episodes.csv")]
    assert max(lengths) == 20 and lengths.count(20) > 1  # CartPole's own limit is 500


def test_a_new_run_needs_a_budget(tmp_path):
    """total_steps=None means "the run's own budget" on a resume; a new run from Python with it must
    be a UserError (one line from main), not a crash."""
    with pytest.raises(ppo_adg.UserError, match="total"):
        tiny_ppo(tmp_path / "run", total_steps=None)
    assert not (tmp_path / "run").exists()


def test_signal_handlers_are_restored(tmp_path):
    def mine(signum, frame):
        pass

    old_int = signal.getsignal(signal.SIGINT)
    old_term = signal.signal(signal.SIGTERM, mine)
    try:
        before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
        tiny_ppo(tmp_path / "run")
        assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)


# ---- smoke runs -------------------------------------------------------------------------------
def test_smoke_fixed(cartpole_runs):
    run = cartpole_runs["0.9"]
    updates, episodes = read_csv(run / "updates.csv"), read_csv(run / "episodes.csv")
    assert (run / "updates.csv").read_text().splitlines()[0] == ",".join(ppo_adg.LOG_COLUMNS["updates"])
    assert (run / "episodes.csv").read_text().splitlines()[0] == ",".join(ppo_adg.LOG_COLUMNS["episodes"])
    assert [int(r["update"]) for r in updates] == list(range(1, 7))
    assert all(float(r["gamma1"]) == float(r["gamma2"]) == 0.9 for r in updates)
    assert all(r["adv1_mean"] == r["adv2_mean"] == r["value_loss2"] == "" for r in updates)
    assert episodes and all(float(r["episode_return"]) == int(r["length"]) and r["lines"] == "0" for r in episodes)
    final = json.loads((run / "final.json").read_text())
    assert set(final) == FINAL_KEYS and final["total_steps"] == SHORT and final["updates"] == 6
    assert final["met_update"] is None and final["met_step"] is None
    assert json.loads((run / "args.json").read_text())["gamma"] == "0.9"
    ckpt = torch.load(run / "checkpoint.pt", weights_only=False)
    assert ckpt["agent"] == "ppo_adg" and {"actor", "critic1", "optimizer", "state", "args", "log_sizes",
                                           "torch_rng", "env"} <= set(ckpt)
    assert "critic2" not in ckpt  # a fixed discount has one critic
    shapes = [tuple(v.shape) for k, v in ckpt["actor"].items() if k.endswith("weight")]
    assert shapes == [(32, 4), (32, 32), (2, 32)]  # --hidden 32,32 on CartPole
    assert ckpt["state"]["update"] == 6 and ckpt["state"]["global_step"] == SHORT


def test_smoke_increasing(cartpole_runs):
    updates = read_csv(cartpole_runs["increasing"] / "updates.csv")
    expected = [0.5]
    for _ in updates[1:]:
        expected.append(increase_discount(expected[-1]))
    assert [float(r["gamma1"]) for r in updates] == expected  # Eq. 23 once per update, from 0.5
    assert all(r["gamma1"] == r["gamma2"] and r["value_loss2"] == "" for r in updates)


def check_sigma_and_eq12(updates, c, start=(0.5, 0.99)):
    """Every logged sigma is Eq. 13 of the logged deltas, and every logged move of the discounts is
    Eq. 12 with the logged means and sigma (from the previous row's discounts)."""
    assert float(updates[0]["sigma"]) == 1.0  # Eq. 13 on the first update
    for prev, r in zip(updates, updates[1:]):
        d_prev, d = float(prev["delta"]), float(r["delta"])
        assert float(r["sigma"]) == pytest.approx(1 + abs(d_prev - d) / d, rel=1e-12)
    assert any(float(r["sigma"]) > 1.0 for r in updates[1:])
    g = start
    for r in updates:
        if r["adv2_mean"] != "":
            g = adapt_discounts(*g, float(r["adv1_mean"]), float(r["adv2_mean"]), float(r["sigma"]), c)
        assert (float(r["gamma1"]), float(r["gamma2"])) == g


def test_smoke_adaptive(cartpole_runs):
    updates = read_csv(cartpole_runs["adaptive"] / "updates.csv")
    assert len(updates) == REF // 512
    g1, g2 = np.array([[float(r["gamma1"]), float(r["gamma2"])] for r in updates]).T
    assert np.all(g1 <= g2) and np.all(np.diff(g1) >= 0) and np.all(np.diff(g2) <= 0)
    assert all(r["adv2_mean"] != "" and r["value_loss2"] != "" for r in updates)  # never met at c = 0.01
    first, c = updates[0], 0.01  # the default --c, sigma = 1: the first update moves one bound by exactly c
    if float(first["adv1_mean"]) < float(first["adv2_mean"]):
        assert (g1[0], g2[0]) == (0.5 + c, 0.99)
    else:
        assert (g1[0], g2[0]) == (0.5, 0.99 - c)
    check_sigma_and_eq12(updates, c)
    assert "critic2" in torch.load(cartpole_runs["adaptive"] / "checkpoint.pt", weights_only=False)


def test_adaptive_meets_then_uses_one_critic(cartpole_runs):
    run = cartpole_runs["met"]  # --c 0.3
    updates = read_csv(run / "updates.csv")
    final = json.loads((run / "final.json").read_text())
    met = final["met_update"]
    assert met is not None and final["gamma1"] == final["gamma2"]
    assert final["met_step"] == 512 * met
    for r in updates:
        assert (r["gamma1"] == r["gamma2"]) == (int(r["update"]) >= met)
        assert (r["value_loss2"] == "") == (int(r["update"]) >= met)  # critic 2 retires when they meet
        assert (r["adv2_mean"] == "") == (int(r["update"]) > met)
    check_sigma_and_eq12(updates, 0.3)


def test_same_seed_same_logs(cartpole_runs):
    again = cartpole_runs["adaptive_again"]  # the same command, run side by side with the first
    assert_same_logs(cartpole_runs["adaptive"], again)
    other = read_csv(cartpole_runs["0.9"] / "updates.csv")
    assert without_sps(other) != without_sps(read_csv(again / "updates.csv")[:len(other)])


def test_existing_run_dir_needs_resume(cartpole_runs, capsys):
    run = cartpole_runs["0.9"]
    before = snapshot(run)
    with pytest.raises(ppo_adg.UserError, match="--resume"):
        ppo_adg.train(ppo_adg.parse_args([*CARTPOLE, "--gamma", "0.9", "--run-dir", str(run)]))
    assert_one_line_error(capsys, [*CARTPOLE, "--gamma", "0.9", "--run-dir", str(run)], "--resume", str(run))
    assert snapshot(run) == before
    with pytest.raises(ppo_adg.UserError, match="no checkpoint"):
        ppo_adg.train(ppo_adg.parse_args(["--resume", "--run-dir", str(run / "nothing")]))


# ---- Ctrl-C and SIGTERM: checkpoint, exit 128 + signal, resume equals an unbroken run -----------
def signal_after_first_row(children, timeout=120):
    """children: [(proc, run_dir, signal)]. Send each its signal as soon as its first update row is
    logged, wherever the run then is."""
    pending, deadline = list(children), time.monotonic() + timeout
    while pending and time.monotonic() < deadline:
        for child in list(pending):
            proc, run_dir, sig = child
            path = run_dir / "updates.csv"
            if proc.poll() is not None or (path.exists() and path.read_text().count("\n") >= 2):
                if proc.poll() is None:
                    proc.send_signal(sig)
                pending.remove(child)
        time.sleep(0.005)


def interrupt_and_resume(root, script, base_args, budget, make_run_folder, garbage):
    """Two runs of base_args, one stopped by SIGINT and one by SIGTERM just after their first logged
    row; what held at the stop is recorded, rows a kill would leave after the checkpoint are appended,
    then the SIGINT run resumes with --total-steps budget and the SIGTERM run with none (its own)."""
    out = {}
    children = {sig: (start(*base_args, "--run-dir", str(root / sig.name), script=script), root / sig.name, sig)
                for sig in (signal.SIGINT, signal.SIGTERM)}
    signal_after_first_row(children.values())
    for sig, (proc, run_dir, _) in children.items():
        _, err = proc.communicate(timeout=120)
        info = {"dir": run_dir, "returncode": proc.returncode, "stderr": err,
                "final": (run_dir / "final.json").exists(), "checkpoint": (run_dir / "checkpoint.pt").exists()}
        if info["checkpoint"]:
            info["ckpt"] = torch.load(run_dir / "checkpoint.pt", weights_only=False)
            info["rows"] = read_csv(run_dir / "updates.csv")
            info["sizes"] = {n: (run_dir / f"{n}.csv").stat().st_size for n in ("episodes", "updates", "evals")}
            # rows a kill would leave after the checkpoint, longer than what the resume writes: only
            # cutting each log back to its size at the checkpoint (not overwriting it) removes them
            with open(run_dir / "updates.csv", "a") as f:
                f.write(garbage[0])
            with open(run_dir / "episodes.csv", "a") as f:
                f.write(garbage[1])
        out[sig] = info
    sigint_dir, sigterm_dir = root / "SIGINT", root / "SIGTERM"
    resumes = []
    if out[signal.SIGINT]["checkpoint"]:
        resumes.append(start("--resume", "--run-dir", str(sigint_dir), "--total-steps", str(budget), script=script))
    if out[signal.SIGTERM]["checkpoint"]:
        kept = make_run_folder(["--resume", "--run-dir", str(sigterm_dir)]).args.total_steps
        out[signal.SIGTERM]["budget_kept"] = kept
        if kept == budget:  # else the resume would run on for the default budget
            resumes.append(start("--resume", "--run-dir", str(sigterm_dir), script=script))
    for proc in resumes:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    return out


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    def run_folder(argv):
        return ppo_adg.open_run(ppo_adg.parse_args(argv))

    return interrupt_and_resume(tmp_path_factory.mktemp("signals"), "ppo_adg.py",
                                [*CARTPOLE, "--gamma", "adaptive", "--total-steps", str(REF)], REF, run_folder,
                                (("99999,99" + ",0" * 12 + "\n") * 20000, "99999,1.0,0,1\n" * 20000))


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_checkpoints_then_resume_equals_uninterrupted(sig, code, interrupted, cartpole_runs):
    info = interrupted[sig]
    assert info["returncode"] == code, info["stderr"]
    lines = info["stderr"].strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted:") and "--resume" in lines[0], info["stderr"]
    assert lines[0].endswith(f"continue with: python ppo_adg.py --resume --run-dir {info['dir']}"), lines[0]
    assert info["checkpoint"] and not info["final"]
    ckpt = info["ckpt"]
    state = ckpt["state"]
    # the checkpoint is the state after the last logged update, and the logs end where it says
    assert 1 <= state["update"] == len(info["rows"]) <= REF // 512
    assert state["global_step"] == 512 * state["update"] == int(info["rows"][-1]["global_step"])
    assert ckpt["log_sizes"] == info["sizes"] and f"step {state['global_step']} " in lines[0]
    assert ckpt["agent"] == "ppo_adg" and {"actor", "critic1", "critic2", "optimizer"} <= set(ckpt)
    if sig == signal.SIGTERM:
        assert info["budget_kept"] == REF  # --resume without --total-steps: the run's own budget
    run = info["dir"]
    assert_same_logs(cartpole_runs["adaptive"], run)  # the appended rows are gone too
    final, ref = (json.loads((d / "final.json").read_text()) for d in (run, cartpole_runs["adaptive"]))
    assert final["total_steps"] == REF
    assert {k: v for k, v in final.items() if k != "wall_time_s"} == {k: v for k, v in ref.items()
                                                                       if k != "wall_time_s"}
    assert json.loads((run / "args.json").read_text())["total_steps"] == REF


# ---- Tetris -----------------------------------------------------------------------------------
def test_tetris_smoke_resume_and_play(tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    evals = ["--eval-every", "1024", "--eval-episodes", "4", "--net", "columns", "--hidden", "8,8"]
    run_many([*TETRIS, *evals, "--gamma", "adaptive", "--total-steps", "4096", "--run-dir", str(full)],
             [*TETRIS, *evals, "--gamma", "adaptive", "--total-steps", "2048", "--run-dir", str(part)])
    episodes = read_csv(full / "episodes.csv")
    assert episodes and list(episodes[0]) == ppo_adg.LOG_COLUMNS["episodes"]
    for r in episodes:  # every game ends in a game over (-1), each line is worth at least 1
        ret, lines = float(r["episode_return"]), int(r["lines"])
        assert (ret == -1.0) if lines == 0 else (ret >= lines - 1)
    assert len(read_csv(full / "updates.csv")) == 8
    assert json.loads((part / "final.json").read_text())["total_steps"] == 2048
    # a finished short run extended with --resume equals one long run (the vector env is pickled)
    run_cli("--resume", "--run-dir", str(part), "--total-steps", "4096")
    assert_same_logs(full, part)
    assert without_sps(read_csv(full / "evals.csv")) == without_sps(read_csv(part / "evals.csv"))
    assert len(read_csv(full / "evals.csv")) == 16
    assert json.loads((part / "final.json").read_text())["total_steps"] == 4096
    proc = subprocess.run([sys.executable, str(ROOT / "play.py"), str(full / "checkpoint.pt")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "|" in proc.stdout and "lines" in proc.stdout and "return" in proc.stdout


# ---- greedy evaluation --------------------------------------------------------------------------
def test_evals_leave_training_unchanged_and_log_each_game(tmp_path):
    base = [*TETRIS, "--gamma", "adaptive", "--total-steps", "2048"]
    run_many([*base, "--eval-every", "0", "--run-dir", str(tmp_path / "none")],
             [*base, "--eval-every", "1000", "--eval-episodes", "3", "--run-dir", str(tmp_path / "evals")],
             [*base, "--eval-every", "1024", "--eval-episodes", "4", "--eval-max-steps", "5", "--net", "columns",
              "--run-dir", str(tmp_path / "capped")])
    assert_same_logs(tmp_path / "none", tmp_path / "evals")
    assert read_csv(tmp_path / "none" / "evals.csv") == []
    rows = read_csv(tmp_path / "evals" / "evals.csv")
    assert list(rows[0]) == ppo_adg.LOG_COLUMNS["evals"]
    # every 1000 steps: after the updates that cross 1000 and 2000 (512 steps each), and at the end
    assert [(int(r["global_step"]), int(r["episode"])) for r in rows] == [(s, k) for s in (1024, 2048) for k in range(3)]
    for r in rows:  # a greedy game ends in a game over (-1) here, and each line is worth at least 1
        assert r["capped"] == "False" and int(r["length"]) > 0 and float(r["train_cpu_s"]) > 0
        assert (float(r["episode_return"]) == -1.0) if r["lines"] == "0" else float(r["episode_return"]) >= 0
    capped = read_csv(tmp_path / "capped" / "evals.csv")
    assert len(capped) == 8 and all(r["capped"] == "True" and r["length"] == "5" for r in capped)


def test_greedy_evaluation_plays_the_most_probable_action(monkeypatch):
    """evaluate() on CartPole with an actor that always prefers action 1: every episode is the same
    short fall to one side, and a cap shorter than the env's limit cuts nothing that ended earlier."""
    actor = torch.nn.Linear(4, 2)
    with torch.no_grad():
        actor.weight.zero_(), actor.bias.copy_(torch.tensor([0.0, 1.0]))
    rows, summary = ppo_adg.evaluate(actor, ppo_adg.Args(env_id="CartPole-v1", eval_episodes=3,
                                                         eval_max_steps=100))
    assert [r["episode"] for r in rows] == [0, 1, 2] and summary == "0.00 greedy lines per game"
    assert all(not r["capped"] and 5 <= r["length"] < 30 for r in rows)
    assert all(r["episode_return"] == r["length"] for r in rows)  # CartPole pays 1 a step
    short, _ = ppo_adg.evaluate(actor, ppo_adg.Args(env_id="CartPole-v1", eval_episodes=2, eval_max_steps=3))
    assert short == [dict(episode=k, episode_return=3.0, lines=0, length=3, capped=True) for k in range(2)]


# ---- slow learning checks ---------------------------------------------------------------------
@pytest.mark.slow
def test_ppo_solves_cartpole(tmp_path):
    run = tmp_path / "solve"
    run_cli("--env-id", "CartPole-v1", "--gamma", "0.99", "--num-envs", "4", "--num-steps", "128", "--num-minibatches",
            "4", "--hidden", "64,64", "--lr", "2.5e-4", "--gae-lambda", "0.95", "--total-steps", "500000", "--run-dir", str(run), timeout=3600)
    returns = np.array([float(r["episode_return"]) for r in read_csv(run / "episodes.csv")])
    rolling = np.convolve(returns, np.ones(100) / 100, mode="valid")
    assert rolling.max() >= 475  # solved: mean return over 100 consecutive episodes


@pytest.mark.slow
def test_tetris_default_learner_clears_half_the_goal(tmp_path):
    """The default learner (column net, 64 envs, 16 minibatches) at gamma = 0.9: greedy lines per game
    at 3M placements (about 10 core-minutes) reach half the issue's goal of 26, the paper's lowest
    average. The search's seeds 1 and 2 gave 43.8 and 27.7 there."""
    run = tmp_path / "level"
    run_cli("--gamma", "0.9", "--total-steps", "3000000", "--eval-every", "1000000", "--run-dir", str(run),
            timeout=7200)
    evals = read_csv(run / "evals.csv")
    last = [int(r["lines"]) for r in evals if r["global_step"] == evals[-1]["global_step"]]
    assert len(last) == 50 and np.mean(last) >= 13, np.mean(last)


@pytest.mark.slow
def test_tetris_adaptive_meets_and_beats_random(tmp_path):
    import tetris
    run = tmp_path / "tetris"
    run_cli("--gamma", "adaptive", "--total-steps", "600000", "--run-dir", str(run), timeout=3600)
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
