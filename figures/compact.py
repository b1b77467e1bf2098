"""Compact logs of long runs: what `figures/data/` keeps of a run folder, and how it is read back.

A 20M-placement Tetris run logs about 250k games (episodes.csv, several MB); a figure needs their
average over stretches of the run. `compact_run` keeps the run's args.json, made_by.json,
final.json, evals.csv, process_cpu.csv (where grid.py wrote one) and updates.csv (gzipped) whole,
and replaces episodes.csv by `train.csv`: a row per block of `every` updates with the block's last
update row (global_step, update, gamma1, ... as updates.csv) and its training episodes' count,
mean and max of each measure (`games`, `lines_mean`, `lines_max`, ...).

    python figures/compact.py runs/search/mlp_s1 figures/data/tetris_search/mlp__s1 --every 10
"""

import argparse
import csv
import gzip
import io
import shutil
import sys
from pathlib import Path

# those a run has; made_by.json: what made it (run_folder.py: its code revision, CPU and
# versions, a session per process)
KEEP = ("args.json", "made_by.json", "final.json", "evals.csv", "process_cpu.csv")


def read_csv(path):
    """Rows of a CSV as dicts; `path` may also be the .csv.gz beside it (committed logs are
    gzipped)."""
    path = Path(path)
    if not path.exists() and Path(str(path) + ".gz").exists():
        path = Path(str(path) + ".gz")
    with (gzip.open(path, "rt", newline="") if path.suffix == ".gz"
          else open(path, newline="")) as f:
        return list(csv.DictReader(f))


def block_rows(updates, episodes, every):
    """One dict per block of `every` updates: its last update row, then 'games' (episodes that ended
    in the block) and '<measure>_mean', '<measure>_max' for each episode column but global_step."""
    measures = [c for c in (episodes[0] if episodes else {}) if c != "global_step"]
    rows, e = [], 0
    for end in range(every - 1, len(updates) + every - 1, every):
        last = updates[min(end, len(updates) - 1)]
        step = int(last["global_step"])
        block = []
        while e < len(episodes) and int(episodes[e]["global_step"]) <= step:
            block.append(episodes[e])
            e += 1
        row = dict(last, games=len(block))
        for m in measures:
            values = [float(x[m]) for x in block if x[m] != ""]
            row[f"{m}_mean"] = round(sum(values) / len(values), 4) if values else ""
            row[f"{m}_max"] = max(values) if values else ""
        rows.append(row)
    return rows


class CompactError(ValueError):
    """A run folder that cannot be compacted (unfinished, or with no update logged)."""


def compact_run(src, dst, every=10, unfinished=False):
    """Write src's compact form into dst (made if missing); returns the number of train.csv rows.
    src may hold the logs gzipped (a committed run). An unfinished run is refused unless
    `unfinished` (grid.py --collect copies runs so far); its last block may hold fewer updates."""
    src, dst = Path(src), Path(dst)
    if not unfinished and not (src / "final.json").exists():
        raise CompactError(f"{src} has no final.json (unfinished runs are not compacted)")
    updates = read_csv(src / "updates.csv")
    if not updates:
        raise CompactError(f"{src} logged no update")
    dst.mkdir(parents=True, exist_ok=True)
    for name in KEEP:
        if (src / name).exists():
            shutil.copyfile(src / name, dst / name)
    if (src / "updates.csv").exists():
        with (open(src / "updates.csv", "rb") as f,
              gzip.GzipFile(dst / "updates.csv.gz", "wb", mtime=0) as out):
            shutil.copyfileobj(f, out)
    else:  # a committed run: its updates.csv.gz as it is
        shutil.copyfile(src / "updates.csv.gz", dst / "updates.csv.gz")
    rows = block_rows(updates, read_csv(src / "episodes.csv"), every)
    (dst / "train.csv").write_text(csv_text(rows))
    return len(rows)


def csv_text(rows):
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("src", help="a finished run folder")
    parser.add_argument("dst", help="its compact copy (made if missing)")
    parser.add_argument("--every", type=int, default=10, help="updates per train.csv row")
    args = parser.parse_args(argv)
    if args.every < 1:
        parser.error("--every must be >= 1")
    try:
        print(f"{args.dst}: {compact_run(args.src, args.dst, args.every)} rows", file=sys.stderr)
    except CompactError as e:
        parser.exit(2, f"compact.py: error: {e}\n")


if __name__ == "__main__":
    main()
