#!/usr/bin/env python3
"""Checks the dependency rules of ARCHITECTURE.md (its `dependency-rules` block) against `cargo metadata`
and `cargo tree`.

* A crate may depend only on crates above it in the layer list (no cycles, no upward edges).
* Heavy or application-only dependencies stay where ARCHITECTURE.md allows them, transitively.
* Ground truth stays in the evaluator lane: no mapping or planning crate reaches sstg-eval.
* The runner (`runner`) implements no stage.
* Sibling crates (the `siblings` groups) do not depend on each other, even though the layer list would allow it.
* No source file is over the size caps (`[size]`), unless it is listed with a reason.
* The project stands alone: no tracked file reads the reference folder beside a developer's checkout.
* A target that opts out of a test harness (`test = false`, `doctest = false` in its Cargo.toml) has no tests of that
  kind in its sources, so none is silently skipped.
Exits non-zero with one line per violation.
"""

import json
import re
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


SIBLINGS = RULES.get("siblings", [])
SIZE = RULES.get("size", {})


def runner_problems() -> list:
    """The runner (`[runner]` crates) resolves, keys, caches and runs stages; it implements none."""
    import pathlib
    problems = []
    repo = pathlib.Path(__file__).resolve().parent.parent
    for rel in RULES.get("runner", []):
        for path in sorted((repo / rel).rglob("*.rs")):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("//")[0]
                if re.search(r"\bimpl\b.*\b(sstg_stage_api::)?Stage for\b", code):
                    problems.append(f"{path.relative_to(repo)}:{n} implements a stage; stages live beside their "
                                    "methods (ARCHITECTURE.md), the runner only runs them")
    return problems


def tracked_files() -> list:
    out = subprocess.run(["git", "ls-files", "-z"], check=True, capture_output=True, text=True).stdout
    return [f for f in out.split("\0") if f]


def size_problems(files: list) -> list:
    """Source files over the caps of `[size]`, unless `[size.allowed]` names them with a reason."""
    import pathlib
    problems = []
    max_lines, max_bytes = SIZE.get("max_lines", 1000), SIZE.get("max_bytes", 60_000)
    allowed = SIZE.get("allowed", {})
    for rel in files:
        if not rel.endswith(".rs"):
            continue
        path = pathlib.Path(rel)
        if not path.exists():
            continue
        data = path.read_bytes()
        lines = data.count(b"\n")
        if (lines > max_lines or len(data) > max_bytes) and rel not in allowed:
            problems.append(f"{rel}: {lines} lines, {len(data)} bytes (caps: {max_lines} lines, {max_bytes} bytes); "
                            "split it by concern, or list it under [size.allowed] with a reason")
    for rel in allowed:
        if not pathlib.Path(rel).exists():
            problems.append(f"[size.allowed] names {rel}, which does not exist (remove the line)")
    return problems


def standalone_problems(files: list) -> list:
    """Tracked files that read the reference folder beside a developer's checkout: a fresh clone has none."""
    import pathlib
    needle = "../" + "shared"  # split, so this file does not name it
    problems = []
    for rel in files:
        path = pathlib.Path(rel)
        if not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if needle in line:
                problems.append(f"{rel}:{n} reads {needle} (copy what it needs into the repository, with its licence)")
    return problems


TEST_ATTRIBUTE = re.compile(r"#\[(\w+::)?test\b|\bproptest!")
FENCE = re.compile(r"^\s*//[/!]\s*```\s*([\w,-]*)")
NOT_RUN = {"text", "ignore", "sh", "toml", "json", "sql", "console", "csv", "python", "bash"}


def harness_problems(packages: list) -> list:
    """Targets with `test = false` whose sources hold a test, or `doctest = false` whose docs hold an example."""
    import pathlib
    repo = pathlib.Path(__file__).resolve().parent.parent
    problems = []
    for pkg in packages:
        for target in pkg["targets"]:
            kinds = set(target["kind"])
            if not kinds & {"lib", "rlib", "bin"}:
                continue
            src = pathlib.Path(target["src_path"]).parent
            for path in sorted(src.rglob("*.rs")):
                rel = path.relative_to(repo)
                fence_open = False
                for n, line in enumerate(path.read_text().splitlines(), 1):
                    if not target.get("test", True) and TEST_ATTRIBUTE.search(line.split("//")[0]):
                        problems.append(f"{rel}:{n}: a test in {pkg['name']}'s {target['name']}, whose Cargo.toml "
                                        "says test = false (move it to tests/, or drop test = false)")
                    fence = FENCE.match(line)
                    if fence:
                        langs = set(fence.group(1).split(",")) - {""}
                        if not fence_open and not target.get("doctest", True) and not langs & NOT_RUN:
                            problems.append(f"{rel}:{n}: a doc example in {pkg['name']}, whose Cargo.toml says "
                                            "doctest = false (mark it ```text, or drop doctest = false)")
                        fence_open = not fence_open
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
                for group in SIBLINGS:
                    if name in group and dep["name"] in group:
                        problems.append(f"{name} depends on {dep['name']}: siblings {group} must not depend on each other")
    for name in members:
        tree = subprocess.run(
            ["cargo", "tree", "-p", name, "-e", "normal", "--prefix", "none", "--format", "{p}", "--locked"],
            check=True, capture_output=True, text=True).stdout
        reached = {line.split()[0] for line in tree.splitlines() if line.strip()}
        for external, allowed in ALLOWED.items():
            if external in reached and name not in allowed:
                problems.append(f"{name} reaches {external} (allowed only in {', '.join(sorted(allowed))})")
    problems.extend(boundary_problems())
    problems.extend(runner_problems())
    problems.extend(harness_problems(list(members.values())))
    files = tracked_files()
    problems.extend(size_problems(files))
    problems.extend(standalone_problems(files))
    for p in problems:
        print(f"dependency rule violated: {p}")
    if not problems:
        print(f"dependency rules hold for {len(members)} crates")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
