"""Tests of figures/plot_run.py: it plots committed compact runs (Tetris, both arms), a tiny live
run of each agent, and a run with no evaluation yet; anything else is one error line on stderr
and exit status 2, with nothing written."""
import csv
import gzip
import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "figures")]
import plot_run  # noqa: E402
import ppo_adg  # noqa: E402
import sac_adg  # noqa: E402

DATA = ROOT / "figures" / "data"
TETRIS = DATA / "tetris" / "Tetris-v0__adaptive__s1"  # compact: train.csv, updates.csv.gz
EPISODIC = DATA / "search37_arm_episodic" / "PlanarArm-v0__fixed0.98__fix__s1"  # references too
CONTINUING = DATA / "pilot37_a0005_arm_continuing" / "PlanarArmContinuing-v0__increasing__s1"


def assert_drawn(path):
    """A PNG of the figure's size with something drawn on it (not a blank canvas)."""
    assert path.exists() and path.stat().st_size > 20_000
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 600 and image.shape[1] > 900
    assert image[..., :3].std() > 0.05


def assert_error(capsys, argv, *words):
    with pytest.raises(SystemExit) as e:
        plot_run.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plot_run.py: error: "), err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], (word, err)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A 2-update Tetris run of ppo_adg.py and a short episodic-arm run of sac_adg.py, each with
    the evaluation at its end, made in-process."""
    root = tmp_path_factory.mktemp("live")
    ppo_adg.train(ppo_adg.Args(num_envs=8, num_steps=32, hidden="16", total_steps=512,
                               eval_episodes=2, run_dir=str(root / "ppo"), progress=False))
    sac_adg.train(sac_adg.Args(total_steps=160, learning_starts=100, adapt_every=20,
                               hidden="16", batch_size=32, buffer_size=1000, eval_episodes=2,
                               run_dir=str(root / "sac"), progress=False))
    return root


def synthetic_run(folder, evals=True, updates=True):
    """A sac_adg.py run folder of written CSVs (the agent's own columns): adaptive, γ1 and γ2
    meeting at 0.8 by step 1,000; `evals`, `updates`: whether those logs have rows."""
    folder.mkdir()
    args = {**vars(sac_adg.Args()), "gamma": "adaptive", "seed": 3, "total_steps": 2000}
    (folder / "args.json").write_text(json.dumps(args))
    rows = {"episodes": [dict(global_step=20 * i, episode_return=i % 2, length=20,
                              goal_reached=i % 2, collision=1 - i % 2, paths=i % 2)
                         for i in range(1, 100)],
            "updates": [dict(global_step=100 * u, update=u, gamma1=min(0.5 + 0.03 * u, 0.8),
                             gamma2=max(0.99 - 0.02 * u, 0.8), sigma=1.0, delta=0.5)
                        for u in range(1, 20)] if updates else [],
            "evals": [dict(global_step=1000 * k, episode=e, goal_reached=(k + e) % 2)
                      for k in (1, 2) for e in range(4)] if evals else []}
    for name, columns in sac_adg.LOG_COLUMNS.items():
        with open(folder / f"{name}.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, restval="")
            writer.writeheader()
            writer.writerows(rows[name])
    return folder


# ---- committed compact runs: PNG to --out, or to the current folder by default ---------------
@pytest.mark.parametrize("run", [TETRIS, EPISODIC, CONTINUING], ids=lambda p: p.parent.name)
def test_committed_run_plots_to_out(run, tmp_path, capsys):
    out = plot_run.main([str(run), "--out", str(tmp_path / "run.png")])
    assert out == tmp_path / "run.png" and capsys.readouterr().out.strip() == str(out)
    assert_drawn(out)


def test_committed_run_without_out_goes_to_the_current_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    plot_run.main([str(TETRIS), "--log-steps"])
    assert_drawn(tmp_path / f"plot_{TETRIS.name}.png")
    assert not (TETRIS / "plot.png").exists()


# ---- live runs: PNG in the run folder -----------------------------------------------------------
@pytest.mark.parametrize("agent", ["ppo", "sac"])
def test_live_run_plots_into_its_folder(live, agent, capsys):
    assert plot_run.main([str(live / agent)]) == live / agent / "plot.png"
    assert capsys.readouterr().err == ""  # evaluated at the end: nothing missing to say
    assert_drawn(live / agent / "plot.png")


def test_synthetic_run_draws_the_meeting_and_its_title(tmp_path):
    run = synthetic_run(tmp_path / "PlanarArm-v0__adaptive__s3")
    args, updates, evals, training = plot_run.read_run(run)
    assert list(evals[0]) == [1000, 2000] and list(evals[1]) == [0.5, 0.5]
    assert len(training["global_step"]) == 99
    first = plot_run.title(run, args, "adaptive", updates).splitlines()[0]
    assert first == "PlanarArm-v0, adaptive, seed 3 (SAC, sac_adg.py)"
    out, note = plot_run.plot_run(run)
    assert note is None and out == run / "plot.png"
    assert_drawn(out)


def test_run_with_no_evaluation_yet_plots_gamma_and_says_so(tmp_path, capsys):
    run = synthetic_run(tmp_path / "early", evals=False)
    assert plot_run.main([str(run)]) == run / "plot.png"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no evaluation logged yet" in err[0] and "plotted γ" in err[0]
    assert_drawn(run / "plot.png")


# ---- errors: one line, exit status 2, nothing written -------------------------------------------
def test_missing_folder_and_non_runs_are_one_error_line(tmp_path, capsys):
    assert_error(capsys, [str(tmp_path / "nope")], "no such folder")
    assert_error(capsys, [str(tmp_path)], "not a run folder", "no args.json")
    assert_error(capsys, [str(DATA / "tetris")], "holds", "runs", "Tetris-v0__")
    assert_error(capsys, [str(TETRIS / "args.json")], "a file, not a run folder")
    (tmp_path / "args.json").write_text("{not json")
    assert_error(capsys, [str(tmp_path)], "args.json cannot be read")
    (tmp_path / "args.json").write_text("{}")
    assert_error(capsys, [str(tmp_path)], "not a run's arguments")


def test_run_with_no_update_or_a_cut_log_is_one_error_line(tmp_path, capsys):
    run = synthetic_run(tmp_path / "new", evals=False, updates=False)
    assert_error(capsys, [str(run)], "no update yet")
    (run / "updates.csv").unlink()
    with open(run / "updates.csv", "w") as f:
        f.write("global_step,update,gamma1\n100,1,0.5\n200,2,0.5x\n")  # a row written half
    assert_error(capsys, [str(run)], "cannot be read")
    (run / "updates.csv").unlink()
    (run / "updates.csv.gz").write_bytes(gzip.compress(b"global_step,gamma1\n1,0.5\n")[:20])
    assert_error(capsys, [str(run)], "cannot be read")
    assert not (run / "plot.png").exists()


def test_bad_out_is_one_error_line(tmp_path, monkeypatch, capsys):
    assert_error(capsys, [str(TETRIS), "--out", str(tmp_path / "plot.pdf")], "not a .png")
    assert_error(capsys, [str(TETRIS), "--out", str(tmp_path / "no" / "p.png")], "no folder")
    (tmp_path / "dir.png").mkdir()
    assert_error(capsys, [str(TETRIS), "--out", str(tmp_path / "dir.png")], "is a folder")
    assert_error(capsys, [str(TETRIS), "--out", str(TETRIS / "p.png")], "figures/data/")
    monkeypatch.chdir(TETRIS)  # a committed run, no --out, from inside figures/data/: refused
    assert_error(capsys, [str(TETRIS)], "give --out")
    assert not (TETRIS / f"plot_{TETRIS.name}.png").exists() and not (TETRIS / "p.png").exists()


def test_command_line_help_and_exit_status():
    script = str(ROOT / "figures" / "plot_run.py")
    shown = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True)
    assert shown.returncode == 0 and "RUN_DIR" in shown.stdout and "--out" in shown.stdout
    assert "python figures/plot_run.py runs/" in shown.stdout  # the example
    failed = subprocess.run([sys.executable, script, "no/such/run"], capture_output=True,
                            text=True)
    assert failed.returncode == 2 and "Traceback" not in failed.stderr
    assert failed.stderr == "plot_run.py: error: no/such/run: no such folder\n"
