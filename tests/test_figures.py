"""Tests of figures/make_figures.py and the modules it puts together (logs, stats, plots, tables,
claims, toy, tasks): every figure and table from fake logs written with the agents' own column
lists, from real tiny runs of both agents, and the toy examples' closed forms."""
import csv
import json
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "figures")]
import claims  # noqa: E402
import logs  # noqa: E402
import make_figures as mf  # noqa: E402
import plots  # noqa: E402
import stats  # noqa: E402
import tables  # noqa: E402
import tasks  # noqa: E402
import toy  # noqa: E402
import ppo_adg  # noqa: E402
import sac_adg  # noqa: E402

AGENT = {"tetris": ppo_adg, "arm_episodic": sac_adg, "arm_continuing": sac_adg}  # the agent of each task


def write_csv(path, columns, rows):
    """rows: dicts by column name; a name the agent does not log is an error, a missing one empty."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, restval="")
        w.writeheader()
        w.writerows(rows)


def fake_run(folder, task, mode, seed, rng, episodes=300, updates=40):
    """A run folder of fake logs: episodes every 10 steps, updates every 100 (the first at step 100)."""
    run = folder / task / f"Env-v0__{mode}__s{seed}"
    run.mkdir(parents=True)
    agent = AGENT[task]
    gamma = mode if mode in ("adaptive", "increasing") else mode[5:]
    (run / "args.json").write_text(json.dumps({**vars(agent.Args()), "gamma": gamma, "seed": seed}))
    rows = []
    for i in range(episodes):
        measure = int(rng.integers(0, 5 + i // 30))
        reached = int(rng.random() < 0.5)
        if task == "tetris":
            rows.append({"global_step": 10 * i, "episode_return": measure, "lines": measure, "length": 20})
        else:
            rows.append({"global_step": 10 * i, "episode_return": reached, "length": 50, "goal_reached": reached,
                         "collision": 1 - reached, "paths": measure if task == "arm_continuing" else reached})
    write_csv(run / "episodes.csv", agent.LOG_COLUMNS["episodes"], rows)
    g1, g2, ups = 0.5, 0.99, []
    for u in range(updates):
        fixed = float(mode[5:]) if mode.startswith("fixed") else None
        if mode == "adaptive":
            g1, g2 = min(g1 + 0.02, 0.8), max(g2 - 0.01, 0.8)
        elif mode == "increasing":
            g1 = g2 = min(1 - 0.98 * (1 - g1), 0.99)
        else:
            g1 = g2 = fixed
        ups.append({"global_step": 100 * (u + 1), "update": u + 1, "gamma1": g1, "gamma2": g2, "sigma": 1.0, "delta": 0.5,
                    "adv1_mean": 0.1 if mode == "adaptive" else "", "adv2_mean": 0.2 if mode == "adaptive" else "",
                    "sps": 1000})
    write_csv(run / "updates.csv", agent.LOG_COLUMNS["updates"], ups)
    if seed == 1:
        (run / "final.json").write_text("{}")


def test_make_figures_writes_every_file(tmp_path, capsys):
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
    expected += [name for fig, _, gamma_fig, _ in tasks.TASKS.values()
                 for name in (fig, gamma_fig)]
    for name in expected:
        assert (out / name).stat().st_size > 1000, name
    printed = capsys.readouterr().out.splitlines()  # a line per task: the figures it wrote
    assert "tetris: fig08_tetris_lines.png, fig09_tetris_gamma.png" in printed
    assert "tables.md: 5 sections" in printed and len(printed) <= 10
    tables_md = (out / "tables.md").read_text()
    for heading in ("Table 2", "Table 3", "Table 4"):
        assert heading in tables_md
    assert "| adaptive (1 seed; 1 unfinished left out) |" in tables_md and "0.7214" in tables_md
    assert "| γ = 0.85 (1 seed; 1 unfinished left out) |" in tables_md
    assert "| increasing (1 seed; 1 unfinished left out) |" in tables_md
    assert "| γ = 0.98 (1 seed; 1 unfinished left out) |" in tables_md


def test_the_claims_use_only_finished_runs(tmp_path):
    rng = np.random.default_rng(0)
    for seed in (1, 2, 3):
        fake_run(tmp_path, "tetris", "adaptive", seed, rng)
        run = tmp_path / "tetris" / f"Env-v0__adaptive__s{seed}"
        write_csv(run / "evals.csv", ["global_step", "episode", "lines", "train_cpu_s"],
                  [{"global_step": 1000 * k, "episode": 0, "lines": 10 * seed, "train_cpu_s": k} for k in (1, 2, 3)])
        if seed == 2:
            (run / "final.json").write_text("{}")
    unfinished = tmp_path / "tetris" / "Env-v0__adaptive__s3" / "updates.csv"
    rows = list(csv.DictReader(open(unfinished)))
    rows[-1]["gamma1"] = "0.55"  # cut off before it met, say
    write_csv(unfinished, list(rows[0]), rows)
    _, (scores, finals), _ = mf.grid_outputs("tetris", tmp_path / "tetris", tmp_path / "out")
    assert scores == {"adaptive": {1: 10.0, 2: 20.0}} and finals == {"adaptive": {1: 0.8, 2: 0.8}}


def test_drawn_runs_leave_out_unfinished_seeds_and_say_so():
    runs = {"adaptive": {1: "a1", 2: "a2", 3: "a3"}, "fixed0.9": {1: "b1"}, "fixed0.5": {1: "c1", 2: "c2"}}
    drawn, counts = logs.drawn_runs(runs, {"adaptive": {3}, "fixed0.9": {1}, "fixed0.5": set()})
    assert drawn == {"adaptive": {1: "a1", 2: "a2"}, "fixed0.9": {1: "b1"}, "fixed0.5": {1: "c1", 2: "c2"}}
    assert counts == {"adaptive": "2 seeds; 1 unfinished left out", "fixed0.9": "1 seed, unfinished",
                      "fixed0.5": "2 seeds"}


def test_figures_and_tables_show_only_finished_seeds_where_a_setting_has_some(tmp_path, monkeypatch):
    """A running seed ends early: drawn with the finished ones, its curve would hold its last value to
    the end of the axis (the training figure) or cut the bold mean short (the eval figure)."""
    rng = np.random.default_rng(0)
    for seed in (1, 2, 3):
        fake_run(tmp_path, "tetris", "fixed0.7", seed, rng)
        run = tmp_path / "tetris" / f"Env-v0__fixed0.7__s{seed}"
        write_csv(run / "evals.csv", ["global_step", "episode", "lines", "train_cpu_s"],
                  [{"global_step": 1000 * k, "episode": 0, "lines": seed, "train_cpu_s": k} for k in (1, 2, 3)])
        if seed == 2:
            (run / "final.json").write_text("{}")
    drawn = {}
    for name in ("curve_figure", "eval_figure", "gamma_figure"):
        monkeypatch.setattr(mf, name, lambda task, runs, out, *a, name=name, **k: drawn.update(
            {name: (sorted(runs["fixed0.7"]), (k.get("counts") or {}).get("fixed0.7"))}))
    text, _, _ = mf.grid_outputs("tetris", tmp_path / "tetris", tmp_path / "out")
    assert "| γ = 0.7 (2 seeds; 1 unfinished left out) |" in text  # the training table's row
    assert drawn["curve_figure"] == ([1, 2], "2 seeds; 1 unfinished left out")
    assert drawn["eval_figure"] == ([1, 2], "2 seeds; 1 unfinished left out")
    assert drawn["gamma_figure"][0] == [1, 2]


def test_make_figures_reads_real_runs_of_both_agents(tmp_path):
    """Tiny real runs in-process (a Tetris run of ppo_adg.py, an episodic and a continuing arm run of
    sac_adg.py): make_figures reads their logs and args.json as they are written."""
    data = tmp_path / "data"
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    try:
        ppo_adg.train(ppo_adg.Args(env_id="Tetris-v0", num_envs=16, num_steps=32, hidden="16", total_steps=1024,
                                   run_dir=str(data / "tetris" / "run"), progress=False))
        for task, env_id, limit in (("arm_episodic", "PlanarArm-v0", None),
                                    ("arm_continuing", "PlanarArmContinuing-v0", 50)):
            sac_adg.train(sac_adg.Args(gamma="0.9", env_id=env_id, max_episode_steps=limit, total_steps=300,
                                       learning_starts=100, adapt_every=25, hidden="16", batch_size=32,
                                       buffer_size=1000, run_dir=str(data / task / "run"), progress=False))
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
    out = tmp_path / "out"
    mf.main(["--data", str(data), "--out", str(out)])
    for fig, _, gamma_fig, _ in tasks.TASKS.values():
        assert (out / fig).stat().st_size > 1000 and (out / gamma_fig).stat().st_size > 1000, fig
        assert (out / fig.replace(".png", "_eval.png")).stat().st_size > 1000, fig  # their evals.csv
    tables_md = (out / "tables.md").read_text()
    assert "| adaptive (1 seed) |" in tables_md  # Tetris
    assert tables_md.count("| γ = 0.9 (1 seed) |") == 4  # both arm tasks, training and eval tables
    assert tables_md.count("Evaluation: ") == 3
    # what they cost
    assert "| tetris | 1 (1) | 1,024 |" in tables_md
    assert "| arm_continuing | 1 (1) | 300 |" in tables_md
    assert "unfinished" not in tables_md
    # what made them: each run's made_by.json, this checkout's revision and this machine's CPU
    made = json.loads((data / "tetris" / "run" / "made_by.json").read_text())["sessions"][0]
    revision, cpu = tables.revision_label(made), f"{made['cpu']} ({made['cpu_kernels']})"
    assert revision != "not recorded" and cpu != "not recorded"
    assert f"| tetris | 1 | {revision} (1) | {cpu} (1) | 0 |" in tables_md
    assert f"| arm_episodic | 1 | {revision} (1) | {cpu} (1) | 0 |" in tables_md


def test_bootstrap_ci_covers_the_mean_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(1)
    small = rng.normal(3.0, 1.0, 5)
    low, high = stats.bootstrap_ci(small)
    assert low < small.mean() < high
    large = rng.normal(3.0, 1.0, 500)
    low2, high2 = stats.bootstrap_ci(large)
    assert low2 < 3.0 < high2 and (high2 - low2) < (high - low)
    assert abs((high2 - low2) - 2 * 1.96 / np.sqrt(500)) < 0.05  # the normal-theory width


def test_toy_crossover_matches_the_closed_form():
    gx = toy.crossover_gamma()
    assert gx == pytest.approx((5 ** 0.5 - 1) / 2, abs=1e-9)
    assert toy.q_every_k(0.5, 1, 2) > toy.q_every_k(0.5, 2, 3)  # the paper: pi1 optimal at 0.5
    assert toy.q_every_k(0.9, 1, 2) < toy.q_every_k(0.9, 2, 3)  # pi2 optimal at 0.9


def test_uncertain_loop_matches_simulation():
    rng = np.random.default_rng(2)
    gamma, n = 0.8, 200_000
    rewards = rng.choice([-1.0, 4.0], size=(n, 60))
    returns = (rewards * gamma ** (5 * np.arange(60) + 4)).sum(axis=1)
    mean, var = toy.uncertain_loop(gamma)
    assert returns.mean() == pytest.approx(mean, rel=0.01)
    assert returns.var() == pytest.approx(var, rel=0.02)


# ---- the coin-flip null model of Eq. 12 ---------------------------------------------------------
def test_null_model_known_answer_with_unit_sigma():
    """sigma = 1, c = 0.01 from (0.5, 0.99): the gap closes in 49 steps whatever the signs, and the
    meeting point is 0.5 + 0.01 x Binomial(49, 1/2): mean 0.745, sd 0.035, 95% within [0.68, 0.81]."""
    points = stats.null_meeting_points(np.ones(500), 0.01, 0.5, 0.99, draws=20_000)
    assert points.mean() == pytest.approx(0.745, abs=0.002)
    assert points.std() == pytest.approx(0.01 * (49 * 0.25) ** 0.5, rel=0.03)
    assert np.allclose((points - 0.5) / 0.01, np.round((points - 0.5) / 0.01))  # whole steps of c
    lo, hi = np.percentile(points, [2.5, 97.5])
    assert lo == pytest.approx(0.68, abs=0.011) and hi == pytest.approx(0.81, abs=0.011)


def test_null_model_steps_follow_sigma_and_stop_at_the_gap():
    # steps c / sigma = 0.2, 0.1, 0.1, ...: a gap of 0.35 closes on the third step, which moves only 0.05
    points = stats.null_meeting_points([0.5, 1.0, 1.0, 1.0], 0.1, 0.5, 0.85, draws=4000)
    allowed = {round(0.5 + a * 0.2 + b * 0.1 + d * 0.05, 10) for a in (0, 1) for b in (0, 1) for d in (0, 1)}
    assert set(np.round(points, 10)) <= allowed
    assert points.min() == pytest.approx(0.5) and points.max() == pytest.approx(0.85)
    with pytest.raises(ValueError):
        stats.null_meeting_points([1.0, 1.0], 0.01, 0.5, 0.99)  # the logged sigmas end too soon


def move_order_run(gamma1_up, seed=1):
    """An adaptive run's updates whose Eq. 12 signs are `gamma1_up` (True: mean A(gamma1) < mean A(gamma2)),
    with gamma2 as Eq. 12 leaves it (c = 0.01, sigma = 1), then one update with a single critic (NaN)."""
    gamma1_up = np.asarray(gamma1_up, bool)
    gap = np.where(gamma1_up, 0.1, -0.2)
    gamma2 = 0.99 - 0.01 * np.cumsum(~gamma1_up)
    return dict(seed=seed, c=0.01, gamma1_init=0.5, gamma2_init=0.99,
                updates={"adv1_mean": np.zeros(len(gap) + 1), "adv2_mean": np.append(gap, np.nan),
                         "gamma2": np.append(gamma2, gamma2[-1])})


def test_move_order_by_hand():
    first = stats.move_order(move_order_run([False] * 4 + [True] * 6))  # every gamma2 move first
    assert (first["n2"], first["n1"], first["order"], first["lead"]) == (4, 6, 1.0, 4)
    assert first["gamma2_lead"] == pytest.approx(0.95)
    assert first["lead_p"] == pytest.approx(1 / math.comb(10, 4))  # the 4 gamma2 moves in front: 1 order in 210
    assert first["p"] == pytest.approx(2 / math.comb(10, 4), abs=0.003)  # either tail, 10,000 placements
    assert first["gamma2_moves"] == pytest.approx((0.0, -0.2)) and first["gamma1_moves"] == pytest.approx((0.0, 0.1))
    last = stats.move_order(move_order_run([True] * 6 + [False] * 4))
    assert (last["order"], last["lead"], last["gamma2_lead"], last["lead_p"]) == (0.0, 0, 0.99, 1.0)
    # pairs (gamma2 move, later gamma1 move) over all pairs: positions 0 and 3 are gamma2's; gamma1's 1, 2, 4
    interleaved = stats.move_order(move_order_run([False, True, True, False, True]))
    assert interleaved["order"] == pytest.approx(4 / 6)
    mixed = stats.move_order(move_order_run(np.random.default_rng(3).random(400) < 0.5))
    assert abs(mixed["order"] - 0.5) < 0.05 and mixed["p"] > 0.05  # a coin flip interleaves them
    only_gamma1 = stats.move_order(move_order_run([True] * 5))
    assert only_gamma1["lead"] is None  # gamma2 never moved: no order to measure
    # gammas only
    assert stats.move_order(dict(seed=1, c=0.01, updates={"gamma1": np.ones(3)})) is None
    table = tables.move_order_table([("toy", "tetris", [first, only_gamma1])])
    assert "| toy | 1 | 0.01 | 4 | 6 | 4, 0.9500 | 0.0048 | 1.00 |" in table and "| toy | 1 | 0.01 | 0 | 5 | – |" in table


def test_coin_flip_row_by_hand():
    """49 updates of Eq. 12 at sigma = 1, gamma1 up in 39 of them, the last of which meets gamma2 (at step 4,900),
    then one single-critic update."""
    n, step = 49, 100
    up = np.arange(n) >= 10  # gamma2 down 10 times first, then gamma1 up 39 times
    gamma1 = np.append(0.5 + 0.01 * np.cumsum(up), 0.89)
    gamma2 = np.append(0.99 - 0.01 * np.cumsum(~up), 0.89)
    run = dict(seed=2, c=0.01, gamma1_init=0.5, gamma2_init=0.99, total_steps=10 * step * n,
               updates={"adv1_mean": np.zeros(n + 1), "adv2_mean": np.append(np.where(up, 0.1, -0.1), np.nan),
                        "gamma1": gamma1, "gamma2": gamma2, "sigma": np.ones(n + 1),
                        "global_step": step * np.arange(1, n + 2)})
    row = stats.coin_flip_test(run)
    assert (row["n"], row["share"], row["p"]) == (n, pytest.approx(39 / 49),
                                                  stats.binomial_p_two_sided(39, 49))
    assert row["meeting"] == pytest.approx(0.89) and row["percentile"] > 99  # 0.5 + 0.39, far above 0.745
    assert (row["met_step"], row["met_share"]) == (step * n, pytest.approx(0.1))  # met in the run's first 10%
    table = tables.coin_flip_table([("toy", "tetris", [row])])
    assert "| toy | 2 | 0.01 | 49 | 0.80 | " in table and " | 0.8900 | 4,900 (10.0%) | 0.745 [" in table


def test_binomial_p_value_by_hand():
    assert stats.binomial_p_two_sided(5, 10) == 1.0
    assert stats.binomial_p_two_sided(0, 10) == pytest.approx(2 / 1024)
    assert stats.binomial_p_two_sided(8, 10) == pytest.approx(2 * (1 + 10 + 45) / 1024)
    assert stats.binomial_p_two_sided(2, 10) == stats.binomial_p_two_sided(8, 10)


def test_compact_runs_and_the_tetris_search_table(tmp_path, restore_torch_settings):
    """Two tiny real Tetris runs (the old MLP and the column net), compacted by figures/compact.py:
    train.csv's blocks hold every game once, and tetris_search.py makes its table and figure."""
    import compact
    import tetris_search
    for name, net, hidden in (("mlp", "mlp", "16"), ("columns", "columns", "8,8")):
        ppo_adg.train(ppo_adg.Args(gamma="0.9", num_envs=16, num_steps=32, net=net, hidden=hidden, total_steps=2048,
                                   eval_every=1024, eval_episodes=3, run_dir=str(tmp_path / "runs" / name),
                                   progress=False))
        assert compact.compact_run(tmp_path / "runs" / name, tmp_path / "data" / f"{name}__s1", every=3) == 2
    rows = list(csv.DictReader(open(tmp_path / "data" / "columns__s1" / "train.csv")))
    episodes = list(csv.DictReader(open(tmp_path / "runs" / "columns" / "episodes.csv")))
    assert [r["update"] for r in rows] == ["3", "4"]
    assert sum(int(r["games"]) for r in rows) == len(episodes)
    assert max(float(r["lines_max"]) for r in rows) == max(float(e["lines"]) for e in episodes)
    assert sorted(p.name for p in (tmp_path / "data" / "mlp__s1").iterdir()) == ["args.json", "evals.csv",
                                                                                "final.json", "made_by.json",
                                                                                "train.csv", "updates.csv.gz"]
    with pytest.raises(compact.CompactError, match="final.json"):
        compact.compact_run(tmp_path / "nothing", tmp_path / "data" / "x")
    tetris_search.main(["--data", str(tmp_path / "data"), "--out", str(tmp_path)])
    table = (tmp_path / "tetris_search.md").read_text()
    assert "| mlp: " in table and "| columns: " in table and "1.00x" in table  # the baseline costs 1x
    assert (tmp_path / "fig_tetris_search.png").stat().st_size > 1000


