"""The package's layers, read from the source (no import): who may import whom.

- the scenarios never import the studies or the command line (the studies import the
  scenarios; a circle made ``adaptctl.scenarios`` and ``adaptctl.studies`` load each other);
- no library module outside ``adaptctl.cli`` imports the command line or ``argparse``: a
  library function takes values, never an argparse namespace;
- every command module of ``adaptctl.cli`` is registered, and each has ``add_parser`` and
  ``run``.
"""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "src" / "adaptctl"


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (function-level imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _modules(sub: str = "") -> list[Path]:
    return sorted((PKG / sub).rglob("*.py"))


def test_the_probe_sees_function_level_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def g():\n    from adaptctl.studies.sweep import sweep\n    import argparse\n")
    assert {"adaptctl.studies.sweep", "argparse"} <= _imports(f)


@pytest.mark.parametrize("path", _modules("scenarios"), ids=lambda p: p.name)
def test_scenarios_import_no_study_and_no_cli(path):
    bad = {m for m in _imports(path)
           if m.startswith(("adaptctl.studies", "adaptctl.cli", "adaptctl.report"))}
    assert not bad, f"{path.name} imports {sorted(bad)}"


def test_no_library_module_imports_the_cli_or_argparse():
    bad = {}
    for path in _modules():
        if "cli" in path.relative_to(PKG).parts or path.name == "__main__.py":
            continue
        hit = {m for m in _imports(path) if m == "argparse" or m.startswith("adaptctl.cli")}
        if hit:
            bad[str(path.relative_to(PKG))] = sorted(hit)
    assert not bad


def test_every_command_module_is_registered():
    import adaptctl.cli as cli

    files = {p.stem for p in (PKG / "cli").glob("*.py") if not p.stem.startswith("_")}
    registered = {m.__name__.rsplit(".", 1)[1] for m in cli.COMMANDS}
    assert files == registered
    for m in cli.COMMANDS:
        assert callable(m.add_parser) and callable(m.run), m.__name__
    names = {a.dest for a in cli.build_parser()._subparsers._group_actions}  # noqa: SLF001
    assert names == {"command"}
    choices = cli.build_parser()._subparsers._group_actions[0].choices
    assert set(choices) == {"list", "params", "run", "design", "study", "sweep", "report",
                            "sampling-study", "sliding-study", "warm", "codegen",
                            "observer-study"}
    for name, parser in choices.items():  # each command's parser dispatches to its module
        assert parser.get_default("func").__module__ == f"adaptctl.cli.{name.replace('-', '_')}"\
            or (name == "list" and parser.get_default("func").__module__ == "adaptctl.cli.listing")
