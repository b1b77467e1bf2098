import csv
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "figures"))
import make_figures as mf  # noqa: E402

EPISODE_COLUMNS = {
    "tetris": ["global_step", "episode_return", "lines", "length"],
    "arm_episodic": ["global_step", "episode_return", "length", "goal_reached", "collision", "paths"],
    "arm_continuing": ["global_step", "episode_return", "length", "goal_reached", "collision", "paths"],
}
UPDATE_COLUMNS = ["global_step", "update", "gamma1", "gamma2", "sigma", "delta", "adv1_mean", "adv2_mean", "sps"]


def write_csv(path, columns, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(rows)


def fake_run(folder, task, mode, seed, rng, episodes=300, updates=40):
    run = folder / task / f"Env-v0__{mode}__s{seed}"
    run.mkdir(parents=True)
    rows = []
    for i in range(episodes):
        measure = int(rng.integers(0, 5 + i // 30))
        reached = int(rng.random() < 0.5)
        if task == "tetris":
            rows.append([10 * i, measure, measure, 20])
        else:
            rows.append([10 * i, reached, 50, reached, 1 - reached, measure if task == "arm_continuing" else reached])
    write_csv(run / "episodes.csv", EPISODE_COLUMNS[task], rows)
    g1, g2, ups = 0.5, 0.99, []
    for u in range(updates):
        fixed = float(mode[5:]) if mode.startswith("fixed") else None
        if mode == "adaptive":
            g1, g2 = min(g1 + 0.02, 0.8), max(g2 - 0.01, 0.8)
        elif mode == "increasing":
            g1 = g2 = min(1 - 0.98 * (1 - g1), 0.99)
        else:
            g1 = g2 = fixed
        ups.append([100 * u, u, g1, g2, 1.0, 0.5, 0.1, "" if mode != "adaptive" else 0.2, 1000])
    write_csv(run / "updates.csv", UPDATE_COLUMNS, ups)
    if seed == 1:
        (run / "final.json").write_text("{}")


def test_make_figures_writes_every_file(tmp_path):
    rng = np.random.default_rng(0)
    modes = {"tetris": ["adaptive", "increasing", "fixed0.7"], "arm_episodic": ["adaptive", "fixed0.98"],
             "arm_continuing": ["adaptive", "fixed0.85"]}
    for task, task_modes in modes.items():
        for mode in task_modes:
            for seed in (1, 2):
                fake_run(tmp_path / "data", task, mode, seed, rng)
    out = tmp_path / "out"
    mf.main(["--data", str(tmp_path / "data"), "--out", str(out)])
    expected = ["fig02_toy_continuing.png", "fig03_toy_uncertain.png", "tables.md"]
    expected += [name for fig, _, gamma_fig, _ in mf.TASKS.values() for name in (fig, gamma_fig)]
    for name in expected:
        assert (out / name).stat().st_size > 1000, name
    tables = (out / "tables.md").read_text()
    for heading in ("Table 2", "Table 3", "Table 4"):
        assert heading in tables
    assert "| adaptive (2 seeds, 1 unfinished) |" in tables and "0.7214" in tables
    assert "| γ = 0.85 (2 seeds, 1 unfinished) |" in tables


def test_bootstrap_ci_covers_the_mean_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(1)
    small = rng.normal(3.0, 1.0, 5)
    low, high = mf.bootstrap_ci(small)
    assert low < small.mean() < high
    large = rng.normal(3.0, 1.0, 500)
    low2, high2 = mf.bootstrap_ci(large)
    assert low2 < 3.0 < high2 and (high2 - low2) < (high - low)
    assert abs((high2 - low2) - 2 * 1.96 / np.sqrt(500)) < 0.05  # the normal-theory width


def test_toy_crossover_matches_the_closed_form():
    gx = mf.crossover_gamma()
    assert gx == pytest.approx((5 ** 0.5 - 1) / 2, abs=1e-9)
    assert mf.q_every_k(0.5, 1, 2) > mf.q_every_k(0.5, 2, 3)  # the paper: pi1 optimal at 0.5
    assert mf.q_every_k(0.9, 1, 2) < mf.q_every_k(0.9, 2, 3)  # pi2 optimal at 0.9


def test_uncertain_loop_matches_simulation():
    rng = np.random.default_rng(2)
    gamma, n = 0.8, 200_000
    rewards = rng.choice([-1.0, 4.0], size=(n, 60))
    returns = (rewards * gamma ** (5 * np.arange(60) + 4)).sum(axis=1)
    mean, var = mf.uncertain_loop(gamma)
    assert returns.mean() == pytest.approx(mean, rel=0.01)
    assert returns.var() == pytest.approx(var, rel=0.02)