@pytest.mark.parametrize("change,words", [({"total_steps": 123}, ["different total_steps"]),
                                          ({"brand_new_flag": 1}, ["different versions"])])
def test_make_figures_refuses_a_setting_whose_seeds_ran_differently(tmp_path, capsys, change, words):
    rng = np.random.default_rng(0)
    for seed in (1, 2):
        fake_run(tmp_path / "data", "tetris", "fixed0.9", seed, rng)
    args_file = tmp_path / "data" / "tetris" / "Env-v0__fixed0.9__s2" / "args.json"
    args_file.write_text(json.dumps({**json.loads(args_file.read_text()), **change}))
    with pytest.raises(SystemExit) as e:
        mf.main(["--data", str(tmp_path / "data"), "--out", str(tmp_path / "out")])
    message = str(e.value)
    assert message.startswith("make_figures.py: error: tetris, γ = 0.9: seeds 1 and 2") and "\n" not in message
    assert all(w in message for w in words)


def test_make_figures_refuses_other_data_without_out(tmp_path, monkeypatch, capsys):
    """--data DIR alone would write DIR's results over the committed figures and tables.md: one
    line, exit status 2, nothing written (the committed folder is a temporary one here, so that a
    failure of the test cannot overwrite figures/)."""
    committed = tmp_path / "committed"
    monkeypatch.setattr(mf, "COMMITTED_OUT", committed)
    fake_run(tmp_path / "data", "tetris", "fixed0.9", 1, np.random.default_rng(0))
    with pytest.raises(SystemExit) as e:
        mf.main(["--data", str(tmp_path / "data")])
    assert e.value.code == 2
    assert capsys.readouterr() == ("", f"make_figures.py: error: --data {tmp_path / 'data'} needs "
                                       "--out, so the committed figures are not overwritten with "
                                       "its results\n")
    assert not committed.exists()


@pytest.mark.parametrize("with_out", [False, True])
def test_make_figures_refuses_a_data_folder_that_does_not_exist(tmp_path, monkeypatch, capsys,
                                                                 with_out):
    """A mistyped --data would empty tables.md: one line, exit status 2, nothing written."""
    committed, out = tmp_path / "committed", tmp_path / "out"
    monkeypatch.setattr(mf, "COMMITTED_OUT", committed)
    with pytest.raises(SystemExit) as e:
        mf.main(["--data", str(tmp_path / "nope")] + (["--out", str(out)] if with_out else []))
    assert e.value.code == 2
    assert capsys.readouterr() == (
        "", f"make_figures.py: error: --data {tmp_path / 'nope'}: no such folder\n")
    assert not committed.exists() and not out.exists()


def test_a_compact_run_gives_the_same_curve_and_table_as_its_whole_log(tmp_path):
    """make_figures reads a compact Tetris run (train.csv, figures/compact.py) as its games: weighted by
    each block's games, the step-binned curve and the maximum are those of the whole log."""
    import compact
    fake_run(tmp_path / "whole", "tetris", "fixed0.9", 1, np.random.default_rng(0), episodes=400, updates=40)
    run = tmp_path / "whole" / "tetris" / "Env-v0__fixed0.9__s1"
    compact.compact_run(run, tmp_path / "compact" / "tetris" / run.name, every=4)
    whole = logs.read_training(run)
    compacted = logs.read_training(tmp_path / "compact" / "tetris" / run.name)
    assert compacted["weight"].sum() == len(whole["lines"]) and (compacted["weight"] > 1).all()
    edges = np.r_[0, np.arange(1, 11) * 400 + 1]  # bins on block boundaries: a block's games are <= its last step
    assert np.allclose(stats.binned_by_step(whole["global_step"], whole["lines"], edges),
                       stats.binned_by_step(compacted["global_step"], compacted["lines"], edges,
                                            compacted["weight"]))
    assert compacted["lines_max"].max() == whole["lines"].max()
    assert (stats.weighted_tail_mean(whole["lines"], whole["weight"], 0.1)
            == whole["lines"][-40:].mean())
    assert stats.weighted_tail_mean(np.arange(5.0), np.ones(5), 0.1) == 4.0  # at least one episode
    values, games = np.array([1.0, 2.0, 10.0]), np.array([50.0, 30.0, 20.0])  # the last blocks covering the fraction
    assert stats.weighted_tail_mean(values, games, 0.2) == 10.0
    assert stats.weighted_tail_mean(values, games, 0.25) == pytest.approx((2 * 30 + 10 * 20) / 50)


