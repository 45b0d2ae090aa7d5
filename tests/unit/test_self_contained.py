"""The repository cites no file outside it, and every section of the reconstruction it cites
("spec A.n", "C.n", "Part C item n") is written out in docs/equations.md."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHECKED = ("src", "docs", "examples", "benchmarks", "tests", "README.md")
TEXT = {".py", ".md", ".toml", ".txt", ".json", ".cfg", ".ini", ".yml", ".yaml", ".sh"}
OUTSIDE = re.compile("|".join(["shared" + "/", "seed" + "-equations", "/" + "work/"]))

# Off limits to this branch while the engine rewrite is under way: their module docstrings
# still cite the project's seed and spec paths outside the repository (the replacement lines
# are in the first-minutes report). Remove each name once its file is fixed; the test says
# when.
KNOWN_OFFENDERS: set[str] = set()


def _files():
    for top in CHECKED:
        p = ROOT / top
        for f in ([p] if p.is_file() else sorted(p.rglob("*"))):
            if f.is_file() and f.suffix in TEXT and "__pycache__" not in f.parts:
                yield f.relative_to(ROOT).as_posix(), f.read_text(errors="replace")


def test_no_citation_of_a_path_outside_the_repository():
    offenders = {rel for rel, text in _files() if OUTSIDE.search(text)}
    assert offenders - KNOWN_OFFENDERS == set()
    assert KNOWN_OFFENDERS <= offenders, \
        f"fixed, remove from KNOWN_OFFENDERS: {sorted(KNOWN_OFFENDERS - offenders)}"


def _numbers(pattern, text):
    out = set()
    for m in re.finditer(pattern, text):
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        out.update(range(lo, hi + 1))
    return out


def test_every_cited_section_and_check_is_written_out():
    eq = (ROOT / "docs" / "equations.md").read_text()
    sections = {int(n) for n in re.findall(r"^## A\.(\d+) ", eq, re.M)}
    checks = {int(n) for n in re.findall(r"^\| C\.(\d+) \|", eq, re.M)}
    assert sections == set(range(1, 14)) and checks == set(range(1, 26))
    cited_a, cited_c = set(), set()
    for rel, text in _files():
        if rel == "docs/equations.md":
            continue
        cited_a |= _numbers(r"\bA\.(\d+)(?:\s*-\s*A\.(\d+))?", text)
        cited_c |= _numbers(r"\bC\.(\d+)\b(?:-(\d+))?", text)
        cited_c |= _numbers(r"Part C items? (\d+)(?:-(\d+))?", text)
    assert cited_a and cited_a <= sections, sorted(cited_a - sections)
    assert cited_c and cited_c <= checks, sorted(cited_c - checks)
