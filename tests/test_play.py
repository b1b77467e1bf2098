"""Tests of play.py: it plays a checkpoint of either agent (a run folder or its checkpoint.pt) and
turns anything else into one error line and exit status 2."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import play  # noqa: E402
import ppo_adg  # noqa: E402
import sac_adg  # noqa: E402


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A one-update Tetris run of ppo_adg.py and a short episodic-arm run of sac_adg.py, in-process."""
    root = tmp_path_factory.mktemp("play")
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    try:
        ppo_adg.train(ppo_adg.Args(env_id="Tetris-v0", num_envs=16, num_steps=32, hidden="32,32", total_steps=512,
                                   run_dir=str(root / "ppo"), progress=False))
        sac_adg.train(sac_adg.Args(env_id="PlanarArm-v0", total_steps=150, learning_starts=100, adapt_every=25,
                                   hidden="16", batch_size=32, buffer_size=1000, run_dir=str(root / "sac"),
                                   progress=False))
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
    return {"ppo": root / "ppo", "sac": root / "sac"}


def assert_play_error(capsys, argv, *words):
    with pytest.raises(SystemExit) as e:
        play.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("play.py: error: ") and "Traceback" not in err, err
    for word in words:
        assert word in lines[0], (word, err)


# ---- both agents' checkpoints play ------------------------------------------------------------
def test_ppo_run_folder_plays_one_greedy_game(runs, capsys):
    total, lines, steps = play.main([str(runs["ppo"]), "--seed", "3"])  # the folder, not the file
    out = capsys.readouterr().out
    assert steps >= 1 and f"step {steps}  return {total:g}  lines {lines}" in out
    assert "|" in out  # the board, drawn as ANSI text
    assert (total == -1) if lines == 0 else (total >= lines - 1)  # a Tetris game ends in a game over (-1)
    # greedy and seeded: the same game again
    ckpt = torch.load(runs["ppo"] / "checkpoint.pt", weights_only=False)
    assert play.play_ppo(ckpt, 3, delay=0) == (total, lines, steps)


def test_sac_checkpoint_writes_png_and_gif_beside_it(runs, capsys):
    written = play.main([str(runs["sac"] / "checkpoint.pt"), "--episodes", "2"])
    png, gif = runs["sac"] / "play.png", runs["sac"] / "play.gif"
    assert [Path(p) for p in written] == [png, gif]
    assert png.stat().st_size > 1000 and gif.stat().st_size > 1000
    assert "wrote" in capsys.readouterr().out
    from PIL import Image
    with Image.open(gif) as image:
        assert image.n_frames > 2  # an animation, not one frame


def test_sac_checkpoint_of_an_older_version_plays_with_the_defaults_it_was_made_with(runs, tmp_path):
    """A checkpoint from before the arm-learner search (no her_relabels, no gradient_steps, no
    her_arrival_goal in its args) saw the joints observation on the earlier scale: play.py must
    build that actor and env, not today's defaults."""
    old = tmp_path / "old"
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    try:
        sac_adg.train(sac_adg.Args(env_id="PlanarArm-v0", total_steps=150, learning_starts=100,
                                   adapt_every=25, hidden="16", batch_size=32, buffer_size=1000,
                                   her_relabels=0, env_kwargs='{"observation": "joints", '
                                   '"max_goal_distance": 1.0, "beta": 0.15, "noise_std": 0.03, '
                                   '"swept_check": false}', run_dir=str(old), progress=False))
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
    checkpoint = torch.load(old / "checkpoint.pt", weights_only=False)
    for name in ("her_relabels", "gradient_steps", "her_arrival_goal"):
        del checkpoint["args"][name]
    checkpoint["args"]["env_kwargs"] = "{}"  # the defaults of then, unstated
    torch.save(checkpoint, old / "checkpoint.pt")
    written = play.main([str(old), "--episodes", "1"])
    assert [Path(p) for p in written] == [old / "play.png", old / "play.gif"]


def test_a_saved_policy_plays_as_its_checkpoint(runs, tmp_path, capsys):
    """--save-policy keeps what play() needs (kB, not the checkpoint's replay memory) and the run it
    came from: the policy plays the same greedy game, and the arm's frames."""
    policy = tmp_path / "tetris_policy.pt"
    play.main([str(runs["ppo"]), "--save-policy", str(policy)])
    saved = torch.load(policy, weights_only=False)
    assert set(saved) >= {"agent", "args", "actor", "run", "reached"}
    assert saved["run"] == str(runs["ppo"]) and saved["reached"]["global_step"] == 512
    checkpoint = torch.load(runs["ppo"] / "checkpoint.pt", weights_only=False)
    assert play.play_ppo(saved, 3, delay=0) == play.play_ppo(checkpoint, 3, delay=0)
    arm_policy = tmp_path / "arm_policy.pt"
    play.main([str(runs["sac"]), "--save-policy", str(arm_policy)])
    assert arm_policy.stat().st_size < (runs["sac"] / "checkpoint.pt").stat().st_size / 5
    written = play.main([str(arm_policy), "--episodes", "1", "--out", str(tmp_path / "frames")])
    assert [Path(p) for p in written] == [tmp_path / "frames" / "play.png",
                                         tmp_path / "frames" / "play.gif"]


