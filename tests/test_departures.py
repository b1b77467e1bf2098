"""The departures from the paper are flagged where they happen: every `# departs from <paper>:`
comment in the product has its row in docs/departures.md, and every row there has its comment."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = ("ppo_adg.py", "sac_adg.py", "arm_env.py", "tetris.py", "run_folder.py")
COMMENT = re.compile(r"#\s*departs from ([^:]+):")


def flagged_in_code():
    """{(file, paper reference)} of the comments, e.g. ("ppo_adg.py", "Eq. 18")."""
    found = set()
    for name in FILES:
        for match in COMMENT.finditer((ROOT / name).read_text()):
            found.add((name, match.group(1).strip()))
    return found


def listed_in_docs():
    """{(file, paper reference)} of docs/departures.md's table rows (a row may name two files)."""
    listed = set()
    for line in (ROOT / "docs" / "departures.md").read_text().splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].startswith("`"):
            continue
        for name in re.findall(r"`([^`]+)`", cells[0]):
            listed.add((name, cells[1]))
    return listed


def test_every_departure_comment_has_its_row_and_every_row_its_comment():
    code = flagged_in_code()
    docs = listed_in_docs()
    assert len(code) >= 10  # the parser found the comments (ten distinct places today)
    assert code - docs == set(), "flagged in the code, missing from docs/departures.md"
    assert docs - code == set(), "listed in docs/departures.md, not flagged in the code"


def test_the_paper_references_are_ones_the_paper_has():
    for _name, reference in flagged_in_code():
        assert re.fullmatch(r"Eq\. \d+( and \d+)?|Algorithm A[12] line \d+|section \d(\.\d)?",
                            reference), reference
