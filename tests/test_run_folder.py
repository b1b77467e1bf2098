"""Tests of run_folder.py's record of what made a run (made_by.json): the code revision, the CPU and
the versions of every process that ran it, a resume's session appended with its step, and
"unknown" instead of a failure where git cannot tell. Tiny in-process runs, no learning."""
import dataclasses
import json
import platform
import subprocess

import numpy
import pytest
import torch

import ppo_adg
import run_folder
import sac_adg


def tiny_sac(run_dir, **kw):
    """A 150-step arm run (a second or so): updates from step 100."""
    args = dict(total_steps=150, learning_starts=100, adapt_every=25, hidden="16", batch_size=32,
                buffer_size=1000, run_dir=str(run_dir), progress=False)
    return sac_adg.train(sac_adg.Args(**{**args, **kw}))


def tiny_ppo(run_dir):
    """A one-update CartPole run (a second or so)."""
    return ppo_adg.train(ppo_adg.Args(env_id="CartPole-v1", num_envs=4, num_steps=128, hidden="16",
                                      total_steps=512, run_dir=str(run_dir), progress=False))


def record(run_dir):
    return json.loads((run_dir / "made_by.json").read_text())


def head_of(folder):
    """git's HEAD of the checkout holding folder, asked directly; None outside one."""
    done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True)
    if done.returncode != 0:
        return None
    return done.stdout.strip()


@pytest.mark.parametrize("agent", ["ppo_adg", "sac_adg"])
def test_a_run_folder_records_the_code_machine_and_versions_that_made_it(tmp_path, agent):
    run_dir = tmp_path / "run"
    if agent == "ppo_adg":
        tiny_ppo(run_dir)
        args_class = ppo_adg.Args
    else:
        tiny_sac(run_dir)
        args_class = sac_adg.Args
    made = record(run_dir)
    assert made["resumed"] is False
    first, = made["sessions"]
    assert set(first) == {"started_at_step", *run_folder.MADE_BY_FIELDS}
    assert first["started_at_step"] == 0
    # the instruction set torch's kernels run on: "AVX2" and "AVX512" machines may share a name
    assert first["cpu_kernels"] == torch.backends.cpu.get_cpu_capability() != ""
    head = head_of(run_folder.CODE_DIR)
    if head is None:  # a copy of the code outside a git checkout
        assert first["commit"] == "unknown" and first["tree_changed"] == "unknown"
    else:
        assert first["commit"] == head and isinstance(first["tree_changed"], bool)
    assert isinstance(first["cpu"], str) and first["cpu"]
    assert first["python"] == platform.python_version()
    assert first["torch"] == torch.__version__ and first["numpy"] == numpy.__version__
    # args.json holds the agent's Args and nothing else: grid.py compares its keys with the plan's
    saved = json.loads((run_dir / "args.json").read_text())
    assert set(saved) == {field.name for field in dataclasses.fields(args_class)}
    assert saved["resume"] is False


def test_a_resume_appends_its_session_and_the_record_says_resumed(tmp_path):
    run_dir = tmp_path / "run"
    tiny_sac(run_dir)
    first = record(run_dir)["sessions"][0]
    sac_adg.main(["--resume", "--run-dir", str(run_dir), "--total-steps", "200", "--no-progress"])
    made = record(run_dir)
    assert made["resumed"] is True
    assert made["sessions"][0] == first  # the first session as it was written
    resumed = made["sessions"][1]
    assert resumed["resumed_at_step"] == 150
    assert set(resumed) == {"resumed_at_step", *run_folder.MADE_BY_FIELDS}
    assert resumed["commit"] == first["commit"] and resumed["cpu"] == first["cpu"]
    assert json.loads((run_dir / "args.json").read_text())["resume"] is True
    sac_adg.main(["--resume", "--run-dir", str(run_dir), "--total-steps", "250", "--no-progress"])
    steps = [session.get("resumed_at_step") for session in record(run_dir)["sessions"]]
    assert steps == [None, 150, 200]


def test_a_run_made_before_the_record_gets_one_on_its_resume(tmp_path):
    """A run folder without made_by.json (made before it existed), resumed: its first session is
    'not recorded', the resume's is recorded."""
    run_dir = tmp_path / "run"
    tiny_sac(run_dir)
    (run_dir / "made_by.json").unlink()
    sac_adg.main(["--resume", "--run-dir", str(run_dir), "--total-steps", "200", "--no-progress"])
    made = record(run_dir)
    assert made["resumed"] is True
    first, resumed = made["sessions"]
    assert first == {"started_at_step": 0, **dict.fromkeys(run_folder.MADE_BY_FIELDS,
                                                           "not recorded")}
    assert resumed["resumed_at_step"] == 150 and resumed["python"] == platform.python_version()