@pytest.mark.parametrize("name", sorted(play.TRAINED))
def test_the_trained_policies_are_small_and_name_their_committed_runs(name):
    """trained/: each policy ≤ 2 MB, made by a finished adaptive run whose logs are committed under
    figures/data/ and named in trained/README.md."""
    path = ROOT / "trained" / play.TRAINED[name]
    assert path.stat().st_size <= 2_000_000
    policy = torch.load(path, weights_only=False)
    assert policy["args"]["gamma"] == "adaptive" and "made_by" in policy
    logs = ROOT / "figures" / "data" / Path(policy["run"]).relative_to("runs/grid")
    assert (logs / "final.json").exists() and (logs / "evals.csv").exists()
    final = json.loads((logs / "final.json").read_text())
    # finished: PPO ends at the first whole update past --total-steps
    assert policy["reached"]["global_step"] == final["total_steps"] >= policy["args"]["total_steps"]
    row = [line for line in (ROOT / "trained" / "README.md").read_text().splitlines()
           if line.startswith(f"| `{name}` |")]
    assert len(row) == 1 and str(logs.relative_to(ROOT)) in row[0] and path.name in row[0]


def test_a_trained_arm_policy_plays_without_training(tmp_path):
    """python play.py --trained arm, as a new user runs it: the frames in runs/play/arm/ under the
    folder it runs from."""
    p = subprocess.run([sys.executable, str(ROOT / "play.py"), "--trained", "arm", "--episodes", "1"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "runs" / "play" / "arm" / "play.png").stat().st_size > 1000
    assert "wrote runs/play/arm/play.png" in p.stdout


def test_the_trained_tetris_policy_plays_a_game_without_training(tmp_path):
    """python play.py --trained tetris, as a new user runs it: one greedy game drawn in the
    terminal, ending with its placements, return and lines; it writes nothing."""
    p = subprocess.run([sys.executable, str(ROOT / "play.py"), "--trained", "tetris", "--delay", "0"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    last = p.stdout.strip().splitlines()[-1]
    assert last.startswith("step ") and " lines " in last and int(last.split()[-1]) > 0, last
    assert list(tmp_path.iterdir()) == []


# ---- anything else: one line, exit 2 ----------------------------------------------------------
@pytest.mark.parametrize("argv, words", [
    ([], ["give a run folder or checkpoint, or --trained NAME"]),
    (["some_run", "--trained", "arm"], ["one of them"]),
    (["--trained", "chess"], ["invalid choice: 'chess'"]),
    (["--trained", "arm", "--delay", "-1"], ["--delay must be >= 0"]),
])
def test_bad_command_lines(argv, words, capsys):
    assert_play_error(capsys, argv, *words)


def test_save_policy_into_a_missing_folder(runs, tmp_path, capsys):
    assert_play_error(capsys, [str(runs["sac"]), "--save-policy", str(tmp_path / "no" / "p.pt")],
                      "--save-policy: no folder", str(tmp_path / "no"))


def test_nonexistent_path_from_the_shell(tmp_path):
    missing = tmp_path / "no_such_run"
    p = subprocess.run([sys.executable, "play.py", str(missing)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("play.py: error:") and str(missing) in lines[0], p.stderr


def test_folder_without_checkpoint(tmp_path, capsys):
    (tmp_path / "updates.csv").write_text("global_step\n")
    assert_play_error(capsys, [str(tmp_path)], "no checkpoint", str(tmp_path / "checkpoint.pt"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["updates.csv"]


def test_file_that_is_not_a_checkpoint(tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("not a checkpoint\n")
    assert_play_error(capsys, [str(text)], "cannot read", str(text))
    assert not (tmp_path / "play.png").exists()


@pytest.mark.parametrize("content", [{"actor": {}}, {"agent": "dqn"}, [1, 2, 3]])
def test_torch_file_of_no_agent(content, tmp_path, capsys):
    path = tmp_path / "checkpoint.pt"
    torch.save(content, path)
    assert_play_error(capsys, [str(tmp_path)], "not a checkpoint of ppo_adg.py or sac_adg.py")
    assert not (tmp_path / "play.png").exists()
