"""Tests of figures/grid.py: what counts as a finished run, and what --collect may replace."""
import json
import shlex
import time
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "figures")]
import grid  # noqa: E402
import ppo_adg  # noqa: E402

TINY = ["--num-envs", "16", "--num-steps", "32", "--num-minibatches", "4", "--hidden", "8,8", "--eval-episodes", "2"]


def planned(tmp_path, budget, task="tetris_adaptive"):
    """The grid's one (run folder, command) of task at seed 1, with TINY settings appended."""
    (run_dir, cmd), = grid.plan(task, [1], budget, tmp_path / "runs")
    return run_dir, cmd + TINY


def run(cmd, run_dir, **overrides):
    args = ppo_adg.parse_args(cmd[2:])
    ppo_adg.train(ppo_adg.Args(**{**vars(args), "run_dir": str(run_dir), **overrides}))


def test_a_run_counts_as_finished_only_at_the_grids_budget(tmp_path, restore_torch_settings):
    run_dir, cmd = planned(tmp_path, 1024)
    assert grid.run_state(run_dir, cmd) == "new"
    run(cmd, run_dir)
    assert grid.run_state(run_dir, cmd) == "finished"
    bigger_dir, bigger = planned(tmp_path, 2048)  # the same folder, a grid with twice the budget
    assert bigger_dir == run_dir and grid.run_state(run_dir, bigger) == "resume"  # extended, not skipped
    _, smaller = planned(tmp_path, 512)
    with pytest.raises(grid.GridError, match="ran to 1,024 steps, more than this grid's 512"):
        grid.run_state(run_dir, smaller)
    saved = json.loads((run_dir / "args.json").read_text())
    (run_dir / "args.json").write_text(json.dumps({**saved, "c": 0.3}))
    with pytest.raises(grid.GridError, match="other c than"):
        grid.run_state(run_dir, cmd)
    (run_dir / "args.json").write_text(json.dumps({k: v for k, v in saved.items() if k != "net"}))
    with pytest.raises(grid.GridError, match="another version of the agent"):
        grid.run_state(run_dir, cmd)
    (run_dir / "checkpoint.pt").unlink()  # cut off before its first checkpoint: started over
    assert grid.run_state(run_dir, cmd) == "new"