def test_eval_scores_their_intervals_and_the_difference_to_the_best_fixed_gamma():
    steps = np.arange(1, 11) * 100.0
    assert stats.eval_score(steps, np.arange(10.0)) == 8.5  # evaluations at 900 and 1000
    evals = {"adaptive": {s: (steps, np.full(10, 10.0 + s)) for s in range(1, 6)},
             "fixed0.9": {s: (steps, np.full(10, 5.0 + s)) for s in range(1, 6)},
             "fixed0.5": {s: (steps, np.full(10, 1.0 + 0.1 * s)) for s in range(1, 6)}}
    table = tables.eval_table("tetris", evals, left_out=2)
    low, high = stats.t_interval([11.0, 12, 13, 14, 15])
    assert f"| adaptive (5 seeds) | 13 [{low:.4g}, {high:.4g}] |" in table and "| γ = 0.9 (5 seeds) | 8 [" in table
    # the seeds move together (r = 1): the paired reading
    assert "(γ = 0.9): paired +5 [" in table and "**adaptive higher**" in table and "2 unfinished runs left out" in table
    # started: at least 5% of the best mean (13): 0.65; gamma = 0.5's seeds score 1.1-1.5, all started
    assert "| 5 of 5 | +0% | 1.1, 1.2, 1.3, 1.4, 1.5 |" in table  # constant curves: no rise
    evals["fixed0.5"] = {s: (steps, np.full(10, 0.1 * s)) for s in range(1, 6)}  # 0.1-0.5: none above 0.65
    assert "| 0 of 5 | +0% | 0.1, 0.2, 0.3, 0.4, 0.5 |" in tables.eval_table("tetris", evals)
    # rise: S(B) averages the evaluations at 900 and 1000, S(0.8 B) those in (640, 800]: 700 and 800
    rising = {1: (steps, np.arange(1, 11.0)), 2: (steps, 2 * np.arange(1, 11.0))}
    now, before = (9.5 + 19) / 2, (7.5 + 15) / 2
    assert stats.last_rise(rising) == pytest.approx((now - before) / now)
    assert (f"| +{(now - before) / now:.0%} | 9.5, 19 |"
            in tables.eval_table("tetris", {"fixed0.5": rising}))
    # no evaluation before the window
    assert stats.last_rise({1: (np.array([900.0, 1000.0]), np.ones(2))}) is None


def test_take_off_table_by_hand():
    steps = np.arange(1, 11) * 100.0
    late = np.r_[np.zeros(7), np.full(3, 20.0)]  # takes off at 800; score 20, S(0.8 B) = (0 + 20) / 2 = 10: +50%
    evals = {"fixed0.9": {1: (steps, np.full(10, 20.0)), 2: (steps, late)}, "fixed0.99": {1: (steps, np.full(10, 0.5))}}
    # best mean score 20, so taking off needs 5; gamma = 0.99's 0.5 never does
    assert stats.take_off_step(steps, late, 5.0) == 800.0
    assert stats.take_off_step(steps, late, 25.0) is None
    table = tables.take_off_table(evals, 0.25 * 20)
    assert "| γ = 0.9 | 100: 20 (+0%) | 800: 20 (+50%) |" in table and "| γ = 0.99 | –: 0.5 (+0%) |  |" in table
    assert "at least 25% of the best setting's mean (5;" in table
    spread = {"fixed0.5": {1: (steps, np.ones(10)), 2: (steps, np.full(10, 3.0))}}
    assert "20% needs" in tables.eval_table("tetris", spread)
    low, high = stats.difference_ci([1.0, 2, 3], [1.0, 2, 3])
    assert low < 0 < high
    same = {1: 1.0, 2: 2.0, 3: 3.0}
    assert stats.compare(same, same)["sign"] == 0
    assert stats.compare({1: 11.0, 2: 12.0, 3: 13.0}, same)["sign"] == 1
    # resolved only where both intervals exclude 0
    assert stats.interval_sign((1, 2), (-1, 2)) == 0 and stats.interval_sign((1, 2), (0.5, 2)) == 1
    assert stats.interval_sign((-2, -1), (-3, 0.1)) == 0
    assert stats.interval_sign((-2, -1), (-3, -0.1)) == -1
    # t_2 x 1 / sqrt(3) = 2.48 > 2; t_3 x 1 / 2 = 1.59 <= 2
    assert stats.seeds_for_precision([9.0, 10, 11]) == 4
    # half-width 0.5 needs (2 x 1 / 0.5)^2 and more
    assert stats.seeds_for_precision([9.0, 10, 11], target=0.05) > 16
    assert stats.seeds_for_precision([0.0, 0.0]) == math.inf


def test_t_quantiles_and_intervals_by_known_values():
    assert stats.t_quantile(0.975, 1) == pytest.approx(12.706, abs=2e-3)
    assert stats.t_quantile(0.975, 4) == pytest.approx(2.776, abs=1e-3)
    assert stats.t_quantile(0.975, 1000) == pytest.approx(1.962, abs=1e-3)
    low, high = stats.t_interval([1.0, 2, 3, 4, 5])  # mean 3, sd 1.581: 3 ± 2.776 x 0.7071
    assert (low, high) == pytest.approx((3 - 1.9630, 3 + 1.9630), abs=1e-3)
    # Welch with equal sizes and variances: df = 2 (n - 1), the pooled t interval
    low, high = stats.welch_interval([1.0, 2, 3, 4, 5], [0.0, 1, 2, 3, 4])
    assert (low, high) == pytest.approx((1 - 2.306 * 1.0, 1 + 2.306 * 1.0), abs=2e-3)


def test_pilot_flatness_and_its_table(tmp_path):
    import pilot
    steps = np.arange(1, 61) * 5000.0
    line = steps / 1e4  # through 0: S(B) is proportional to B, the last 20% always adds a fifth
    assert pilot.score(steps, line, 100_000) == pytest.approx(np.mean([8.5, 9, 9.5, 10]))
    assert pilot.rise(steps, line, 100_000) == pytest.approx(1 - np.mean([6.5, 7, 7.5, 8]) / 9.25)
    assert pilot.rise(steps, line, 400_000) is None  # past the run's end
    budgets = [60_000, 90_000, 120_000, 150_000, 180_000, 240_000, 300_000]
    assert pilot.flat_from(steps, line, budgets) is None
    saturating = 10 * (1 - np.exp(-steps / 30_000))
    flat = pilot.flat_from(steps, saturating, budgets)
    assert flat == min(b for b in budgets if pilot.rise(steps, saturating, b) < pilot.FLAT)  # and stays flat
    assert pilot.flat_from(steps[steps <= flat], saturating[steps <= flat], budgets) is None  # no next budget
    step_up = np.where(steps <= 70_000, 1.0, 2.0)  # flat at 60k, then a jump: flat from 120k, not 60k
    assert pilot.rise(steps, step_up, 60_000) == 0 and pilot.rise(steps, step_up, 90_000) == 0.5
    assert pilot.flat_from(steps, step_up, budgets) == 120_000
    as_runs = [("a", "a", steps, saturating, 1, 300_000, None), ("b", "b", steps, step_up, 1, 300_000, None),
               ("c", "c", steps, 0.01 * step_up, 1, 300_000, None)]  # c: 0.1% of the best, never started
    assert pilot.pilot_flat(as_runs, 60_000) == max(flat, 120_000)
    assert [r[0] for r in pilot.started(as_runs, 120_000)] == ["a", "b"]
    run = tmp_path / "pilot_arm_continuing" / "run"
    run.mkdir(parents=True)
    (run / "args.json").write_text(json.dumps({**vars(sac_adg.Args()), "gamma": "0.75", "seed": 1}))
    write_csv(run / "evals.csv", sac_adg.LOG_COLUMNS["evals"],
              [{"global_step": int(s), "episode": 0, "paths": v, "train_cpu_s": s / 200} for s, v in zip(steps, saturating)])
    pilot.main(["--data", str(tmp_path), "--out", str(tmp_path)])
    table = (tmp_path / "pilot.md").read_text()
    assert "| γ = 0.75 | " in table and f"Every started run flat from **{pilot.budget_label(flat)}** or earlier" in table
    runs = 5 * len(pilot.grid.GRIDS["arm_continuing"]["gammas"])  # cost: 1/200 CPU-s per step, flat budget
    assert f"| arm_continuing | {runs} | `pilot_arm_continuing`: γ = 0.75 " in table
    assert f" | {pilot.budget_label(flat)} | {runs * flat / 200 / 3600:.1f} |" in table
    assert (tmp_path / "fig_pilot.png").stat().st_size > 1000
    assert "| straight line" not in table  # no reference logs, no reference rows
    # the reference controllers' rows on the pilot's episodes: seed 1's mean, at every budget
    references = tmp_path / "pilot_arm_continuing" / "references"
    references.mkdir()
    write_csv(references / "grid_planner__s1.csv", ["episode", "paths"],
              [{"episode": 0, "paths": 250}, {"episode": 1, "paths": 260}])
    write_csv(references / "grid_planner__s2.csv", ["episode", "paths"], [{"episode": 0, "paths": 1}])
    pilot.main(["--data", str(tmp_path), "--out", str(tmp_path)])
    table = (tmp_path / "pilot.md").read_text()
    budgets_shown = table.split("| γ = 0.75 | ")[1].split("\n")[0].count("(")
    assert "| grid planner (ceiling, no learning) | " + " | ".join(["255"] * budgets_shown) in table
    assert "| straight line" not in table
    # a planning pilot's borrowed run (the search's, same command) is read from its own folder,
    # and the grid's budget row is the newer pilot's
    borrowed = tmp_path / pilot.BORROWED["pilot_planning_episodic"]["fixed0.98"]
    borrowed.mkdir(parents=True)
    (borrowed / "args.json").write_text(json.dumps({**vars(sac_adg.Args()), "gamma": "0.98", "seed": 1}))
    write_csv(borrowed / "evals.csv", sac_adg.LOG_COLUMNS["evals"],
              [{"global_step": int(s), "episode": 0, "goal_reached": v / 20, "train_cpu_s": s / 200}
               for s, v in zip(steps, saturating)])
    (tmp_path / "pilot_arm_episodic" / "run").mkdir(parents=True)
    (tmp_path / "pilot_arm_episodic" / "run" / "args.json").write_text((run / "args.json").read_text())
    write_csv(tmp_path / "pilot_arm_episodic" / "run" / "evals.csv", sac_adg.LOG_COLUMNS["evals"],
              [{"global_step": int(s), "episode": 0, "goal_reached": 0.5, "train_cpu_s": s / 200} for s in steps])
    pilot.main(["--data", str(tmp_path), "--out", str(tmp_path)])
    table = (tmp_path / "pilot.md").read_text()
    assert "| γ = 0.98 (the run of search_arm_episodic) | " in table
    assert "| arm_episodic | 30 | `pilot_planning_episodic`: γ = 0.98 (the run of" in table
    assert "`pilot_arm_episodic`: " not in table  # its table stays, its budget row gives way
    assert "(`pilot_arm_episodic`, seed 1)" in table


def table_of(results):
    """The full claims table of results, as make_figures.py builds it."""
    return claims.claims_table(*claims.claim_rows(results))


