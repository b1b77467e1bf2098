"""Do two versions of an agent compute the same run? Rerun a committed run from its args.json for a
short budget, with today's code and with the code of another git revision, and compare the logs
row by row, every column but the timings; then compare today's rerun with the committed logs.

    python benchmarks/same_logs.py figures/data/tetris/Tetris-v0__adaptive__s1 \\
        --total-steps 819200 --against 255498e
    python benchmarks/same_logs.py figures/data/arm_episodic/PlanarArm-v0__adaptive__s1 \\
        --total-steps 20000 --against 255498e

The reruns go to temporary folders; --against checks the revision out in a temporary git worktree
(removed at the end). Compared: updates.csv, episodes.csv (against a compacted Tetris run:
train.csv, rebuilt from the rerun's episodes by figures/compact.py) and evals.csv, up to the
rerun's last step. The committed logs are reproduced to the bit only on a CPU whose float kernels
match the one they were made on (torch's matmuls differ between AVX2 and AVX-512 in the last
digits), so the two reruns on one machine are the test of a refactoring. Exit status 0 when every
comparison that is asked for holds, 1 otherwise.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "figures"))
sys.path.insert(0, str(ROOT))
import compact  # noqa: E402  (figures/: reads .csv.gz, rebuilds train.csv)
import run_folder  # noqa: E402  (older sac_adg runs' arguments as today's flags)

TIMINGS = ("sps", "train_cpu_s")
NOT_PASSED = ("total_steps", "run_dir", "runs_root", "resume", "progress")


def without_timings(rows):
    return [{k: v for k, v in row.items() if k not in TIMINGS} for row in rows]


def up_to(rows, last_step):
    return [row for row in rows if int(float(row["global_step"])) <= last_step]


def compare(name, ours, theirs):
    """Print one line for a log; True if the rows are the same, as many and in order."""
    for number, (mine, other) in enumerate(zip(ours, theirs)):
        if mine != other:
            differing = [k for k in mine if mine.get(k) != other.get(k)]
            print(f"  {name}: row {number + 1} (step {mine.get('global_step')}) differs in "
                  f"{', '.join(differing)}")
            return False
    if len(ours) != len(theirs) or not ours:
        print(f"  {name}: {len(ours)} rows against {len(theirs)}")
        return False
    print(f"  {name}: {len(ours)} rows identical (timings aside)")
    return True


def rerun(code_root, saved, total_steps, run_dir):
    """Run the agent in code_root with a committed run's arguments and another budget."""
    agent = "ppo_adg.py"
    if "learning_starts" in saved:
        agent = "sac_adg.py"
    command = [sys.executable, agent]
    for name, value in saved.items():
        if name in NOT_PASSED or value is None:
            continue
        option = "--" + name.replace("_", "-")
        if value is True:
            command.append(option)
        elif value is False:
            command.append("--no-" + name.replace("_", "-"))
        else:
            command += [option, str(value)]
    command += ["--total-steps", str(total_steps), "--run-dir", str(run_dir), "--no-progress"]
    subprocess.run(command, check=True, cwd=code_root, stdout=subprocess.DEVNULL)
    return run_dir


def compare_reruns(ours, theirs):
    same = True
    for name in ("updates.csv", "episodes.csv", "evals.csv"):
        same &= compare(name, without_timings(compact.read_csv(ours / name)),
                        without_timings(compact.read_csv(theirs / name)))
    return same


def compare_with_committed(ours, committed):
    updates = compact.read_csv(ours / "updates.csv")
    last_step = int(updates[-1]["global_step"])
    committed_updates = up_to(compact.read_csv(committed / "updates.csv"), last_step)
    same = compare("updates.csv", without_timings(updates), without_timings(committed_updates))
    if (committed / "train.csv").exists():  # a compacted run: its games averaged per block
        train = compact.read_csv(committed / "train.csv")
        every = int(train[0]["update"])
        full_blocks = len(updates) - len(updates) % every
        blocks = compact.block_rows(updates[:full_blocks], compact.read_csv(ours / "episodes.csv"),
                                    every)
        ours_train = [{k: str(v) for k, v in row.items()} for row in blocks]
        same &= compare("train.csv", without_timings(ours_train),
                        without_timings(train[:len(ours_train)]))
    else:
        same &= compare("episodes.csv", compact.read_csv(ours / "episodes.csv"),
                        up_to(compact.read_csv(committed / "episodes.csv"), last_step))
    committed_evals = up_to(compact.read_csv(committed / "evals.csv"), last_step)
    steps = {row["global_step"] for row in committed_evals}
    our_evals = [row for row in compact.read_csv(ours / "evals.csv") if row["global_step"] in steps]
    same &= compare("evals.csv", without_timings(our_evals), without_timings(committed_evals))
    return same


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("committed", type=Path, help="a committed run folder under figures/data/")
    parser.add_argument("--total-steps", type=int, required=True, help="the reruns' budget")
    parser.add_argument("--against", metavar="REV", help="rerun with this git revision's code too")
    parser.add_argument("--require-committed", action="store_true",
                        help="fail unless today's rerun also equals the committed logs")
    args = parser.parse_args(argv)
    saved = json.loads((args.committed / "args.json").read_text())
    scratch = Path(tempfile.mkdtemp(prefix="same_logs_"))
    print(f"{args.committed}, {args.total_steps:,} steps:")
    today = saved
    if "learning_starts" in saved:  # sac_adg: older runs' changed defaults spelt out
        today = run_folder.sac_args_as_today(saved)
    ours = rerun(ROOT, today, args.total_steps, scratch / "today")
    same = True
    if args.against:
        worktree = scratch / "code"
        subprocess.run(["git", "worktree", "add", "--detach", "--quiet", str(worktree),
                        args.against], check=True, cwd=ROOT)
        try:
            # the same arguments as today's rerun: both codes compute one run (REV must know
            # today's flags; a sac_adg run made before issue 37 states --her-arrival-goal)
            theirs = rerun(worktree, today, args.total_steps, scratch / "reference")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(worktree)], cwd=ROOT)
        print(f" today's code against {args.against}'s, on this machine:")
        same = compare_reruns(ours, theirs)
    print(" today's code against the committed logs:")
    same_as_committed = compare_with_committed(ours, args.committed)
    if args.require_committed:
        same &= same_as_committed
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
