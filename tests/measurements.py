#!/usr/bin/env python3
"""Writes one section of docs/measurements.md: the body read from standard input replaces everything between
`<!-- begin NAME -->` and `<!-- end NAME -->` (the section is appended when the page lacks it). The scripts that
measure call it (`tests/fresh_clone.sh`, `sstg bench speed --record`), so no figure in that page is typed by hand.

    python3 tests/measurements.py NAME < body.md
    python3 tests/measurements.py --page README.md NAME < body.md   (a marked block of another page)
"""

import os
import pathlib
import sys
import tempfile

HEADER = """# Measurements

Every section of this page is written by the script that measured it, with the commit and the date of the run,
except the last one, which holds what earlier sessions typed by hand before the rule and says so. The machine is small and shared (2 cores): read the figures as medians and ratios,
and expect 1.2–2× swings between runs at different hours.
"""


def main() -> int:
    args = sys.argv[1:]
    root = pathlib.Path(__file__).resolve().parent.parent
    page = root / "docs" / "measurements.md"
    if len(args) == 3 and args[0] == "--page":
        page = root / args[1]
        if not page.exists():
            print(f"tests/measurements.py: {page} does not exist", file=sys.stderr)
            return 2
        args = args[2:]
    if len(args) != 1 or not args[0].replace("-", "").isalnum():
        print("usage: tests/measurements.py [--page PAGE] NAME < body.md  (NAME: letters, digits and dashes)", file=sys.stderr)
        return 2
    name = args[0]
    body = sys.stdin.read().strip("\n")
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    block = f"{begin}\n{body}\n{end}"
    text = page.read_text() if page.exists() else HEADER
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        tail = rest.split(end, 1)[1]
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    fd, tmp = tempfile.mkstemp(dir=page.parent, prefix=".measurements.")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, page)
    print(f"wrote section {name!r} of {page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