def test_a_task_where_no_setting_rises_above_the_floor_gets_no_verdicts():
    """The arm's claims rank settings: where none is resolved above the straight line on the same
    seeds' episodes, every claim of that task reads "no verdict: no setting learns", while the
    same scores over a lower floor get the rules' verdicts."""
    seeds = range(1, 6)
    finals = {"adaptive": {s: 0.76 for s in seeds}}
    scores = {"adaptive": {s: 1.0 + 0.1 * s for s in seeds},
              "fixed0.75": {s: 1.2 + 0.1 * ((s * 3) % 5) for s in seeds},
              "fixed0.99": {s: 0.1 + 0.05 * ((s * 2) % 5) for s in seeds}}
    results = {"arm_continuing": (scores, finals)}
    at_the_floor = {s: 1.5 for s in seeds}  # above every setting but 0.75 and adaptive, level
    rows, _ = claims.claim_rows(results, {"arm_continuing": at_the_floor})
    assert len(rows) == 3
    assert all(r["verdict"] == "no verdict: no setting learns (none is resolved above the "
               "straight line, 1.5)" for r in rows)
    brief = claims.claims_brief(rows)
    assert "| **no verdict**: no setting learns (none is resolved above the straight line, 1.5) |" in brief
    low_floor = {s: 0.2 for s in seeds}  # every setting but 0.99 (level with it) above it
    rows, _ = claims.claim_rows(results, {"arm_continuing": low_floor})
    assert not any(r["verdict"].startswith("no verdict") for r in rows)
    assert rows == claims.claim_rows(results)[0]  # the rules' own verdicts
    assert claims.learners(scores, low_floor) == ["adaptive", "fixed0.75"]


def test_the_claims_table_gives_verdicts_only_where_the_interval_allows():
    seeds = range(1, 6)
    # each call puts the seeds in another order, so that no two settings' seed scores correlate
    # (|r| <= 0.7): the claims read these made-up settings unpaired
    orders = itertools.cycle([(1, 2, 3, 4, 5), (3, 5, 1, 4, 2), (5, 1, 4, 2, 3), (2, 4, 5, 3, 1)])
    def scores(centre, spread=1.0):
        return [centre + spread * (s - 3) for s in next(orders)]
    finals = {"adaptive": {s: 0.76 + 0.01 * (s - 3) for s in seeds}}
    results = {"tetris": ({"adaptive": scores(20), "fixed0.75": scores(10), "fixed0.99": scores(5)}, finals),
               "arm_episodic": ({"adaptive": scores(0.9, 0.01), "fixed0.98": scores(0.91, 0.01),
                                 "fixed0.5": scores(0.5, 0.01)}, {"adaptive": {s: 0.6 for s in seeds}}),
               "arm_continuing": ({"adaptive": scores(10, 2), "fixed0.75": scores(11, 2), "fixed0.99": scores(2)}, finals)}
    table = table_of(results)
    assert "adaptive − it: paired" not in table  # no pair of these settings correlates
    rows = {tuple(r.split(" | ")[:2]): r.split(" | ")[-1] for r in table.splitlines() if r.startswith("| ")}
    assert rows[("| adaptive beats every fixed γ", "Tetris")].startswith("holds")
    assert rows[("| adaptive is near the best fixed γ", "episodic arm")].startswith("holds")
    assert rows[("| adaptive beats every fixed γ", "continuing arm")].startswith("not resolved")
    assert rows[("| γ1 meets near the best fixed γ", "Tetris")].startswith("holds")  # 0.76: nearest 0.75
    assert rows[("| γ1 meets near the best fixed γ", "episodic arm")].startswith("fails: the nearest fixed γ, 0.5,")
    assert rows[("| γ = 0.99 is worst", "continuing arm")].startswith("holds")
    assert rows[("| the highest fixed γ is best", "episodic arm")] == "holds: γ = 0.98 has the best mean |"

    def verdicts(task, scores_by_setting, gamma1=finals):
        """{claim: verdict} of the claims table of one task."""
        table = table_of({task: (scores_by_setting, gamma1)})
        return {r.split(" | ")[0]: r.split(" | ")[-1] for r in table.splitlines()}

    low = {"adaptive": scores(0.9, 0.01), "fixed0.98": scores(0.5, 0.01), "fixed0.5": scores(0.91, 0.01)}
    rows = verdicts("arm_episodic", low)
    assert rows["| the highest fixed γ is best"] == "fails: below γ = 0.5 |"
    near = {"adaptive": [0.9, 1.0, 0.8, 0.95, 0.85], "fixed0.98": scores(0.9, 0.01), "fixed0.5": scores(0.5, 0.01)}
    rows = verdicts("arm_episodic", near)
    assert rows["| adaptive is near the best fixed γ"].startswith("not resolved: a CI reaches past ±10%")
    tied = {"adaptive": scores(9), "fixed0.75": scores(10), "fixed0.99": scores(9.5)}
    assert ("| not resolved: no fixed γ is resolved from the best |"
            in table_of({"tetris": (tied, finals)}))
    # gamma1 meets at 0.76, nearest 0.75, tied with the best (0.9); 0.99 is resolved below 0.9
    nearby = {"adaptive": scores(9), "fixed0.75": scores(9.5), "fixed0.9": scores(10), "fixed0.99": scores(1, 0.1)}
    rows = verdicts("tetris", nearby)
    assert rows["| γ1 meets near the best fixed γ"] == ("holds: the nearest fixed γ, 0.75, is tied with the best, 0.9; "
                                                       "resolved below it: 0.99 |")
    assert ("a fair coin's mean meeting point, 0.745 (nearest 0.75), would hold too |"
            in table_of({"tetris": (nearby, finals)}))
    far = {"adaptive": scores(9), "fixed0.75": scores(1, 0.1), "fixed0.9": scores(10), "fixed0.99": scores(9.5)}
    assert ("(nearest 0.75), would fail | holds: the nearest fixed γ, 0.9, is the best |"
            in table_of({"tetris": (far, {"adaptive": {s: 0.88 for s in seeds}})}))
    wide = {"adaptive": scores(10, 2), "fixed0.75": scores(30, 40), "fixed0.99": scores(2)}  # 0.75: high mean, wide
    rows = verdicts("arm_continuing", wide)
    assert rows["| γ = 0.99 is worst"] == ("not resolved: below 1 of 2 other settings, not resolved "
                                          "from γ = 0.75; seeds per setting to resolve it: 23 "
                                          "from γ = 0.75 |")
    swapped = {"adaptive": scores(10, 2), "fixed0.75": scores(1, 0.1), "fixed0.99": scores(5, 0.1)}
    rows = verdicts("arm_continuing", swapped)
    assert rows["| γ = 0.99 is worst"] == "fails: above γ = 0.75 |"


def test_near_the_best_counts_the_seeds_to_resolve_it_either_way():
    """An open 'near the best' verdict projects the seeds to the band's nearer edge: inside the
    band where adaptive is near, wholly below it where it is far below."""
    best = {1: 0.92, 2: 0.88, 3: 0.91, 4: 0.90, 5: 0.89}
    far = {1: 0.5, 2: 0.9, 3: 0.6, 4: 0.55, 5: 0.7}  # 0.25 below, the band is +-0.09
    finals = {"adaptive": {seed: 0.9 for seed in best}}
    table = table_of({"arm_episodic": ({"adaptive": far, "fixed0.98": best,
                                                   "fixed0.5": {s: 0.3 for s in best}}, finals)})
    row = next(r for r in table.splitlines() if r.startswith("| adaptive is near the best"))
    comparison = stats.compare(far, best)
    assert comparison["uses"] == "unpaired"
    band = 0.1 * np.mean(list(best.values()))
    lo, hi = comparison["welch"]
    assert lo < -band < hi  # open: the Welch interval reaches into the band
    n = stats.seeds_to_resolve(comparison, far, best, abs(band - abs(comparison["diff"])))
    assert 5 < n < 50  # a few more seeds would put it wholly below the band
    assert row.endswith(f"| not resolved: a CI reaches past ±10% of the best's score; seeds per "
                        f"setting to resolve it: {n} from γ = 0.98 |")
    # the margin to the band's far side is negative: the old projection said 'more than 1,000'
    assert stats.seeds_to_resolve(comparison, far, best, band - abs(comparison["diff"])) == math.inf


def test_non_training_share_from_the_grids_process_times(tmp_path):
    write_csv(tmp_path / "evals.csv", sac_adg.LOG_COLUMNS["evals"], [{"global_step": 5, "train_cpu_s": 90.0}])
    assert logs.non_training_share(tmp_path) is None  # no final.json, no process_cpu.csv
    (tmp_path / "final.json").write_text("{}")
    (tmp_path / "process_cpu.csv").write_text("returncode,cpu_s,wall_s,start_step\n0,40.0,41,0\n0,60.0,61,3\n")
    # stopped, resumed: both processes timed
    assert logs.non_training_share(tmp_path) == pytest.approx(0.1)
    (tmp_path / "process_cpu.csv").write_text("returncode,cpu_s,wall_s,start_step\n0,60.0,61,3\n")
    assert logs.non_training_share(tmp_path) is None  # the first process was not timed
    (tmp_path / "process_cpu.csv").write_text("returncode,cpu_s,wall_s,start_step\n0,-0.0,2240.9,0\n")
    assert logs.non_training_share(tmp_path) is None  # a long process logged at no CPU: not timed
    (tmp_path / "process_cpu.csv").write_text("returncode,cpu_s,wall_s,start_step\n0,60.0,61,0\n")
    assert logs.non_training_share(tmp_path) is None  # 90 s of training in 60 s: one ran elsewhere


# ---- the README's copies of the script's tables ---------------------------------------------------
def test_the_provenance_table_lists_revisions_and_cpus_and_says_not_recorded(tmp_path):
    """Per grid: the code revisions and CPUs its runs came from (made_by.json, a run counted once
    under each revision and CPU of its sessions), 'not recorded' for a run made before the record,
    and the runs resumed (made_by.json, else a process of process_cpu.csv that started after step 0)."""
    def evaluated_run(name, made_by=None, processes=None):
        run = tmp_path / "arm_episodic" / name
        run.mkdir(parents=True)
        write_csv(run / "evals.csv", ["global_step", "train_cpu_s"], [{"global_step": 10, "train_cpu_s": 1}])
        if made_by is not None:
            (run / "made_by.json").write_text(json.dumps(made_by))
        if processes is not None:
            (run / "process_cpu.csv").write_text(processes)

    def session(commit, changed, cpu, **step):
        return {**step, "commit": commit, "tree_changed": changed, "cpu": cpu}

    intel, amd = "Intel(R) Xeon(R) CPU @ 2.20GHz", "AMD EPYC 7B13"
    evaluated_run("old", processes="returncode,cpu_s,wall_s,start_step\n130,5,5,0\n0,50,50,4096\n")
    evaluated_run("old_whole", processes="returncode,cpu_s,wall_s,start_step\n0,50,50,0\n")
    evaluated_run("new", {"resumed": False, "sessions": [session("a" * 40, False, intel, started_at_step=0)]})
    evaluated_run("moved", {"resumed": True, "sessions": [session("a" * 40, False, intel, started_at_step=0),
                                                          session("b" * 40, True, amd, resumed_at_step=99)]})
    evaluated_run("copied", {"resumed": False, "sessions": [session("unknown", "unknown", amd,
                                                                    started_at_step=0)]})
    table = tables.provenance_table(tmp_path)
    assert table.startswith("### What made the grids' runs\n")
    assert ("| arm_episodic | 5 | aaaaaaa (2), not recorded (2), bbbbbbb with uncommitted changes (1), "
            f"unknown (1) | {amd} (2), {intel} (2), not recorded (2) | 2 |") in table
    assert tables.provenance_table(tmp_path / "nothing") == ""  # no grid: no section
    # where made_by.json names the kernels' instruction set, one CPU name splits by it
    evaluated_run("avx512", {"resumed": False, "sessions": [
        {**session("c" * 40, False, amd, started_at_step=0), "cpu_kernels": "AVX512"}]})
    table = tables.provenance_table(tmp_path)
    assert f"| {amd} (2), {intel} (2), not recorded (2), {amd} (AVX512) (1) |" in table


