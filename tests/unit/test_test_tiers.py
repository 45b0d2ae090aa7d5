"""The slow tier's list (tests/conftest.py) names tests that exist: a renamed test would
otherwise fall into the fast tier unnoticed."""

import ast
from pathlib import Path

from tests.conftest import SLOW_TESTS

ROOT = Path(__file__).resolve().parents[2]


def test_every_listed_slow_test_exists():
    missing = []
    for path, names in SLOW_TESTS.items():
        tree = ast.parse((ROOT / path).read_text())
        defined = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        missing += [f"{path}::{n}" for n in names if n not in defined]
    assert missing == []
