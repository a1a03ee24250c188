"""The docs, the examples and the package describe what is: no issue numbers, no rounds of
work, no "as before". Each hit is named file:line with the words that matched."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Words that tell the project's history instead of what the code does (case-insensitive).
#: Not banned: "round" as arithmetic ("rounded", round(x)), "ground", "surround", the
#: spacewalk's split "wave", "now" and "before" about time in a run.
HISTORY = [re.compile(p, re.I) for p in (
    r"\bissues? #?\d",                    # "issue 15", "issue 14.4"
    r"\bthe issue(?:'s)?\b",               # "the issue asks", "the ranges"
    r"\brounds? \d",                       # "round 4"
    r"\b(?:first|second|third|fourth|fifth|last|next|previous|earlier|later|this|that) "
    r"(?:round|wave|session)s?\b",         # "the third round", "the first wave's name"
    r"\blast session\b",
    r"\bas before\b",
    r"\bpreviously\b",
    r"\bformerly\b",
    r"\b(?:before|after) (?:the|this) change\b",
    r"\b(?:they|it|we) used to\b",
)]



def _files():
    yield ROOT / "README.md"
    for folder, suffixes in (("docs", {".md"}), ("examples", {".py", ".md", ".yaml", ".ipynb"}),
                             ("diablo_drake", {".py", ".md", ".yaml"})):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in suffixes and path.is_file():
                yield path


def history_hits(files) -> list[str]:
    hits = []
    for path in files:
        name = path.relative_to(ROOT).as_posix()
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            found = [m.group(0) for p in HISTORY for m in p.finditer(line)]
            if found:
                hits.append(f"{name}:{number}: {', '.join(found)}")
    return hits


def test_no_history_words():
    hits = history_hits(_files())
    assert not hits, "state what is, not how it came to be:\n" + "\n".join(hits)


def test_the_patterns_catch_history_and_pass_plain_words():
    history = ["since issue 15 the manager", "(issue 14.4)", "in round 4", "the third round",
               "the first wave's name", "in the last session", "runs as before",
               "previously it fell", "the issue asks for 70 %", "They used to fall"]
    plain = ["rounded to whole periods", "on the ground", "surround", "round(x / dt)",
             "a 0.2 Hz split wave", "the wave's frequency", "the input now", "rounds of 0.2 s",
             "before the first step", "the first period", "a session of teleop"]
    assert [line for line in history if not any(p.search(line) for p in HISTORY)] == []
    assert [line for line in plain if any(p.search(line) for p in HISTORY)] == []
