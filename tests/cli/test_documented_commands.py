"""Every `adaptctl ...` command line in the README and docs/*.md runs and exits 0.

The commands are collected from the documents' shell code blocks (continuation lines
joined, comments dropped) and run in-process with a shortened horizon (`--set T=2`, at most
4 draws a sweep), their `results/...` folders under a temporary directory. A synopsis line
(placeholders such as SCENARIO or DIR, optional parts in brackets) is checked through its
command's `--help`. A command that a document shows must work as shown: the relay command
of docs/sliding.md once exited 1 after 66 s with "the step size collapsed".
"""

import re
import shlex
from pathlib import Path

import pytest

from adaptctl.cli import main

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
SYNOPSIS = re.compile(r"\[|\]|\.\.\.|\b(SCENARIO|DIR|FILE|METRIC|NAME|ADDR|N|K)\b|\|")
HORIZON = {"run", "study", "sampling-study", "sweep"}


def _shell_blocks(text: str) -> list[list[str]]:
    """The lines of each fenced block whose language is a shell's (or none), read fence by
    fence: a regular expression over the whole text paired the closing fence of a
    ```python block with the next opening one, and skipped the commands in between."""
    blocks, current, shell = [], None, False
    for line in text.splitlines():
        fence = re.match(r"\s*```\s*(\S*)", line)
        if fence and current is None:
            current, shell = [], fence.group(1) in ("", "sh", "bash", "console", "shell")
        elif fence:
            if shell:
                blocks.append(current)
            current = None
        elif current is not None:
            current.append(line)
    return blocks


def _commands():
    out = []
    for doc in DOCS:
        for block in _shell_blocks(doc.read_text()):
            lines, cont = [], ""
            for raw in block:
                line = cont + raw.strip()
                if line.endswith("\\"):
                    cont = line[:-1] + " "
                    continue
                cont = ""
                lines.append(line)
            for line in lines:
                line = line.split(" #", 1)[0].strip()
                if line.startswith("adaptctl "):
                    out.append((doc.name, line))
    return out


COMMANDS = _commands()


def _shorten(args: list[str], tmp: Path) -> list[str]:
    # the commands run in tmp (their default and relative --out folders land there); the
    # repository's files they name (examples/...) are given by their absolute paths
    args = [str(tmp / a) if a.startswith("results/")
            else str(ROOT / a) if "/" in a and (ROOT / a).exists() else a for a in args]
    if args[0] in HORIZON:
        out, skip = [], False
        for i, a in enumerate(args):
            if skip:
                skip = False
                continue
            if (a == "--set" and i + 1 < len(args) and args[i + 1].startswith("T=")
                    or a == "--t-skip"):  # the error window, set for the full horizon
                skip = True
                continue
            if a == "-n" and i + 1 < len(args):
                out += ["-n", str(min(int(args[i + 1]), 4))]
                skip = True
                continue
            out.append(a)
        args = out + ["--set", "T=2"]
        if args[0] == "sampling-study" and "--last" not in args:
            args += ["--last", "1"]  # its error window, inside the shortened horizon
    return args


def test_the_documents_show_commands():
    assert len(COMMANDS) > 30
    assert {a.split()[1] for _, a in COMMANDS} >= {"list", "params", "run", "design", "study",
                                                   "sweep", "report", "sampling-study",
                                                   "sliding-study", "warm"}


@pytest.mark.parametrize("doc,line", COMMANDS, ids=[f"{d}: {c[:60]}" for d, c in COMMANDS])
def test_every_documented_command_runs(doc, line, tmp_path_factory, monkeypatch, capsys):
    args = shlex.split(line)[1:]
    monkeypatch.syspath_prepend(str(ROOT))  # --component MODULE:NAME from the repository
    if SYNOPSIS.search(line):  # a synopsis: its command's help
        with pytest.raises(SystemExit) as info:
            main([args[0], "--help"])
        assert info.value.code == 0
        return
    tmp = tmp_path_factory.getbasetemp() / "documented" / doc  # shared by one document
    tmp.mkdir(parents=True, exist_ok=True)
    monkeypatch.chdir(tmp)
    if args[0] == "report":  # needs what the document's earlier command wrote
        target = Path(_shorten(args, tmp)[1])
        if not target.exists():
            pytest.skip(f"{target.name} is written by a command of {doc} that ran in "
                        "another worker")
    rc = main(_shorten(args, tmp) + (["--quiet"] if args[0] in HORIZON | {"design"}
                                     and "--quiet" not in args else []))
    err = capsys.readouterr().err
    assert rc == 0, f"{line}\n{err[-2000:]}"
    assert "Traceback" not in err
