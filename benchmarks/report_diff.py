"""The reproduction rows of two ``diablo-drake reproduce`` reports side by side: every row
whose measured value, pass or fall differs (what a behaviour-changing change did to them).

    .venv/bin/python benchmarks/report_diff.py docs/reproduction/report.json /tmp/new/report.json
"""

from __future__ import annotations

import json
import sys


def main(argv=None) -> int:
    before_path, after_path = (argv or sys.argv[1:])[:2]
    with open(before_path) as f:
        before = {r["key"]: r for r in json.load(f)["rows"]}
    with open(after_path) as f:
        after = {r["key"]: r for r in json.load(f)["rows"]}
    changed = 0
    for key, a in before.items():
        b = after.get(key)
        if b is None:
            print(f"{key:28s} only in {before_path}")
            changed += 1
            continue
        if (a["measured"], a["pass"], a["fell"]) != (b["measured"], b["pass"], b["fell"]):
            changed += 1
            print(f"{key:28s} {a['scenario']:20s} {a['measured']:.6g} -> {b['measured']:.6g} "
                  f"{a['unit']}; pass {a['pass']} -> {b['pass']}; fell {a['fell']} -> {b['fell']}")
    for key in after.keys() - before.keys():
        print(f"{key:28s} only in {after_path}")
        changed += 1
    passed = (sum(r["pass"] for r in before.values()), sum(r["pass"] for r in after.values()))
    print(f"{changed} of {len(before)} rows differ; passing {passed[0]} -> {passed[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
