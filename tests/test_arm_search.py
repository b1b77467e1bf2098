"""figures/arm_search.py on made-up search logs, and figures/references.py's reading of old runs."""
import csv
import gzip
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "figures")]
import arm_search  # noqa: E402
import arm_search37  # noqa: E402
import references  # noqa: E402
import sac_adg  # noqa: E402

EVAL_COLUMNS = ["global_step", "episode", "episode_return", "goal_reached", "collision", "paths",
                "length", "capped", "train_cpu_s"]


def fake_run(folder, successes, seconds_per_eval):
    """A run with one evaluation of 4 episodes every 10k steps: successes[i] of them reach the goal."""
    folder.mkdir(parents=True)
    with open(folder / "evals.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(EVAL_COLUMNS)
        for i, k in enumerate(successes):
            for episode in range(4):
                goal = int(episode < k)
                writer.writerow([10_000 * (i + 1), episode, 2 * goal, goal, 1 - goal, goal, 50, False,
                                 seconds_per_eval * (i + 1)])


def test_table_reads_scores_at_core_minutes_cost_and_take_off(tmp_path):
    task = tmp_path / "search_arm_episodic"
    fake_run(task / "PlanarArm-v0__fixed0.98__base__s1", [0, 1, 2, 2, 2, 2, 2, 2], 300)  # 5 min each
    fake_run(task / "PlanarArm-v0__fixed0.98__utd2__s1", [0, 2, 4, 4], 600)  # twice the cost
    fake_run(task / "PlanarArm-v0__fixed0.99__utd2__s1", [0, 0, 4], 600)  # the gamma 0.99 check
    for controller, k in (("straight_line", 2), ("grid_planner", 4)):
        references.write_rows(task / "references" / f"{controller}__s1.csv",
                              [dict(zip(references.COLUMNS, [e, 2 * (e < k), int(e < k), int(e >= k),
                                                             int(e < k), 50, False]))
                               for e in range(4)])  # evaluate's rows
    runs = arm_search.load(task, "goal_reached")
    refs = arm_search.floor_and_ceiling(task, "goal_reached")
    assert refs == {"straight_line": {1: 0.5}, "grid_planner": {1: 1.0}}
    base = runs[("base", "0.98")][1]
    assert arm_search.at_minutes(base, 15) == 0.5  # the evaluation at 15 core-min
    assert arm_search.at_minutes(base, 60) is None  # the run stopped at 40
    assert arm_search.at_minutes(base, 60, finished=True) == 0.5  # it ran its budget in 40
    (task / "PlanarArm-v0__fixed0.98__base__s1" / "final.json").write_text("{}")
    assert arm_search.finished_runs(task) == {("base", "0.98", 1)}
    assert arm_search.took_off(runs[("utd2", "0.98")][1], 0.5) == (20_000, 20.0)
    lines = arm_search.table("search_arm_episodic", runs, refs)
    utd2 = next(line for line in lines if line.startswith("| utd2 | 0.98"))
    assert "| 2.00× |" in utd2 and "| 20,000, 20 |" in utd2
    check = next(line for line in lines if line.startswith("| utd2 | 0.99"))
    assert "| 30,000, 30 |" in check
    assert lines.index(check) > lines.index(utd2)  # the task's own gamma first
    assert any(line.startswith("| grid planner (ceiling)") and "| 1.00 |" in line for line in lines)


def test_a_run_whose_noise_crosses_the_floor_has_not_taken_off():
    noisy = [(25_000, 5.0, 0.7), (50_000, 10.0, 0.3), (75_000, 15.0, 0.5), (100_000, 20.0, 0.3)]
    assert arm_search.took_off(noisy, 0.6) is None
    rising = [(25_000, 5.0, 0.7), (50_000, 10.0, 0.0), (75_000, 15.0, 0.2), (100_000, 20.0, 0.9),
              (125_000, 25.0, 1.0)]
    assert arm_search.took_off(rising, 0.6) == (100_000, 20.0)  # the first from which it stays above


def test_flags_read_as_a_shell_takes_them_with_the_grids_training_flags(tmp_path):
    flags = arm_search.candidate_flags("search_arm_continuing", "wsher")
    assert flags.startswith("--env-kwargs '{\"observation\": \"workspace\", \"beta\": 0.15,")
    assert flags.endswith("--alpha 0.005 --her-arrival-goal sent") and "--eval" not in flags
    assert arm_search.candidate_flags("search_arm_continuing", "wsher_t200").count("--max-episode-steps") == 1
    # whole training episodes, the default, need no flag
    assert "--max-episode-steps" not in arm_search.candidate_flags("search_arm_continuing", "wsher")
    assert arm_search.candidate_flags("search_arm_episodic", "wsher").count("--alpha") == 1
    # the planning pilot's fixed-gamma runs at the search's gammas join as candidate "default"
    pilot = tmp_path / "pilot_planning_continuing"
    fake_run(pilot / "PlanarArmContinuing-v0__fixed0.75__s1", [0, 1], 60)
    fake_run(pilot / "PlanarArmContinuing-v0__adaptive__s1", [0, 1], 60)
    runs = arm_search.load_pilot(pilot, ["0.75", "0.99"], "paths")
    assert list(runs) == [("default", "0.75")] and len(runs[("default", "0.75")][1]) == 2


def test_older_runs_get_the_defaults_they_were_made_with_back():
    oldest = {**vars(sac_adg.Args()), "env_kwargs": "{}"}
    del oldest["gradient_steps"], oldest["autotune_alpha"], oldest["her_relabels"]
    args = references.run_args(oldest)
    assert json.loads(args.env_kwargs) == {"max_goal_distance": 1.0, "observation": "joints"}
    assert args.her_relabels == 0
    before_search = {**vars(sac_adg.Args()), "env_kwargs": '{"observation": "workspace"}'}
    del before_search["her_relabels"]
    args = references.run_args(before_search)
    assert json.loads(args.env_kwargs) == {"observation": "workspace"} and args.her_relabels == 0
    new = vars(sac_adg.Args())
    assert json.loads(references.run_args(new).env_kwargs) == {}
    assert references.run_args(new).her_relabels is None


def test_path_endings_count_collisions_per_attempted_path(tmp_path):
    run = tmp_path / "PlanarArmContinuing-v0__fixed0.99__fix_nocut__s1"
    run.mkdir()
    # training: 300 steps; the last third (after step 200) holds one episode of 9 paths and a
    # collision in 50 steps
    with gzip.open(run / "episodes.csv.gz", "wt", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["global_step", "episode_return", "length", "goal_reached", "collision",
                         "paths"])
        writer.writerow([100, -1, 100, 0, 1, 0])
        writer.writerow([250, 17, 50, 1, 1, 9])
        writer.writerow([300, 6, 50, 1, 0, 3])
    with open(run / "evals.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(EVAL_COLUMNS)
        writer.writerow([100, 0, -1, 0, 1, 0, 10, False, 1])  # before the last 20%: left out
        writer.writerow([300, 0, 7, 1, 1, 4, 40, False, 3])
        writer.writerow([300, 1, 8, 1, 0, 4, 40, True, 3])
    lines = arm_search37.path_endings(tmp_path)
    row = [line for line in lines if line.startswith(f"| {run.name}")][0]
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    # training: 12 paths, 1 collision in 13 attempts, 100 steps / 12 paths; greedy: 2 episodes,
    # 1 ending in a collision, 1 in 9 attempts, 80 steps / 8 paths
    assert cells[1:] == ["12", "7.7%", "8.3", "2", "50%", "11.1%", "10.0"]


def kept_figures(monkeypatch):
    """The figures the scripts draw, kept open instead of closed after saving, in order."""
    import matplotlib.pyplot as plt
    kept = []
    monkeypatch.setattr(plt, "close", kept.append)
    return kept


def check_legible_and_legends_off_the_data(fig, width=9.0):
    """Every text at least 7 pt printed `width` inches wide (about a README page); titles, axis
    labels and legends inside the figure; no legend over a panel."""
    import matplotlib.text
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for text in fig.findobj(matplotlib.text.Text):
        if text.get_visible() and text.get_text():
            assert text.get_fontsize() * width / fig.get_size_inches()[0] >= 7, text.get_text()
    shown = [ax for ax in fig.axes if ax.get_visible()]
    legends = [ax.get_legend() for ax in shown if ax.get_legend()] + list(fig.legends)
    assert legends
    named = [fig._suptitle] + [legend for legend in legends]
    named += [part for ax in shown for part in (ax.title, ax.xaxis.label, ax.yaxis.label)
              if part.get_text()]
    for part in named:
        box = part.get_window_extent(renderer)
        assert fig.bbox.x0 - 1 <= box.x0 and box.x1 <= fig.bbox.x1 + 1, part
        assert fig.bbox.y0 - 1 <= box.y0 and box.y1 <= fig.bbox.y1 + 1, part
    panels = [ax.get_window_extent(renderer) for ax in shown]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        assert not any(box.overlaps(panel) for panel in panels)


def search_data(pairs, task):
    """{task: (runs, refs)} as the search scripts read them: each (candidate, gamma) pair with two
    seeds of five evaluations, the references at 0.2 and 200."""
    evals = [(25_000 * (i + 1), 5.0 * (i + 1), 0.1 * i) for i in range(5)]
    runs = {pair: {1: evals, 2: [(s, m, v + 0.05) for s, m, v in evals]} for pair in pairs}
    refs = {"straight_line": {1: 0.2, 2: 0.2}, "grid_planner": {1: 200.0, 2: 200.0}}
    return {task: (runs, refs)}


def test_the_search_figures_legends_are_legible_and_off_the_curves(tmp_path, monkeypatch):
    """Issue 39: fig_arm_search's legends sat on the continuing arm's curves and 13 (candidate,
    gamma) pairs shared one panel, tab10's colours twice over; fig_arm_search37's legends were
    6 pt. Now a row per gamma where a task has many pairs, a colour per candidate, and legends
    beside or below the panels in type that reads at page width."""
    continuing = [("a", "0.75"), ("b", "0.75"), ("c", "0.75"), ("d", "0.75"), ("a", "0.98"),
                  ("d", "0.98"), ("e", "0.98"), ("f", "0.98"), ("a", "0.99"), ("g", "0.99"),
                  ("h", "0.99"), ("a", "0.9")]
    data = {**search_data([("a", "0.98"), ("b", "0.98")], "search_arm_episodic"),
            **search_data(continuing, "search_arm_continuing")}
    groups = arm_search.panel_groups(data)
    assert [title for _, title, _ in groups] == [
        "episodic arm", "continuing arm, γ = 0.75", "continuing arm, γ = 0.98",
        "continuing arm, γ = 0.9 and 0.99"]  # 0.9's one pair joins the row with the fewest
    assert sum(len(runs) for _, _, runs in groups[1:]) == len(continuing)
    colours = arm_search.candidate_colours(data)
    assert len(set(colours.values())) == len(colours) == 8  # a colour per candidate
    kept = kept_figures(monkeypatch)
    arm_search.figure(data, tmp_path / "fig_arm_search.png")
    check_legible_and_legends_off_the_data(kept[0])
    data37 = {**search_data([("fix", "0.98"), ("fix", "0.5")], "search37_arm_episodic"),
              **search_data([("fix", "0.75"), ("fix_nocut", "0.99")],
                            "search37_arm_continuing")}
    arm_search37.figure(data37, tmp_path / "fig_arm_search37.png")
    check_legible_and_legends_off_the_data(kept[1])
    assert (tmp_path / "fig_arm_search37.png").stat().st_size > 1000


def test_the_pilot_figures_titles_fit_and_its_legends_are_off_the_curves(tmp_path, monkeypatch):
    """Issue 39: the last panel's title ran past the figure's edge ("paths per 5,000-step
    episode" cut off) and the legends sat on the curves."""
    import numpy as np
    import pilot
    steps = np.arange(1, 13) * 25_000.0
    runs = [("adaptive", "adaptive", steps, steps / 1e5), ("fixed0.75", "γ = 0.75", steps,
                                                           steps / 2e5)]
    pilots = {name: runs for name in ("pilot_planning_episodic", "pilot_planning_continuing",
                                      "pilot37_arm_continuing")}
    kept = kept_figures(monkeypatch)
    pilot.pilot_figure(pilots, tmp_path)
    check_legible_and_legends_off_the_data(kept[0])
    assert "paths per 5,000-step" in kept[0].axes[1].get_title()