def test_sync_readme_replaces_marked_blocks_and_names_a_missing_section(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "t.md").write_text("# T\n\n### A\n\n| a |\n|---|\n| 1 |\n\n### B\n\nb\n")
    block = '<!-- copied by make_figures.py --readme from figures/t.md, "{}" -->\nstale\n<!-- end of copy -->'
    text = "intro\n" + block.format("A") + "\nmiddle\n" + block.format("B") + "\nend\n"
    synced = tables.sync_readme(text, tmp_path)
    assert synced == ("intro\n" + block.format("A").replace("stale\n", "| a |\n|---|\n| 1 |\n") + "\nmiddle\n"
                      + block.format("B").replace("stale\n", "b\n") + "\nend\n")
    assert tables.sync_readme(synced, tmp_path) == synced
    with pytest.raises(ValueError, match='figures/t.md, "C"'):
        tables.sync_readme(block.format("C"), tmp_path)


def test_the_readme_tables_are_copies_of_the_committed_tables():
    """Every marked table in README.md and docs/*.md is word for word the section of tables.md or
    pilot.md it names: run `python figures/make_figures.py --readme` after collecting runs."""
    files = tables.documents(ROOT)
    assert ROOT / "README.md" in files and ROOT / "docs" / "results.md" in files
    copies = {path.relative_to(ROOT).as_posix(): tables.COPY.findall(path.read_text())
              for path in files}
    assert copies["README.md"], "README.md has no copied tables (the claims table)"
    assert copies["docs/results.md"], "docs/results.md has no copied tables"
    for path in files:
        text = path.read_text()
        assert tables.sync_readme(text, ROOT) == text, (
            f"{path.relative_to(ROOT)} is behind figures/: run make_figures.py --readme")


def test_reference_controllers_stand_in_the_eval_table_on_the_runs_seeds(tmp_path):
    """figures/references.py's logs: one score per seed (the mean of the task's measure over the
    seed's evaluation episodes), read for the finished runs' seeds only."""
    for seed, successes in ((1, 1), (2, 2), (9, 0)):
        path = tmp_path / "references" / f"straight_line__s{seed}.csv"
        path.parent.mkdir(exist_ok=True)
        lines = ["episode,episode_return,goal_reached,collision,paths,length,capped"]
        lines += [f"{k},0,{int(k < successes)},0,0,10,False" for k in range(2)]
        path.write_text("\n".join(lines) + "\n")
    refs = logs.read_references(tmp_path, "arm_episodic")
    assert refs == {"straight line (floor, no learning)": {1: 0.5, 2: 1.0, 9: 0.0}}
    steps = np.arange(1, 11) * 100.0
    evals = {"fixed0.98": {s: (steps, np.full(10, 0.9)) for s in (1, 2)}}
    table = tables.eval_table("arm_episodic", evals, references=refs)
    low, high = stats.t_interval([0.5, 1.0])
    assert (f"| straight line (floor, no learning) (2 seeds) | 0.75 [{low:.4g}, {high:.4g}] | – | – | – "
            f"| 0.5, 1 |") in table


def test_episode_ends_counts_the_eval_window_and_the_references(tmp_path):
    columns = ["global_step", "episode", "episode_return", "goal_reached", "collision", "paths",
               "length", "capped", "train_cpu_s"]
    def run(name, gamma, seed, rows, finished=True):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "args.json").write_text(json.dumps({"gamma": gamma, "seed": seed}))
        write_csv(folder / "evals.csv", columns, rows)
        if finished:
            (folder / "final.json").write_text("{}")
    early = {"global_step": 100, "collision": 1, "paths": 9, "length": 10, "capped": False}
    crashed = {"global_step": 500, "collision": 1, "paths": 2, "length": 40, "capped": False}
    parked = {"global_step": 500, "collision": 0, "paths": 1, "length": 1000, "capped": True}
    run("a", "0.9", 1, [early, crashed, parked])  # the step-100 episode is outside the last 20%
    run("b", "0.9", 2, [dict(crashed, global_step=1000)])
    run("c", "0.9", 3, [parked], finished=False)  # unfinished: left out
    (tmp_path / "references").mkdir()
    (tmp_path / "references" / "straight_line__s1.csv").write_text(
        "episode,episode_return,goal_reached,collision,paths,length,capped\n"
        "0,3,1,1,3,20,False\n1,1,1,1,1,30,False\n")
    ends = logs.episode_ends(tmp_path, 0.2)
    assert ends == {"fixed0.9": [3, 2, 1, 1080, 5],
                    "straight line (floor, no learning)": [2, 2, 0, 50, 4]}
    table = tables.episode_ends_table(ends, 1000)
    assert "| γ = 0.9 | 3 | 67% | 33% | 4.63 |" in table  # 5 paths in 1,080 steps
    assert "| straight line (floor, no learning) | 2 | 100% | 0% | 80 |" in table
    assert "1,000-step cap" in table
    # training episodes: the last 10% of each finished run's episodes.csv, beside the evaluation's
    training_columns = ["global_step", "episode_return", "length", "goal_reached", "collision",
                        "paths"]
    crash = {"global_step": 0, "episode_return": 0, "length": 50, "goal_reached": 1,
             "collision": 1, "paths": 3}
    stop = dict(crash, length=200, collision=0, paths=1)
    write_csv(tmp_path / "a" / "episodes.csv", training_columns, [crash] * 9 + [stop] * 10)
    write_csv(tmp_path / "c" / "episodes.csv", training_columns, [crash] * 10)  # unfinished
    for name in ("a", "c"):  # load_task reads a run that has logged an update
        write_csv(tmp_path / name / "updates.csv", ["global_step", "gamma1"],
                  [{"global_step": 100, "gamma1": 0.9}])
    runs, unfinished, _ = logs.load_task(tmp_path)
    # the last 10 of a's 19 episodes: the 10 stops
    trained = logs.training_ends(runs, unfinished, 0.5)
    assert trained == {"fixed0.9": [10, 0, 2000, 10]}
    # the last 12: 2 crashes and the 10 stops
    trained = logs.training_ends(runs, unfinished, 0.6)
    assert trained == {"fixed0.9": [12, 2, 2100, 16]}
    table = tables.episode_ends_table(ends, 1000, trained)
    assert "| γ = 0.9 | 3 | 67% | 33% | 4.63 | 17% | 7.62 |" in table  # 16 paths in 2,100 steps
    assert "| straight line (floor, no learning) | 2 | 100% | 0% | 80 | – | – |" in table


def test_the_take_off_caption_names_a_floor_above_its_threshold():
    steps = np.arange(1, 11) * 100.0
    evals = {"fixed0.75": {1: (steps, np.full(10, 1.0))}}
    low = tables.take_off_table(evals, 0.25, floor=0.6)
    assert "scores 0.6 on the same episodes, above that threshold" in low
    assert "need not plan" not in tables.take_off_table(evals, 4.0, floor=0.6)
    assert "need not plan" not in tables.take_off_table(evals, 0.25)


def test_the_continuing_eval_caption_names_the_runs_training_cut():
    steps = np.arange(1, 11) * 100.0
    evals = {"fixed0.75": {s: (steps, np.full(10, 2.0)) for s in (1, 2)}}
    cut = tables.eval_table("arm_continuing", evals, episodes=10, cap=5000, training_cut=200)
    assert "episodes cut at 5,000 steps; training episodes cut at 200 steps, bootstrapped" in cut
    whole = tables.eval_table("arm_continuing", evals, episodes=10, cap=5000)
    assert "training episodes run to the env's time limit" in whole


def kept_figures(monkeypatch):
    """The figures plots.py draws, kept open instead of closed after saving, in order."""
    import plots
    kept = []
    monkeypatch.setattr(plots.plt, "close", kept.append)
    return kept


def legend_colours(fig):
    """{legend label: colour of its line} of every legend in `fig`."""
    import matplotlib.colors
    found = {}
    for legend in [ax.get_legend() for ax in fig.axes] + list(fig.legends):
        if legend is None:
            continue
        for handle, text in zip(legend.legend_handles, legend.get_texts()):
            if hasattr(handle, "get_color"):
                found[text.get_text()] = matplotlib.colors.to_hex(handle.get_color())
    return found


def title_colours(fig):
    """{panel title: its colour} of every visible panel in `fig` (the training figures name a
    setting in its panel's title, in its colour)."""
    import matplotlib.colors
    return {ax.get_title(): matplotlib.colors.to_hex(ax.title.get_color()) for ax in fig.axes
            if ax.get_visible()}


def test_a_gamma_has_one_colour_whatever_settings_a_figure_has(tmp_path, monkeypatch):
    """Issue 27: γ = 0.9 had Figure 8's third colour and Figure 14's fourth. Now every γ of the
    grids has its own colour, the same beside any other settings, apart from adaptive's,
    increasing's and the reference lines'."""
    import matplotlib.colors
    import plots
    grid_gammas = sorted({float(k[5:]) for by_task in tasks.PAPER.values() for k in by_task
                          if k.startswith("fixed")} | {0.85})
    colours = [plots.color(f"fixed{g!r}") for g in grid_gammas]
    assert len(set(colours)) == len(grid_gammas) == 8
    others = [plots.color(s) for s in ("adaptive", "adaptive_td", "increasing")]
    others += [line["color"] for line in plots.REFERENCE_STYLES.values()]
    assert not set(colours) & set(others)
    assert plots.color("fixed0.95") == plots.color("fixed0.95", ["fixed0.5", "fixed0.99"])
    assert plots.color("fixed0.95") not in colours
    rng = np.random.default_rng(0)
    grids = {"a": ["adaptive", "fixed0.99", "fixed0.9", "fixed0.5"],
             "b": ["increasing", "fixed0.9", "fixed0.85", "fixed0.75"]}
    kept = kept_figures(monkeypatch)
    for grid, modes in grids.items():
        for mode in modes:
            fake_run(tmp_path / grid, "tetris", mode, 1, rng)
        runs, _, _ = logs.load_task(tmp_path / grid / "tetris")
        counts = {setting: "1 seed" for setting in runs}
        plots.curve_figure("tetris", runs, tmp_path, counts=counts)
        plots.gamma_figure("tetris", runs, tmp_path)
    first, second = title_colours(kept[0]), title_colours(kept[2])
    first_gamma, second_gamma = legend_colours(kept[1]), legend_colours(kept[3])
    want = matplotlib.colors.to_hex(plots.GAMMA_COLORS[0.9])
    assert first["γ = 0.9 (1 seed)"] == second["γ = 0.9 (1 seed)"] == want
    assert first_gamma["γ = 0.9"] == second_gamma["γ = 0.9"] == want
    assert kept[0].axes[0].get_xlabel() == "placements"  # Tetris counts placements
    assert kept[1].axes[0].get_xlabel() == "placements (log scale)"


def test_the_eval_panel_spans_what_the_eval_scores_rest_on():
    """Figure 12's panel spanned 0-1 for scores between 0.8 and 0.95: the axis spans what it is
    given and the reference lines near it, and leaves out (but names) a line far above."""
    import plots
    bottom, top, within = plots.zoomed_range([0.83, 0.9, 0.95], {"floor": 0.928, "ceiling": 1.0})
    assert 0.7 < bottom < 0.83 and 1.0 < top < 1.05 and set(within) == {"floor", "ceiling"}
    bottom, top, within = plots.zoomed_range([0.0, 12.0, 28.0], {"floor": 17.5, "ceiling": 187})
    assert bottom <= 0 and top < 40 and set(within) == {"floor"}


def outlier_evals():
    """Issue 39: Figure 8 cut its y axis at ~131 and hid adaptive's two best seeds (133.9,
    160.7). Four adaptive seeds near 80, one far above, and a fixed γ below."""
    steps = np.arange(1, 11) * 100.0
    evals = {"adaptive": {s: (steps, np.linspace(0, 80, 10) + s) for s in (1, 2, 3, 4)},
             "fixed0.7": {s: (steps, np.linspace(0, 60, 10) + s) for s in (1, 2, 3)}}
    evals["adaptive"][5] = (steps, np.linspace(0, 160, 10))
    return evals