def test_logs_reach_the_data_folder_only_through_collect(tmp_path, capsys):
    runs, data = tmp_path / "runs", tmp_path / "data"
    base = ["tetris_adaptive", "--seeds", "1", "--jobs", "1", "--runs-root", str(runs), "--data-root", str(data)]
    with pytest.raises(SystemExit) as e:
        grid.main([*base, "--total-steps", "8192"])
    assert e.value.code == 0 and not data.exists()
    # the closing hint: the whole command that collects these runs, every option given but --jobs
    hint = capsys.readouterr().out.splitlines()[-1]
    command = (f"python figures/grid.py tetris_adaptive --seeds 1 --total-steps 8192 --runs-root "
               f"{runs} --data-root {data} --collect")
    assert hint == f"when the runs are done, copy their logs into {data}/ with: {command}"
    (run_dir, _), = grid.plan("tetris_adaptive", [1], 8192, runs)
    assert json.loads((run_dir / "final.json").read_text())["total_steps"] == 8192
    with pytest.raises(SystemExit) as e:  # the same grid again: finished, nothing to run
        grid.main([*base, "--total-steps", "8192"])
    assert e.value.code == 0 and "1 finished, 0 to go" in capsys.readouterr().out
    grid.main(shlex.split(command)[2:])  # the hint's command collects the run
    target = data / "tetris_adaptive" / run_dir.name
    assert sorted(p.name for p in target.iterdir()) == ["args.json", "episodes.csv.gz", "evals.csv", "final.json",
                                                        "made_by.json", "process_cpu.csv", "updates.csv.gz"]
    assert (target / "made_by.json").read_bytes() == (run_dir / "made_by.json").read_bytes()
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    # the committed run says 8192 steps; a run folder made with another budget must not replace it
    saved = json.loads((run_dir / "args.json").read_text())
    (run_dir / "args.json").write_text(json.dumps({**saved, "total_steps": 16384}))
    with pytest.raises(SystemExit) as e:
        grid.main([*base, "--collect"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "total_steps" in err[0] and "--force" in err[0]
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    grid.main([*base, "--collect", "--force"])
    assert json.loads((target / "args.json").read_text())["total_steps"] == 16384


def test_collect_compacts_a_tetris_grid_even_unfinished(tmp_path, restore_torch_settings):
    """A grid with compact=True (the Tetris grids) commits train.csv, every game counted once, and no
    episodes.csv.gz; it also does so for a run stopped before its end (no final.json yet)."""
    import csv
    assert grid.GRIDS["tetris"].get("compact") and grid.GRIDS["pilot_tetris"].get("compact")
    run_dir, cmd = grid.plan("pilot_tetris", [1], 2048, tmp_path / "runs")[0]
    run(cmd + TINY, run_dir)
    (run_dir / "final.json").unlink()
    target = tmp_path / "data" / "pilot_tetris" / run_dir.name
    target.mkdir(parents=True)
    (target / "episodes.csv.gz").write_bytes(b"stale")  # an earlier whole-log collect of the same run
    grid.collect(run_dir, target, compact_logs=True)
    assert sorted(p.name for p in target.iterdir()) == ["args.json", "evals.csv", "made_by.json", "train.csv",
                                                        "updates.csv.gz"]
    games = list(csv.DictReader(open(run_dir / "episodes.csv")))
    blocks = list(csv.DictReader(open(target / "train.csv")))
    assert sum(int(b["games"]) for b in blocks) == len(games) > 0
    assert (target / "evals.csv").read_bytes() == (run_dir / "evals.csv").read_bytes()


def test_a_run_folder_with_its_made_by_record_still_matches_its_plan(tmp_path, restore_torch_settings):
    """made_by.json (what made the run) sits beside args.json, which keeps only the agent's Args: a
    run, resumed or not, and its collected copy still count as the plan's run."""
    run_dir, cmd = planned(tmp_path, 1024)
    run(cmd, run_dir)
    assert json.loads((run_dir / "made_by.json").read_text())["resumed"] is False
    assert grid.run_state(run_dir, cmd) == "finished"
    _, bigger = planned(tmp_path, 2048)
    assert grid.run_state(run_dir, bigger) == "resume"
    ppo_adg.main(["--resume", "--run-dir", str(run_dir), "--total-steps", "2048", "--no-progress"])
    made = json.loads((run_dir / "made_by.json").read_text())
    assert made["resumed"] is True and made["sessions"][1]["resumed_at_step"] == 1024
    assert json.loads((run_dir / "args.json").read_text())["resume"] is True  # resume is FREE
    assert grid.run_state(run_dir, bigger) == "finished"
    committed = tmp_path / "data" / "tetris_adaptive" / run_dir.name
    grid.collect(run_dir, committed)
    assert (committed / "made_by.json").read_bytes() == (run_dir / "made_by.json").read_bytes()
    assert grid.committed_state(committed, bigger) == "finished"
    grid.check_collect(run_dir, committed, force=False)  # the same run: no refusal


def test_device_reaches_the_commands_without_making_other_runs(tmp_path):
    (cpu_dir, cpu_cmd), = grid.plan("tetris_adaptive", [1], 1024, tmp_path)
    (gpu_dir, gpu_cmd), = grid.plan("tetris_adaptive", [1], 1024, tmp_path, device="cuda")
    assert gpu_dir == cpu_dir and gpu_cmd == cpu_cmd + ["--device", "cuda"] and "--device" not in cpu_cmd
    assert "device" in grid.FREE  # a run started on cpu may be resumed on cuda, and the other way round


def test_each_process_logs_its_cpu_time(tmp_path):
    """grid.py logs every run process's CPU and wall time (process_cpu.csv), evaluations included, so
    the evaluations' share of a run is its process CPU minus the training CPU that evals.csv logs."""
    import csv
    import subprocess
    burn = subprocess.Popen([sys.executable, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.5: pass"])
    assert grid.reap(burn, tmp_path, (time.monotonic() - 1, 0), wait=True) == 0
    quick = subprocess.Popen([sys.executable, "-c", "pass"])
    while grid.reap(quick, tmp_path, (time.monotonic(), 4096)) is None:
        time.sleep(0.05)
    rows = list(csv.DictReader(open(tmp_path / "process_cpu.csv")))
    assert len(rows) == 2 and rows[0]["returncode"] == "0"
    assert 0.5 <= float(rows[0]["cpu_s"]) < 2.0 and float(rows[0]["wall_s"]) >= 1.0
    assert float(rows[1]["cpu_s"]) < 0.5 and [r["start_step"] for r in rows] == ["0", "4096"]


def test_stopping_times_a_process_that_ended_just_before(tmp_path):
    """Ctrl-C reaches grid.py just after a run's process ended, before the loop reaped it: stopping
    still logs that process's CPU (Popen.send_signal once reaped it untimed, and the run's row read
    -0.0 s); and the stop signals are caught into a list, not raised."""
    import csv
    import os
    import signal
    import subprocess
    burn = subprocess.Popen([sys.executable, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.5: pass"])
    while open(f"/proc/{burn.pid}/stat").read().split(") ")[1][0] != "Z":  # ended, not reaped
        time.sleep(0.05)
    log = open(tmp_path / "stdout.log", "a")
    grid.stop_runs({tmp_path: (burn, log)}, {tmp_path: (time.monotonic() - 1, 0)})
    rows = list(csv.DictReader(open(tmp_path / "process_cpu.csv")))
    assert len(rows) == 1 and 0.5 <= float(rows[0]["cpu_s"]) < 2.0
    previous = {n: signal.getsignal(n) for n in (signal.SIGINT, signal.SIGTERM)}
    caught, replaced = grid.catch_stop_signals()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.1)
        assert caught == [signal.SIGINT, signal.SIGTERM]
    finally:
        grid.restore_signals(replaced)
    assert {n: signal.getsignal(n) for n in previous} == previous


def test_several_tasks_share_one_queue_seed_by_seed(tmp_path, capsys):
    grid.main(["tetris", "arm_continuing", "--seeds", "2", "--print-commands", "--runs-root", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    n_tetris, n_arm = len(grid.GRIDS["tetris"]["gammas"]), len(grid.GRIDS["arm_continuing"]["gammas"])
    assert len(lines) == 2 * (n_tetris + n_arm)
    order = [(line.split("--seed ")[1].split()[0], line.split()[1]) for line in lines]
    assert order == ([("1", "ppo_adg.py")] * n_tetris + [("1", "sac_adg.py")] * n_arm
                     + [("2", "ppo_adg.py")] * n_tetris + [("2", "sac_adg.py")] * n_arm)
    budgets = [grid.GRIDS[task]["total_steps"] for task in ("tetris", "arm_continuing")]
    assert all(f"--total-steps {budgets[0]} " in line for line in lines[:n_tetris])
    assert all(f"--total-steps {budgets[1]} " in line for line in lines[n_tetris:n_tetris + n_arm])


def test_order_task_runs_each_grid_whole_in_the_order_given(tmp_path, capsys):
    grid.main(["arm_continuing", "tetris", "--seeds", "2", "--order", "task", "--print-commands",
               "--runs-root", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    n_tetris, n_arm = len(grid.GRIDS["tetris"]["gammas"]), len(grid.GRIDS["arm_continuing"]["gammas"])
    order = [(line.split()[1], line.split("--seed ")[1].split()[0]) for line in lines]
    assert order == ([("sac_adg.py", "1")] * n_arm + [("sac_adg.py", "2")] * n_arm
                     + [("ppo_adg.py", "1")] * n_tetris + [("ppo_adg.py", "2")] * n_tetris)


def test_skip_committed_finishes_a_grid_without_its_run_folders(tmp_path, capsys):
    """--skip-committed: a run whose committed copy holds final.json at the grid's budget and arguments
    is not run again (a fresh clone finishing a grid); by default, or at another budget or with other
    arguments, it is."""
    runs, data = tmp_path / "runs", tmp_path / "data"
    (run_dir, cmd), = grid.plan("tetris_adaptive", [1], 8192, runs)
    committed = data / "tetris_adaptive" / run_dir.name
    committed.mkdir(parents=True)
    base = ["tetris_adaptive", "--seeds", "1", "--print-commands", "--runs-root", str(runs), "--data-root", str(data)]

    def printed(*extra):
        grid.main([*base, *extra])
        return capsys.readouterr().out.splitlines()

    saved = grid.planned_args(cmd)
    (committed / "args.json").write_text(json.dumps(saved))
    assert len(printed("--total-steps", "8192", "--skip-committed")) == 1  # no final.json: unfinished
    (committed / "final.json").write_text(json.dumps({"total_steps": 8192}))
    assert printed("--total-steps", "8192", "--skip-committed") == []
    assert len(printed("--total-steps", "8192")) == 1  # the default reruns the whole grid
    assert len(printed("--total-steps", "16384", "--skip-committed")) == 1  # another budget
    (committed / "args.json").write_text(json.dumps({**saved, "c": 0.3}))
    assert len(printed("--total-steps", "8192", "--skip-committed")) == 1  # other arguments


def test_gammas_runs_only_the_settings_named(tmp_path, capsys):
    """--gammas: the added seeds of a few settings (Tetris adaptive and 0.7 past the grid's 5 seeds);
    a setting the grid does not have is one error line."""
    grid.main(["tetris", "--seeds", "7", "--gammas", "adaptive", "0.7", "--print-commands",
               "--runs-root", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 14
    assert {line.split("--gamma ")[1].split()[0] for line in lines} == {"adaptive", "0.7"}
    with pytest.raises(SystemExit) as stop:
        grid.main(["tetris", "--gammas", "0.8", "--print-commands", "--runs-root", str(tmp_path)])
    assert stop.value.code == 2
    assert "0.8 is not a setting of tetris" in capsys.readouterr().err


def test_first_seed_lets_two_queues_share_a_grids_seeds(tmp_path, capsys):
    """--first-seed K: seeds K..N only, so two queues can split one setting's seeds; a K outside
    1..N is one error line."""
    grid.main(["tetris", "--seeds", "4", "--first-seed", "3", "--gammas", "0.7", "--print-commands",
               "--runs-root", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split("--seed ")[1].split()[0] for line in lines] == ["3", "4"]
    with pytest.raises(SystemExit) as stop:
        grid.main(["tetris", "--seeds", "2", "--first-seed", "3", "--print-commands",
                   "--runs-root", str(tmp_path)])
    assert stop.value.code == 2
    assert "--first-seed must be between 1 and --seeds (2)" in capsys.readouterr().err


def test_the_collect_hint_names_the_options_given():
    """The command grid.py prints for collecting a grid's runs: its tasks (each once) and the
    options that change which runs they are or where they are, when not the defaults."""
    parser = grid.argument_parser()

    def hint(*argv):
        args = parser.parse_args(argv)
        return grid.collect_command(args, parser, list(dict.fromkeys(args.tasks)))

    assert hint("tetris") == "python figures/grid.py tetris --collect"
    assert hint("tetris", "--seeds", "10", "--gammas", "adaptive", "0.7", "--jobs", "1") == (
        "python figures/grid.py tetris --seeds 10 --gammas adaptive 0.7 --collect")
    assert hint("tetris", "--seeds", "4", "--first-seed", "3") == (
        "python figures/grid.py tetris --seeds 4 --first-seed 3 --collect")
    assert hint("tetris", "arm_episodic", "tetris", "--seeds", "5", "--order", "task") == (
        "python figures/grid.py tetris arm_episodic --collect")  # 5 seeds: the default
    assert hint("arm_continuing", "--total-steps", "1000", "--runs-root", "/tmp/my runs",
                "--data-root", str(grid.ROOT / "figures" / "data")) == (
        "python figures/grid.py arm_continuing --total-steps 1000 --runs-root '/tmp/my runs' "
        "--collect")
    assert hint("tetris", "--runs-root", str(grid.ROOT / "elsewhere")) == (
        "python figures/grid.py tetris --runs-root elsewhere --collect")  # from the repository root


# committed runs that their grid's command no longer makes, and why
NOT_REMADE = {
    # ppo_adg.py's arguments changed since (norm_adv went, the network and evaluations came)
    "tetris_adaptive": "version", "tetris_csweep": "version",
}


@pytest.mark.parametrize("task", sorted(grid.GRIDS))
def test_every_committed_run_is_what_its_grids_command_makes(task):
    """A committed run's args.json (read as today's flags state it) matches its grid's planned
    command: --skip-committed counts it as finished and a rerun remakes it. Each default that
    changed since must be spelt out in the grid."""
    folder = ROOT / "figures" / "data" / task
    runs = sorted(d for d in folder.glob("*__s*") if (d / "args.json").exists())
    if not runs or task in NOT_REMADE:
        pytest.skip(f"no committed runs under {folder.name}" if not runs else NOT_REMADE[task])
    seeds = sorted({int(d.name.rsplit("__s", 1)[1]) for d in runs})
    plans = {run_dir.name: cmd for run_dir, cmd in grid.plan(task, seeds, None, ROOT / "runs")}
    mismatched = {}
    for run_dir in runs:
        assert run_dir.name in plans, f"{run_dir.name} is not a run of {task}"
        changed = grid.differences(grid.saved_args(run_dir), grid.planned_args(plans[run_dir.name]))
        if changed:
            mismatched[run_dir.name] = changed
    assert not mismatched, mismatched


def test_env_kwargs_compare_as_objects():
    """Two --env-kwargs that spell one object in another key order are the same arguments."""
    a = {"env_kwargs": '{"beta": 0.15, "observation": "joints"}', "seed": 1}
    b = {"env_kwargs": '{"observation": "joints", "beta": 0.15}', "seed": 1}
    assert grid.differences(a, b) == []
    assert grid.differences(a, {**b, "env_kwargs": '{"observation": "joints"}'}) == ["env_kwargs"]
