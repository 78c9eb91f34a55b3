"""The repository stands alone: nothing in it cites files a clone does not
have (the design notes outside the tree, a tracker's issue numbers). What the
code relies on is said in docs/ and cited there."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# The names are assembled so that this file, checked like every other, spells none of them.
_NOTES = ("DESIGN" + ".md", "BUILD" + "-NOTES", ".." + "/shared")
OUTSIDE = re.compile("|".join(re.escape(n) for n in _NOTES) + r"|\b[Ii]ssues?" + r" #?[0-9]+")


def tracked_text_files():
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in listed.decode().split("\0"):
        path = ROOT / name
        if name and path.is_file():
            try:
                yield name, path.read_text(encoding="utf-8")
            except UnicodeDecodeError:
                continue  # binary data (sample logs)


def test_no_file_cites_what_a_clone_does_not_have():
    hits = [f"{name}:{number}: {line.strip()}"
            for name, text in tracked_text_files()
            for number, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert not hits, "cite docs/ instead:\n" + "\n".join(hits)


def test_the_check_sees_a_citation():
    design, notes, shared = _NOTES
    assert OUTSIDE.search(f"see {design} section 5") and OUTSIDE.search(f"the {notes} file")
    assert OUTSIDE.search("targets (issue" + " 6)") and OUTSIDE.search(f"{shared}/paper")
    assert not OUTSIDE.search("docs/build.md") and not OUTSIDE.search("the issues of a tracker")