def read_caption(fig):
    """A figure's caption as a reader reads it, whatever its line breaks."""
    return " ".join(fig._suptitle.get_text().split())


def test_the_eval_range_holds_every_seeds_eval_score(tmp_path, monkeypatch):
    """No y-axis cut may hide a seed's eval score, nor an evaluation it is the mean of: the
    range function, and the drawn figure's panels, hold every one."""
    import plots
    evals = outlier_evals()
    inside, before = plots.eval_values(evals)
    assert len(inside) == 8 * 2 and len(before) == 8 * 8  # steps 900 and 1000 of each seed
    bottom, top, _ = plots.zoomed_range(inside, {})
    scores = [v for values in stats.eval_scores(evals).values() for v in values]
    assert bottom <= min(scores) and max(scores) <= top
    assert bottom <= min(inside) and max(inside) == 160 <= top
    kept = kept_figures(monkeypatch)
    counts = {setting: f"{len(by_seed)} seeds" for setting, by_seed in evals.items()}
    plots.eval_figure("tetris", evals, tmp_path, counts=counts)
    fig = kept[0]
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 3  # a panel per setting and the eval scores'
    for ax in shown:
        low, high = ax.get_ylim()
        assert low <= min(inside) and max(inside) <= high, ax.get_title()
    side = shown[-1]
    dots = np.concatenate([c.get_offsets()[:, 1] for c in side.collections
                           if len(c.get_offsets()) > 1])
    assert sorted(dots) == sorted(scores)  # each seed's eval score drawn as a dot
    below = sum(value < side.get_ylim()[0] for value in before)
    caption = read_caption(fig)
    assert f"in the window (of the earlier ones, {below} run below it)" in caption


def test_the_eval_caption_counts_earlier_evaluations_off_the_axis(tmp_path, monkeypatch):
    """Where the axis zooms to the window (scores near 0.9), earlier evaluations below it are
    counted in the caption, not hidden silently."""
    import plots
    kept = kept_figures(monkeypatch)
    steps = np.arange(1, 11) * 100.0
    rising = np.array([0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 0.9, 0.9, 0.92, 0.94])
    evals = {"fixed0.98": {s: (steps, rising - 0.01 * s) for s in (1, 2, 3)}}
    plots.eval_figure("arm_episodic", evals, tmp_path, counts={"fixed0.98": "3 seeds"})
    caption = read_caption(kept[0])
    assert kept[0].axes[0].get_ylim()[0] > 0.5
    assert "(of the earlier ones, 15 run below it)" in caption
    assert "clipped to [0, 1] (a success ratio)" in caption


def band_and_bar_ys(fig):
    """The y values of every band (fill_between) and every error bar drawn in `fig`, one array
    per band or bar."""
    ys = []
    for ax in fig.axes:
        for collection in ax.collections:
            if hasattr(collection, "get_segments") and len(collection.get_segments()):
                ys += [seg[:, 1] for seg in collection.get_segments()]
            elif hasattr(collection, "get_paths") and not hasattr(collection, "get_offsets"):
                ys += [path.vertices[:, 1] for path in collection.get_paths()]
    return ys


def band_and_bar_lows(fig):
    """The lowest point of every band and every error bar drawn in `fig`."""
    return [y.min() for y in band_and_bar_ys(fig)]


def band_and_bar_highs(fig):
    """The highest point of every band and every error bar drawn in `fig`."""
    return [y.max() for y in band_and_bar_ys(fig)]


def test_a_counts_band_and_bar_never_go_below_0(tmp_path, monkeypatch):
    """Figure 14's t bands reached below 0 paths: seeds at 0 and one far above give a t
    interval below 0; bands and bars are clipped at 0, and a success ratio's to [0, 1]."""
    import plots
    steps = np.arange(1, 11) * 100.0
    spread = {1: 0.0, 2: 0.0, 3: 0.0, 4: 3.0}
    evals = {"fixed0.99": {s: (steps, np.full(10, v)) for s, v in spread.items()}}
    low, _ = stats.t_interval(list(spread.values()))
    assert low < 0  # what the figure used to draw
    assert plots.score_interval("arm_continuing", list(spread.values()))[0] == 0
    kept = kept_figures(monkeypatch)
    plots.eval_figure("arm_continuing", evals, tmp_path, counts={"fixed0.99": "4 seeds"})
    lows = band_and_bar_lows(kept[0])
    assert lows and min(lows) == 0
    assert "clipped at 0 (paths cannot be negative)" in read_caption(kept[0])
    ratios = {1: 1.0, 2: 1.0, 3: 1.0, 4: 0.4}
    assert plots.score_interval("arm_episodic", list(ratios.values()))[1] == 1
    band = plots.clip_to_measure("arm_episodic", stats.t_interval(list(ratios.values())))
    assert band[0] >= 0 and band[1] == 1


def test_the_eval_figure_draws_a_panel_per_setting_bands_dots_and_bars(tmp_path, monkeypatch):
    """Figure 14's six overlapping bands: now a panel per setting on shared axes, adaptive's
    mean faint in the others, each setting's eval score with the table's t CI and its seeds'
    scores in the last panel, and a reference line far above named in the legend."""
    import plots
    kept = kept_figures(monkeypatch)
    steps = np.arange(1, 11) * 100.0
    evals = {"adaptive": {s: (steps, np.linspace(0, 10, 10) + s) for s in (1, 2, 3)},
             "fixed0.99": {s: (steps, np.zeros(10)) for s in (1, 2, 3)},
             "fixed0.75": {s: (steps, np.linspace(0, 20, 10) + s) for s in (1, 2, 3)}}
    counts = {setting: "3 seeds" for setting in evals}
    plots.eval_figure("arm_continuing", evals, tmp_path, counts=counts,
                      references={"grid planner (ceiling, no learning)": {1: 187.0, 2: 187.0}})
    fig = kept[0]
    names = [text.get_text() for legend in fig.legends for text in legend.get_texts()]
    assert "grid planner (ceiling, no learning): 187, above the axis" in names
    assert "adaptive: its mean, faint in the other panels" in names
    panels = [ax for ax in fig.axes if ax.get_visible()]
    titles = [ax.get_title() for ax in panels]
    assert titles[:3] == ["adaptive (3 seeds)", "γ = 0.99 (3 seeds)", "γ = 0.75 (3 seeds)"]
    assert len({ax.get_ylim() for ax in panels}) == 1  # the same axes in every panel
    assert panels[0].get_xlabel() == "env steps" and panels[0].get_ylim()[1] < 40
    # adaptive's own panel has its seeds and mean; the others add adaptive's mean, faint
    assert len(panels[1].lines) == len(panels[0].lines) + 1
    low, high = stats.t_interval(np.array([np.mean(np.linspace(0, 20, 10)[8:]) + s
                                           for s in (1, 2, 3)]))
    side = panels[-1]
    bars = [c for c in side.collections if hasattr(c, "get_segments") and len(c.get_segments())]
    tops = sorted(max(seg[:, 1].max() for seg in bar.get_segments()) for bar in bars)
    assert abs(tops[-1] - high) < 1e-9


def smallest_printed_text(fig, width=9.0):
    """The smallest visible text of `fig` in points, printed `width` inches wide (about a README
    page)."""
    import matplotlib.text
    fig.canvas.draw()
    texts = [text for text in fig.findobj(matplotlib.text.Text)
             if text.get_visible() and text.get_text()]
    return min(text.get_fontsize() for text in texts) * width / fig.get_size_inches()[0]


def made_up_runs(task, levels, episodes=200):
    """{setting: {seed: (episodes, updates)}} as logs.load_task gives them: each seed's measure
    rising linearly to its level over `episodes` episodes, 10 steps apart (a success ratio: goals
    reached at that rate)."""
    steps = np.arange(1, episodes + 1) * 10.0
    runs = {}
    for setting, by_seed in levels.items():
        runs[setting] = {}
        for seed, level in by_seed.items():
            values = np.linspace(0, level, episodes)
            ep = {"global_step": steps, "weight": np.ones(episodes), "lines": values,
                  "paths": values,
                  "goal_reached": (np.arange(episodes) % 10 < 10 * level).astype(float)}
            runs[setting][seed] = (ep, {"global_step": steps[::10]})
    return runs


def test_the_training_figure_draws_a_panel_per_setting_with_every_seed(tmp_path, monkeypatch):
    """Issue 39: Figure 14's seven training bands overlapped unreadably. A panel per setting on
    one y range, each seed drawn (an outlier seed at 9 paths inside the axis), adaptive's mean
    faint in the others; the last panel holds each seed's training-table score and the table's
    bootstrap CI; no band or bar below 0 paths; legible at page width."""
    import plots
    levels = {"adaptive": {1: 1.0, 2: 1.2, 3: 0.8, 4: 9.0},
              "fixed0.99": {1: 0.0, 2: 0.0, 3: 0.0, 4: 3.0},
              "fixed0.75": {1: 1.0, 2: 1.1, 3: 0.9}}
    runs = made_up_runs("arm_continuing", levels)
    counts = {setting: f"{len(by_seed)} seeds" for setting, by_seed in runs.items()}
    kept = kept_figures(monkeypatch)
    path = plots.curve_figure("arm_continuing", runs, tmp_path, counts=counts)
    assert path.name == "fig14_continuing_paths.png" and path.stat().st_size > 1000
    fig = kept[0]
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 4  # a panel per setting and the scores'
    assert [ax.get_title() for ax in panels[:3]] == ["adaptive (4 seeds)", "γ = 0.99 (4 seeds)",
                                                    "γ = 0.75 (3 seeds)"]
    assert len({ax.get_ylim() for ax in panels}) == 1  # the same axes in every panel
    _, stack = plots.binned_curves("arm_continuing", runs["adaptive"])
    low, high = panels[0].get_ylim()
    assert low <= 0 and np.nanmax(stack) > 8 and np.nanmax(stack) <= high  # the outlier seed
    # adaptive's panel: a line per seed and its mean; the others add adaptive's mean, faint
    assert len(panels[0].lines) == 4 + 1 and len(panels[1].lines) == 4 + 2
    side = panels[-1]
    dots = np.concatenate([c.get_offsets()[:, 1] for c in side.collections
                           if len(c.get_offsets()) > 1])
    scores = [stats.training_score("arm_continuing", ep) for by_seed in runs.values()
              for ep, _ in by_seed.values()]
    assert sorted(dots) == pytest.approx(sorted(scores))
    fixed = [stats.training_score("arm_continuing", ep) for ep, _ in runs["fixed0.99"].values()]
    assert plots.training_interval("arm_continuing", fixed) == pytest.approx(
        stats.bootstrap_ci(fixed))  # the training table's interval
    lows = band_and_bar_lows(fig)
    assert lows and min(lows) >= 0
    caption = read_caption(fig)
    assert "clipped at 0 (paths cannot be negative)" in caption and "(Table 4)" in caption
    assert "adaptive: its mean, faint in the other panels" in [
        text.get_text() for legend in fig.legends for text in legend.get_texts()]
    assert smallest_printed_text(fig) >= 7
    # the paper's axis: the same panels, each seed against its own episodes
    plots.curve_figure("arm_continuing", runs, tmp_path, counts=counts, episode_axis=True)
    episodes = [ax for ax in kept[1].axes if ax.get_visible()]
    assert len(episodes) == 4 and episodes[0].get_xlabel() == "training episodes"
    assert (tmp_path / "fig14_continuing_paths_episodes.png").exists()


