#!/usr/bin/env python3
"""Checks the dependency rules of ARCHITECTURE.md (its `dependency-rules` block) against `cargo metadata`
and `cargo tree`.

* A crate may depend only on crates above it in the layer list (no cycles, no upward edges).
* Heavy or application-only dependencies stay where ARCHITECTURE.md allows them, transitively.
* Ground truth stays in the evaluator lane: no mapping or planning crate reaches sstg-eval.
Exits non-zero with one line per violation.
"""

import json
import subprocess
import sys

def rules() -> dict:
    """The `dependency-rules` TOML block of ARCHITECTURE.md: the one place the rules are written."""
    import pathlib
    import tomllib
    text = (pathlib.Path(__file__).resolve().parent.parent / "ARCHITECTURE.md").read_text()
    marker = "# dependency-rules"
    start = text.index(marker)
    block = text[start:text.index("```", start)]
    return tomllib.loads(block)


RULES = rules()
LAYERS = RULES["layers"]
# external crate -> the only workspace crates allowed to reach it (transitively, normal dependencies)
ALLOWED = {k: set(v) for k, v in RULES["reach"].items()}
# Ground truth reaches no mapping or planning source file.
FORBIDDEN = RULES["forbidden_in_source"]
# file -> words it may name anyway (each exception is explained beside it in ARCHITECTURE.md)
EXCEPT = RULES.get("allowed_in_source", {})


def boundary_problems() -> list:
    import pathlib
    problems = []
    repo = pathlib.Path(__file__).resolve().parent.parent
    for rel, words in FORBIDDEN.items():
        root = repo / rel
        for path in sorted(root.rglob("*.rs")):
            allowed = set(EXCEPT.get(str(path.relative_to(repo)), []))
            for n, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("//")[0]
                for word in words:
                    if word in code and word not in allowed:
                        problems.append(f"{path.relative_to(repo)}:{n} names {word} (ground truth is for sstg-eval only)")
    return problems


def main() -> int:
    meta = json.loads(subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--locked"],
        check=True, capture_output=True, text=True).stdout)
    members = {p["name"]: p for p in meta["packages"]}
    problems = []
    for name, pkg in members.items():
        if name not in LAYERS:
            problems.append(f"{name}: not in the layer list of ARCHITECTURE.md (add it there and here)")
            continue
        for dep in pkg["dependencies"]:
            if dep["name"] in LAYERS and dep.get("kind") in (None, "normal"):
                if LAYERS.index(dep["name"]) >= LAYERS.index(name):
                    problems.append(f"{name} depends on {dep['name']}, which is not above it in the layer list")
    for name in members:
        tree = subprocess.run(
            ["cargo", "tree", "-p", name, "-e", "normal", "--prefix", "none", "--format", "{p}", "--locked"],
            check=True, capture_output=True, text=True).stdout
        reached = {line.split()[0] for line in tree.splitlines() if line.strip()}
        for external, allowed in ALLOWED.items():
            if external in reached and name not in allowed:
                problems.append(f"{name} reaches {external} (allowed only in {', '.join(sorted(allowed))})")
    problems.extend(boundary_problems())
    for p in problems:
        print(f"dependency rule violated: {p}")
    if not problems:
        print(f"dependency rules hold for {len(members)} crates")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