def test_outside_a_git_checkout_the_record_says_unknown(tmp_path, monkeypatch):
    """The agents copied out of their checkout: the run goes on, and its record says 'unknown'."""
    code = tmp_path / "code"
    code.mkdir()
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))  # no checkout above tmp_path
    monkeypatch.setattr(run_folder, "CODE_DIR", str(code))
    tiny_sac(tmp_path / "run")
    first = record(tmp_path / "run")["sessions"][0]
    assert first["commit"] == "unknown" and first["tree_changed"] == "unknown"
    assert first["cpu"] and first["numpy"] == numpy.__version__


def test_git_missing_hung_or_pointed_nowhere_is_unknown_never_an_error(tmp_path, monkeypatch):
    assert run_folder.code_revision(str(tmp_path / "no_such_folder")) == ("unknown", "unknown")

    def hangs(*args, **kwargs):
        raise subprocess.TimeoutExpired(args[0], run_folder.GIT_TIMEOUT_S)

    with monkeypatch.context() as patch:
        patch.setattr(run_folder.subprocess, "run", hangs)
        assert run_folder.code_revision(run_folder.CODE_DIR) == ("unknown", "unknown")
    monkeypatch.setenv("PATH", str(tmp_path))  # no git on the PATH
    assert run_folder.code_revision(run_folder.CODE_DIR) == ("unknown", "unknown")


def test_the_cpu_model_falls_back_to_what_platform_knows(monkeypatch):
    assert run_folder.cpu_model()  # this machine's, whatever it is

    def no_proc(path, *args, **kwargs):
        raise FileNotFoundError(path)

    monkeypatch.setattr(run_folder, "open", no_proc, raising=False)  # no /proc/cpuinfo (macOS)
    monkeypatch.setattr(platform, "processor", lambda: "arm")
    assert run_folder.cpu_model() == "arm"
    monkeypatch.setattr(platform, "processor", lambda: "")  # Linux often says nothing
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    assert run_folder.cpu_model() == "aarch64"


# ---- the plumbing an agent calls: declared constraints, rows by name --------------------------
@dataclasses.dataclass
class Flags:
    rate: float = run_folder.arg(0.5, "a rate", positive=True)
    share: float = run_folder.arg(0.5, "a share", at_least=0, at_most=1)
    kind: str = run_folder.arg("a", "a kind", choices=("a", "b"))
    gamma: str = run_folder.arg("adaptive", "a discount", check=run_folder.parse_gamma)
    limit: int | None = run_folder.arg(None, "a limit (None: none)", positive=True)
    every: int = run_folder.arg(5, "a period (0: never)", at_least=0)
    resume: bool = run_folder.arg(False, "resume")


@pytest.mark.parametrize("values,message", [
    ({"rate": 0}, "--rate must be > 0, got 0"),
    ({"rate": float("nan")}, "--rate must be > 0, got nan"),
    ({"rate": "fast"}, "--rate must be a number, got 'fast'"),
    ({"share": -0.1}, "--share must be >= 0, got -0.1"),
    ({"share": 1.5}, "--share must be <= 1, got 1.5"),
    ({"kind": "c"}, "--kind must be one of a, b, got 'c'"),
    ({"gamma": "1.5"}, "--gamma must be"),
    ({"limit": -3}, "--limit must be > 0, got -3"),
    ({"every": float("inf")}, "--every must be finite, got inf"),
    ({"every": float("nan")}, "--every must be >= 0, got nan"),
    ({"rate": None}, "--rate must be given for a new run"),
])
def test_check_fields_names_the_flag_whose_declared_constraint_fails(values, message):
    with pytest.raises(run_folder.UserError) as e:
        run_folder.check_fields(Flags(**values))
    assert str(e.value).startswith(message)


def test_check_fields_passes_the_defaults_and_none_where_it_means_the_runs_own():
    run_folder.check_fields(Flags())
    run_folder.check_fields(Flags(limit=None, share=1, kind="b", gamma="0.9"))
    run_folder.check_fields(Flags(rate=None, resume=True))  # a resume: the run's own value


def test_log_writes_each_row_by_column_name_in_the_logs_order(tmp_path):
    args = ppo_adg.Args(env_id="CartPole-v1", run_dir=str(tmp_path / "run"), progress=False)
    run = ppo_adg.open_run(args)
    run.open_logs()
    run.log("episodes", length=7, global_step=3, episode_return=1.5)  # any order, lines empty
    with pytest.raises(KeyError, match="no column paths"):
        run.log("episodes", global_step=4, paths=1)
    for file in run.logs.values():
        file.close()
    lines = (tmp_path / "run" / "episodes.csv").read_text().splitlines()
    assert lines == [",".join(ppo_adg.LOG_COLUMNS["episodes"]), "3,1.5,,7"]