def test_a_ratios_training_band_and_bar_stay_in_0_to_1(tmp_path, monkeypatch):
    """The episodic arm's success ratio: every band and bar of its training figure within
    [0, 1], and the caption says what it is clipped to."""
    import plots
    runs = made_up_runs("arm_episodic", {"adaptive": {1: 1.0, 2: 1.0, 3: 0.3},
                                         "fixed0.98": {1: 0.0, 2: 0.0, 3: 0.6}})
    kept = kept_figures(monkeypatch)
    plots.curve_figure("arm_episodic", runs, tmp_path, counts={s: "3 seeds" for s in runs})
    fig = kept[0]
    assert min(band_and_bar_lows(fig)) >= 0 and max(band_and_bar_highs(fig)) <= 1
    assert "clipped to [0, 1] (a success ratio)" in read_caption(fig)
    assert plots.clip_to_measure("arm_episodic", np.array([-0.2, 1.3])).tolist() == [0, 1]


def test_the_move_order_strips_seed_labels_do_not_overlap(tmp_path, monkeypatch):
    """Issue 39: the Tetris strip's 15 seed labels sat on top of each other. Each panel's row
    labels are apart, every row of a 5-seed panel is labelled, and the text reads at page
    width."""
    import plots
    rng = np.random.default_rng(0)

    def rows(n):
        return [{"seed": seed, "moves": rng.random(50) < 0.7} for seed in range(1, n + 1)]

    groups = [("Tetris", "tetris", rows(15)), ("Episodic arm", "arm_episodic", rows(5)),
              ("Continuing arm", "arm_continuing", rows(5))]
    kept = kept_figures(monkeypatch)
    plots.move_order_figure(groups, tmp_path)
    fig = kept[0]
    assert smallest_printed_text(fig) >= 7
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_visible()]
    for ax in panels:
        labels = [label for label in ax.get_yticklabels() if label.get_text()]
        boxes = [label.get_window_extent(renderer) for label in labels]
        for a, b in itertools.combinations(boxes, 2):
            assert not a.overlaps(b), ax.get_title()
        assert labels[0].get_text() == "1"
    assert [label.get_text() for label in panels[1].get_yticklabels()] == list("12345")


def test_the_coin_flip_figure_stacks_close_meeting_points(tmp_path, monkeypatch):
    """Issue 39: 15 Tetris seeds' meeting points as lines drew over each other. A dot per seed,
    dots that would touch stacked: none overlaps another."""
    import plots
    assert plots.stacked_levels([0.9, 0.905, 0.95, 0.91, 0.9], 0.014) == [0, 2, 0, 3, 1]
    rng = np.random.default_rng(0)
    met = [0.9, 0.9, 0.905, 0.91, 0.93, 0.86] + list(0.88 + 0.03 * rng.random(9))
    rows = [{"meeting": m, "null": rng.normal(0.75, 0.03, 200)} for m in met]
    groups = [("Tetris", "tetris", rows), ("Episodic arm", "arm_episodic", rows[:5])]
    kept = kept_figures(monkeypatch)
    plots.coin_flip_figure(groups, tmp_path)
    fig = kept[0]
    fig.canvas.draw()
    dots = [c for c in fig.axes[0].collections if len(c.get_offsets())]
    assert len(dots) == 1 and len(dots[0].get_offsets()) == len(met)
    pixels = dots[0].get_offset_transform().transform(dots[0].get_offsets())
    diameter = np.sqrt(dots[0].get_sizes()[0]) * fig.dpi / 72
    for a, b in itertools.combinations(pixels, 2):
        assert np.hypot(*(a - b)) >= diameter
    assert smallest_printed_text(fig) >= 7


def test_the_console_says_in_a_few_lines_what_was_written(tmp_path, capsys):
    """Issue 27: the console had a line per seed's final γ1. A line per group of files now, no
    label twice; --verbose adds the final γ1 of each finished adaptive run under a header."""
    rng = np.random.default_rng(0)
    for task, modes in {"tetris": ["adaptive", "fixed0.7"], "arm_continuing": ["adaptive"]}.items():
        for mode in modes:
            for seed in (1, 2):
                fake_run(tmp_path / "data", task, mode, seed, rng)
                run = tmp_path / "data" / task / f"Env-v0__{mode}__s{seed}"
                measure = logs.EVAL_MEASURE[task]
                write_csv(run / "evals.csv", ["global_step", "episode", measure, "train_cpu_s"],
                          [{"global_step": 1000 * k, "episode": 0, measure: k + seed,
                            "train_cpu_s": k} for k in (1, 2, 3)])
                (run / "final.json").write_text("{}")
    out = tmp_path / "out"
    mf.main(["--data", str(tmp_path / "data"), "--out", str(out)])
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) <= 12 and len(set(printed)) == len(printed)
    assert not any("γ1" in line for line in printed)
    heads = [line.split(":")[0] for line in printed]
    assert len(set(heads)) == len(heads)
    mf.main(["--data", str(tmp_path / "data"), "--out", str(out), "--verbose"])
    verbose = capsys.readouterr().out.splitlines()
    assert verbose[:len(printed)] == printed
    assert verbose[len(printed)].startswith("final γ1 of each finished adaptive run")
    assert verbose[len(printed) + 1:] == ["  tetris, adaptive: s1 0.8000, s2 0.8000",
                                          "  arm_continuing, adaptive: s1 0.8000, s2 0.8000"]


# ---- paired comparisons: seed s gives every setting the same warm-up and evaluation episodes ------
# made-up seed scores where the answer is known: a seed effect shared by both settings, spread wide
SEED_EFFECT = {1: 10.0, 2: 50.0, 3: 20.0, 4: 80.0, 5: 40.0, 6: 65.0}
JITTER = {1: 0.1, 2: -0.2, 3: 0.0, 4: 0.2, 5: -0.1, 6: 0.05}


def test_a_shift_hidden_by_a_shared_seed_effect_is_resolved_paired_and_not_unpaired():
    a = {seed: effect + 1.0 + JITTER[seed] for seed, effect in SEED_EFFECT.items()}
    b = dict(SEED_EFFECT)
    c = stats.compare(a, b)
    assert c["uses"] == "paired" and c["r"] > 0.99 and c["r_interval"][0] > 0.9
    assert c["paired_diff"] == pytest.approx(1.0 + np.mean(list(JITTER.values())))
    assert c["paired_t"][0] > 0.7 and c["paired_t"][1] < 1.3 and c["paired_boot"][0] > 0.7
    assert c["sign"] == 1
    assert c["welch"][0] < -20 < 20 < c["welch"][1]  # unpaired, the seeds' spread hides it
    assert stats.interval_sign(c["welch"], c["boot"]) == 0
    assert stats.compare(b, a)["sign"] == -1


def test_settings_that_do_not_correlate_are_read_unpaired():
    a = {1: 12.0, 2: 9.0, 3: 11.0, 4: 10.0, 5: 13.0, 6: 8.0}
    b = {1: 5.0, 2: 7.0, 3: 4.0, 4: 6.0, 5: 5.5, 6: 6.5}  # r = -0.5 with a
    c = stats.compare(a, b)
    assert c["uses"] == "unpaired" and c["r_interval"][0] < 0
    assert c["sign"] == stats.interval_sign(c["welch"], c["boot"]) == 1
    assert c["diff"] == pytest.approx(np.mean(list(a.values())) - np.mean(list(b.values())))


def test_pairing_needs_four_shared_seeds():
    a = {seed: SEED_EFFECT[seed] + 1.0 + JITTER[seed] for seed in (1, 2, 3)}
    b = {seed: SEED_EFFECT[seed] for seed in (1, 2, 3)}
    c = stats.compare(a, b)
    assert c["r"] > 0.99 and c["r_interval"] == (-1.0, 1.0) and c["uses"] == "unpaired"
    # seeds 1-3 shared, 4-6 only in a: r over the shared seeds only
    a_more = {seed: SEED_EFFECT[seed] + 1.0 for seed in SEED_EFFECT}
    c = stats.compare(a_more, b)
    assert c["shared"] == [1, 2, 3] and c["uses"] == "unpaired"
    assert c["r"] == pytest.approx(np.corrcoef([a_more[s] for s in (1, 2, 3)],
                                               [b[s] for s in (1, 2, 3)])[0, 1])


def test_pairs_are_matched_by_seed_not_by_position():
    a = {seed: SEED_EFFECT[seed] + 1.0 + JITTER[seed] for seed in (6, 3, 1, 5, 2, 4)}
    b = {seed: SEED_EFFECT[seed] for seed in sorted(SEED_EFFECT)}
    c = stats.compare(a, b)
    assert c["uses"] == "paired" and c["sign"] == 1
    assert c["paired_diff"] == pytest.approx(1.0 + np.mean(list(JITTER.values())))


def standardized(values, mean, sd):
    """`values` moved and scaled to exactly this sample mean and sample sd (ddof 1)."""
    values = np.asarray(values, float)
    return mean + sd * (values - values.mean()) / values.std(ddof=1)


def test_seeds_to_resolve_is_where_the_interval_would_first_exclude_0():
    # unpaired, sd 1 on each side, a difference of 0.5: by the normal approximation about
    # 2 (1.96 / 0.5)^2 = 31 seeds each; the answer is exact where seeds of the same spread and
    # difference give a Welch interval that excludes 0 at n and not at n - 1
    base = [0.3, -1.2, 0.8, 1.5, -0.4, 0.1, -0.9]
    a = dict(enumerate(standardized(base, 10.5, 1.0), 1))
    b = dict(enumerate(standardized(base[::-1], 10.0, 1.0), 1))
    c = stats.compare(a, b)
    assert c["uses"] == "unpaired" and c["sign"] == 0
    n = stats.seeds_to_resolve(c, a, b)
    assert 28 <= n <= 36
    def welch_at(count):
        """Welch's interval of `count` seeds a side with sd 1 each and means 10.5 and 10.0."""
        ones = standardized(np.arange(count), 0.0, 1.0)
        return stats.welch_interval(ones + 10.5, ones + 10.0)
    assert welch_at(n)[0] > 0 >= welch_at(n - 1)[0]
    # paired: differences with sd 2 and mean 1 need t_{n-1} 2 / sqrt(n) < 1, n = 18 by hand
    # (t_16 = 2.120: 2.120 * 2 / sqrt 17 = 1.028; t_17 = 2.110: 2.110 * 2 / sqrt 18 = 0.995)
    differences = standardized([1.0, -2.0, 0.5, 3.0, -1.0, 2.5], 1.0, 2.0)
    a = {seed: SEED_EFFECT[seed] + d for seed, d in zip(SEED_EFFECT, differences)}
    b = dict(SEED_EFFECT)
    c = stats.compare(a, b)
    assert c["uses"] == "paired" and c["sign"] == 0
    assert stats.seeds_to_resolve(c, a, b) == 18
    # a margin narrower than the difference (the +-10% band's rule) takes more; none never does
    assert stats.seeds_to_resolve(c, a, b, margin=0.5) > 18
    assert stats.seeds_to_resolve(c, a, b, margin=0.0) == math.inf
    same = dict(enumerate(standardized(base, 10.0, 1.0), 1))
    assert stats.seeds_to_resolve(stats.compare(same, dict(same)), same, dict(same)) == math.inf


def test_an_open_verdict_says_the_seeds_it_would_need():
    finals = {"adaptive": {seed: 0.8 for seed in range(1, 6)}}
    adaptive = {1: 10.0, 2: 14.0, 3: 9.0, 4: 13.0, 5: 11.0}
    fixed = {1: 9.0, 2: 12.0, 3: 11.0, 4: 10.0, 5: 8.0}  # r near 0: unpaired, 15 seeds by hand
    low = {seed: 1.0 + 0.1 * seed for seed in range(1, 6)}
    table = table_of({"tetris": ({"adaptive": adaptive, "fixed0.7": fixed,
                                             "fixed0.99": low}, finals)})
    row = next(r for r in table.splitlines() if r.startswith("| adaptive beats every fixed γ"))
    assert row.endswith("not resolved: above 1 of 2 fixed γ, not resolved from γ = 0.7; seeds per "
                        "setting to resolve it: 15 from γ = 0.7 |")
    assert "seeds it would need" in table


