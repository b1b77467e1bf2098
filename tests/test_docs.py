"""README.md and docs/*.md point only at things that exist: every relative link (and its #anchor),
every backticked file path and every file a fenced command names resolves to a file or folder of
the repository. URLs are not fetched; paths under runs/ and .venv/ (made by running the code) and
names with a placeholder (`<task>`, `RUN_FOLDER`) are not files to check."""
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
COMMENT = re.compile(r"<!--.*?-->", re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
CODE = re.compile(r"`([^`\n]+)`")
PATH = re.compile(r"[\w.*-]+(/[\w.*-]*)*")  # no spaces, brackets or placeholders
EXTENSIONS = {"py", "md", "png", "gif", "csv", "json", "pt", "gz", "txt", "cfg", "toml", "sh"}
# bare names that are not the repository's files: what a run writes into its folder, what the
# docs' commands write (cells.txt, tetris.txt), and a peer's file named for comparison
NOT_IN_THE_REPO = {"args.json", "made_by.json", "final.json", "checkpoint.pt", "episodes.csv",
                   "updates.csv", "evals.csv", "train.csv", "process_cpu.csv", "play.png", "play.gif",
                   "cells.txt", "tetris.txt", "sac_continuous_action.py"}
SKIPPED_FOLDERS = {".git", ".venv", "runs", "__pycache__"}


def repository_names():
    """{basename} of every file and folder in the repository (build and run folders aside)."""
    names = set()
    for path in ROOT.rglob("*"):
        parts = path.relative_to(ROOT).parts
        if not SKIPPED_FOLDERS & set(parts) and not parts[0].endswith(".egg-info"):
            names.add(path.name)
    return names


def slug(heading):
    """GitHub's anchor for a heading: a link's text only, lower case, punctuation but - and _
    dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path):
    text = FENCE.sub("", path.read_text())
    seen, found = {}, set()
    for line in text.splitlines():
        if re.match(r"#{1,6} ", line):
            base = slug(line.lstrip("#"))
            found.add(base if base not in seen else f"{base}-{seen[base]}")
            seen[base] = seen.get(base, 0) + 1
    return found


def prose(path):
    """The text outside fenced blocks and HTML comments (the tables' copy markers are checked by
    test_figures.py)."""
    return COMMENT.sub("", FENCE.sub("", path.read_text()))


def is_file_name(token):
    """A backticked token that names a file or folder: a path with a slash, or a name with a file
    extension (not a dotted Python name like `tetris.decode_action`)."""
    if not PATH.fullmatch(token) or token.startswith(("-", "runs/", ".venv/")):
        return False
    return "/" in token or token.rsplit(".", 1)[-1] in EXTENSIONS


def resolves(token, document, names):
    if "*" in token:
        return any(ROOT.glob(token.rstrip("/")))
    if "/" not in token.rstrip("/"):  # a bare name: some file of that name, or a known non-file
        return token.rstrip("/") in names or token in NOT_IN_THE_REPO
    return (ROOT / token).exists() or (document.parent / token).exists()


def broken_links(document):
    broken = []
    for target in LINK.findall(prose(document)):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        path = (document.parent / file) if file else document
        if not path.exists():
            broken.append(f"{target}: no such file")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(f"{target}: no heading #{anchor} in {path.name}")
    return broken


def missing_names(document):
    """Backticked names, or words of a backticked command (`python figures/grid.py ...`), that
    name no file; and the names the parser took for files."""
    names = repository_names()
    tokens = [word for span in CODE.findall(prose(document)) for word in span.split()]
    checked = [t for t in tokens if is_file_name(t)]
    return [t for t in checked if not resolves(t, document, names)], checked


def missing_command_files(document):
    """In fenced blocks: every word that is a .py, .md or .png file outside runs/."""
    missing = []
    for block in FENCE.findall(COMMENT.sub("", document.read_text())):
        for line in block.splitlines():
            try:
                words = shlex.split(line, comments=True)
            except ValueError:  # an unbalanced quote in a Python snippet
                words = line.split()
            for word in words:
                if (re.fullmatch(r"[\w./-]+\.(py|md|png)", word) and not word.startswith("runs/")
                        and not (ROOT / word).exists()):
                    missing.append(word)
    return missing


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(document):
    assert not broken_links(document)


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_backticked_file_name_exists(document):
    missing, checked = missing_names(document)
    assert not missing
    if document.name in ("README.md", "agents.md", "experiments.md"):
        assert len(checked) >= 10  # the parser found them


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_file_a_command_names_exists(document):
    assert not missing_command_files(document)


def test_the_link_checkers_catch_what_they_should(tmp_path):
    assert slug("Why γ1 meets where it does") == "why-γ1-meets-where-it-does"
    assert slug("The main job's time") == "the-main-jobs-time"
    assert slug("Planar-arm environment (`arm_env.py`)") == "planar-arm-environment-arm_envpy"
    assert slug("A ([x](y.md))") == "a-x"
    assert is_file_name("figures/tables.md") and is_file_name("ppo_adg.py")
    assert is_file_name("figures/data/pilot_*/")
    assert not is_file_name("tetris.decode_action") and not is_file_name("--total-steps")
    assert not is_file_name("runs/Tetris-v0__adaptive__s1/")
    assert not is_file_name("figures/data/<task>/")
    names = repository_names()
    assert "grid.py" in names and "same_logs.py" in names
    assert resolves("grid.py", ROOT / "README.md", names)
    assert not resolves("figures/no_such.md", ROOT / "README.md", names)
    assert not resolves("no_such.py", ROOT / "README.md", names)
    assert resolves("figures/data/pilot_*/", ROOT / "README.md", names)
    bad = tmp_path / "bad.md"
    bad.write_text("# Title\n\n[ok](#title) [gone](#nowhere) [lost](nothing.md) ![x](../x.png)\n"
                   "[readme](%s#set-up) `figures/gone.py` `python figures/grid.py` `tetris.step`\n"
                   "```bash\npython figures/missing.py  # a comment naming other.py\n```\n"
                   % (ROOT / "README.md"))
    assert broken_links(bad) == ["#nowhere: no heading #nowhere in bad.md",
                                 "nothing.md: no such file", "../x.png: no such file"]
    assert missing_names(bad) == (["figures/gone.py"], ["figures/gone.py", "figures/grid.py"])
    assert missing_command_files(bad) == ["figures/missing.py"]


def test_the_readme_test_command_is_what_ci_runs():
    """The README's set-up commands: the main job and the tests; `.ci/run` runs the second."""
    readme = (ROOT / "README.md").read_text()
    setup = readme[readme.index("## Set up"):]
    main_job, tests = FENCE.findall(setup)[:2]
    assert main_job.strip() == ("python3 -m venv .venv && . .venv/bin/activate && pip install "
                                "torch==2.13.0 && pip install -e . && python ppo_adg.py "
                                "--gamma adaptive --seed 1")
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert tests.strip() == ci