def test_correlation_interval_is_fishers_z():
    # r = 0.81 over 5 seeds (the continuing arm's adaptive against gamma 0.75): by hand,
    # tanh(atanh 0.81 -+ 1.96 / sqrt 2) = (-0.253, 0.987), so 5 seeds do not pair it
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    noise = np.array([0.6, -1.1, 0.3, 1.0, -0.8])
    b = a + 0.0
    for scale in np.linspace(0.0, 3.0, 3001):  # find the noise scale that gives r = 0.81
        b = a + scale * noise
        if np.corrcoef(a, b)[0, 1] <= 0.81:
            break
    r, (low, high) = stats.correlation_interval(a, b)
    assert r == pytest.approx(0.81, abs=2e-3)
    assert low == pytest.approx(-0.253, abs=0.01) and high == pytest.approx(0.987, abs=0.002)


def test_the_claims_table_uses_the_paired_reading_where_seeds_correlate():
    adaptive = {seed: effect + 2.0 + JITTER[seed] for seed, effect in SEED_EFFECT.items()}
    fixed75 = dict(SEED_EFFECT)
    fixed99 = {seed: 0.1 * effect for seed, effect in SEED_EFFECT.items()}
    finals = {"adaptive": {seed: 0.76 for seed in SEED_EFFECT}}
    table = table_of({"tetris": ({"adaptive": adaptive, "fixed0.75": fixed75,
                                             "fixed0.99": fixed99}, finals)})
    row = next(r for r in table.splitlines() if r.startswith("| adaptive beats every fixed γ"))
    # unpaired, 2 in a spread of 70 is not resolved: the verdict says so too
    assert row.endswith("| holds: above every fixed γ (the unpaired reading: not resolved) |")
    assert "paired +2.01 [" in row and "(used); unpaired +2" in row
    assert "6 shared seeds" in row
    assert stats.PAIRING_RULE in table



def test_the_claims_in_brief_give_each_verdict_and_the_reading_it_used():
    """The README's short table says what the full table says: each row's verdict word, and the
    difference with the interval of the reading the verdict used (paired here, where the seeds
    correlate; unpaired where they do not)."""
    adaptive = {seed: effect + 2.0 + JITTER[seed] for seed, effect in SEED_EFFECT.items()}
    fixed75 = dict(SEED_EFFECT)
    fixed99 = {seed: 0.1 * effect for seed, effect in SEED_EFFECT.items()}
    finals = {"adaptive": {seed: 0.76 for seed in SEED_EFFECT}}
    results = {"tetris": ({"adaptive": adaptive, "fixed0.75": fixed75, "fixed0.99": fixed99},
                          finals)}
    full = table_of(results)
    brief = claims.claims_brief(claims.claim_rows(results)[0])
    def rows(table):
        return [r.split(" | ") for r in table.splitlines() if r.startswith("| ")][1:]
    assert len(rows(brief)) == len(rows(full)) == 2
    for long_row, short_row in zip(rows(full), rows(brief)):
        assert short_row[:2] == long_row[:2]  # claim and task
        word, _, reason = long_row[3].removesuffix(" |").partition(": ")
        assert short_row[2] == f"**{word}**: {reason.split('; ')[0]}"
    comparison = stats.compare(adaptive, fixed75)
    low, high = comparison["paired_t"]
    beats = rows(brief)[0]
    assert beats[2] == "**holds**: above every fixed γ (the unpaired reading: not resolved)"
    assert beats[3] == (f"adaptive − γ = 0.75 (the best fixed γ): {comparison['paired_diff']:+.3g} "
                        f"[{low:+.3g}, {high:+.3g}] (paired) |")
    assert "γ1 met at 0.76 on average, nearest γ = 0.75" in rows(brief)[1][3]
    assert claims.claims_brief(claims.claim_rows({})[0]) == ""

def test_every_verdict_uses_the_paired_reading_where_seeds_correlate():
    finals = {"adaptive": {seed: 0.8 for seed in SEED_EFFECT}}
    def shifted(by):
        return {seed: 0.01 * effect + by + 0.001 * JITTER[seed]
                for seed, effect in SEED_EFFECT.items()}
    def verdicts(task, scores):
        table = table_of({task: (scores, finals)})
        return {r.split(" | ")[0]: r.split(" | ")[-1]
                for r in table.splitlines() if r.startswith("| ")}
    # near the best: 0.003 apart in a seed spread of 0.7 (scores 0.1-0.8 + 0.9): unpaired, a CI far
    # past +-10%; paired, well inside
    rows = verdicts("arm_episodic", {"adaptive": shifted(0.903), "fixed0.98": shifted(0.9),
                                     "fixed0.5": shifted(0.0)})
    assert rows["| adaptive is near the best fixed γ"].startswith("holds")
    assert rows["| the highest fixed γ is best"].startswith("holds")
    # adaptive resolved (paired) below gamma 0.9, which is not the best by mean: the claim fails
    wide = {seed: 5.0 * (seed % 2) for seed in SEED_EFFECT}  # high mean, no relation to the seeds
    rows = verdicts("tetris", {"adaptive": shifted(0.0), "fixed0.9": shifted(0.05),
                               "fixed0.75": {s: v + 0.5 for s, v in wide.items()}})
    assert rows["| adaptive beats every fixed γ"].startswith("fails: below γ = 0.9")
    # gamma 0.99 resolved (paired) below the lowest other setting
    rows = verdicts("arm_continuing", {"adaptive": shifted(2.0), "fixed0.75": shifted(1.0),
                                       "fixed0.99": shifted(0.9)})
    assert rows["| γ = 0.99 is worst"] == ("holds: below every other setting "
                                          "(the unpaired reading: not resolved) |")


# ---- eval score against the meeting point ---------------------------------------------------------
def test_the_slope_of_score_on_meeting_point_is_found_with_its_interval(tmp_path):
    met = {seed: 0.80 + 0.02 * seed for seed in range(1, 9)}
    wobble = {1: 0.3, 2: -0.2, 3: 0.1, 4: -0.3, 5: 0.2, 6: 0.0, 7: -0.1, 8: 0.25}
    rising = {seed: 100 * gamma + wobble[seed] for seed, gamma in met.items()}  # +1 per +0.01
    slope, _, t_ci, boot, r = stats.slope_interval(list(met.values()), list(rising.values()))
    assert slope == pytest.approx(100, abs=5) and t_ci[0] > 80 and boot[0] > 80 and r > 0.99
    # by hand: slope 0.6, SSR 2.4, s^2 = 2.4 / 3, Sxx = 10, t_0.975,3 = 3.1824: 0.6 -+ 0.9001
    slope, intercept, t_ci, _, _ = stats.slope_interval([1, 2, 3, 4, 5], [2, 4, 5, 4, 5])
    assert (slope, intercept) == (pytest.approx(0.6), pytest.approx(2.2))
    assert t_ci == (pytest.approx(-0.3001, abs=1e-3), pytest.approx(1.5001, abs=1e-3))
    flat = {seed: 50 + 10 * wobble[seed] for seed in met}  # no relation to where gamma1 met
    fixed = {"fixed0.7": {seed: 60.0 + seed for seed in met}}
    results = {"tetris": ({"adaptive": rising, **fixed}, {"adaptive": met}),
               "arm_continuing": ({"adaptive": flat, **fixed}, {"adaptive": met}),
               "arm_episodic": None}
    text = tables.meeting_table(results)
    tetris, continuing = text.split("**Tetris**")[1].split("**continuing arm**")
    assert "per +0.01 of γ1" in tetris and ": higher meeting points score higher." in tetris
    assert continuing.strip().endswith(": not resolved.")
    assert "| 8 | 0.9600 | 96.25 |" in tetris  # a row per seed, in order of the meeting point
    assert plots.meeting_figure(results, tmp_path).stat().st_size > 1000
    assert tables.meeting_table({"tetris": ({"adaptive": {1: 3.0}}, {"adaptive": {1: 0.8}})}) == ""


def test_the_meeting_figure_reads_at_page_width_and_its_seed_labels_do_not_overlap(
        tmp_path, monkeypatch):
    """Issue 39: its legends were 6 pt on a 14-inch figure and 15 Tetris seeds near γ1 0.9 and
    65 lines had labels on top of each other. Printed 9 inches wide (about a README page),
    every text is at least 7 pt; no two seed labels overlap, and the outlier is labelled."""
    import matplotlib.text
    import plots
    rng = np.random.default_rng(0)
    met = {seed: 0.9 + 0.01 * rng.standard_normal() for seed in range(1, 15)}
    score = {seed: 65 + 3 * rng.standard_normal() for seed in met}
    met[15] = 0.86
    score[15] = 160.0  # the outlier
    fixed = {"fixed0.7": {seed: 100.0 + seed for seed in range(1, 6)},
             "fixed0.99": {seed: 40.0 + seed for seed in range(1, 6)}}
    results = {"tetris": ({"adaptive": score, **fixed}, {"adaptive": met}),
               "arm_continuing": ({"adaptive": {1: 0.5, 2: 0.0, 3: 1.2},
                                   "fixed0.99": {1: 0.0, 2: 0.0, 3: 0.5}},
                                  {"adaptive": {1: 0.8, 2: 0.82, 3: 0.9}}),
               "arm_episodic": None}
    kept = kept_figures(monkeypatch)
    plots.meeting_figure(results, tmp_path)
    fig = kept[0]
    fig.canvas.draw()
    shrink = 9.0 / fig.get_size_inches()[0]
    texts = [text for text in fig.findobj(matplotlib.text.Text)
             if text.get_visible() and text.get_text()]
    assert min(text.get_fontsize() for text in texts) * shrink >= 7
    tetris = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    labels = [text for text in tetris.texts if text.get_text().startswith("s")]
    boxes = [text.get_window_extent(renderer) for text in labels]
    assert 2 <= len(labels) < 15  # the crowd is not labelled on top of itself
    assert "s15" in [text.get_text() for text in labels]
    for (i, a), (j, b) in itertools.combinations(enumerate(boxes), 2):
        assert not a.overlaps(b), (labels[i].get_text(), labels[j].get_text())
    # the continuing panel's γ = 0.99 t CI reaches below 0 paths: clipped at 0
    continuing = fig.axes[1]
    lows = [seg[:, 1].min() for c in continuing.collections if hasattr(c, "get_segments")
            for seg in c.get_segments()]
    assert lows and min(lows) == 0


def test_the_tetris_search_figure_reads_at_page_width_with_its_legend_off_the_curves(
        tmp_path, monkeypatch):
    """Issue 39: its legends and caption were 7 pt on a 12.5-inch figure (5 pt at page width),
    and the left legend sat on the default's peak. Every text at least 7 pt printed 9 inches
    wide; the left panel's legend below it."""
    import tetris_search
    evals = [(1e6 * k, 3.0 * k, 10.0 * k) for k in range(1, 11)]
    train = [{"global_step": str(1e5 * k), "lines_mean": str(k / 2)} for k in range(1, 101)]
    runs = {name: {seed: {"evals": evals, "train": train} for seed in (1, 2)}
            for name in list(tetris_search.CANDIDATES)[:3] + [tetris_search.DEFAULT]}
    kept = kept_figures(monkeypatch)
    tetris_search.figure(runs, tmp_path)
    fig = kept[0]
    assert smallest_printed_text(fig) >= 7
    renderer = fig.canvas.get_renderer()
    left = fig.axes[0]
    assert not left.get_legend().get_window_extent(renderer).overlaps(
        left.get_window_extent(renderer))
    assert (tmp_path / "fig_tetris_search.png").stat().st_size > 1000


def test_the_committed_logs_stay_under_50_mb():
    """Every file git tracks under figures/data/ together (its bytes, as a clone holds them)."""
    import subprocess
    tracked = subprocess.run(["git", "ls-files", "-z", "figures/data"], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout.split("\0")
    total = sum((ROOT / name).stat().st_size for name in tracked if name)
    assert len(tracked) > 100 and total < 50e6, total
