"""The README is the first thing a user reads: what it shows must stay true.

These tests read README.md itself.  Every ``v2v`` command in its shell blocks
must parse with the real command line (an option renamed or removed fails
here, not on a user's machine), every script it runs must exist, the number
of conformance cases it quotes must be the catalog's, and the decode error it
prints must be the one ``v2v decode`` gives.  The commands' behaviour is
tested where each feature is; this keeps the README from drifting away from
them.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from v2vproto.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.S | re.M)


def _commands() -> list[str]:
    """Each shell command of the README's ``sh`` blocks: comments dropped,
    pipelines, ``&&`` chains and background ``&`` split into commands."""
    out: list[str] = []
    for block in _blocks("sh"):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            cmd: list[str] = []
            for w in words + ["&&"]:
                if w in ("|", "&&", "&", ";"):
                    if cmd:
                        out.append(shlex.join(cmd))
                    cmd = []
                else:
                    cmd.append(w)
    return out


def _argv(command: str) -> list[str]:
    """A command's arguments without its output redirection."""
    words = shlex.split(command)
    argv: list[str] = []
    skip = False
    for w in words:
        if skip:
            skip = False
        elif w in (">", "2>", ">>"):
            skip = True
        elif not w.startswith(">"):
            argv.append(w)
    return argv


V2V_COMMANDS = [c for c in _commands() if c.startswith("v2v ")]


def test_the_readme_shows_v2v_commands():
    assert len(V2V_COMMANDS) >= 20, V2V_COMMANDS


@pytest.mark.parametrize("command", V2V_COMMANDS)
def test_every_v2v_command_in_the_readme_parses(command):
    parser = build_parser()
    try:
        args = parser.parse_args(_argv(command)[1:])
    except SystemExit as exc:  # argparse's way of refusing
        pytest.fail(f"README command does not parse (exit {exc.code}): {command}")
    assert hasattr(args, "func"), command


@pytest.mark.parametrize("command", [c for c in _commands() if c.startswith("python tools/") or c.startswith("python conformance/")])
def test_every_script_the_readme_runs_exists(command):
    script = _argv(command)[1]
    assert (ROOT / script).is_file(), command


def test_the_quoted_case_count_is_the_catalogs():
    from conformance.cases import catalog

    quoted = re.search(r"\((\d+) cases over", README)
    assert quoted, "the Quick start no longer quotes the case count"
    assert int(quoted.group(1)) == len(catalog())


@pytest.mark.rule("ENC-005")
def test_the_decode_error_the_readme_prints_is_the_real_one():
    (block,) = [b for b in _blocks("text") if "$ echo 0201 | v2v decode -" in b]
    shown = block.split("\n", 1)[1].strip()
    got = subprocess.run(
        [sys.executable, "-m", "v2vproto.cli", "decode", "-"], input=b"0201\n", capture_output=True, timeout=60
    )
    assert got.returncode != 0
    assert shown in (got.stdout + got.stderr).decode()


OUTPUT_FLAGS = ("-o", "--output", "--junit", "--html", "--annotate")


def _outputs(command: str) -> list[str]:
    """The files a README command writes (its ``-o``/report flags and ``>``
    redirection); directories (a trailing ``/``) may be written into again."""
    words = shlex.split(command)
    out = []
    for flag, value in zip(words, words[1:]):
        if flag in OUTPUT_FLAGS or flag == ">" or (flag == "--json" and value.endswith(".json")):
            if not value.endswith("/"):
                out.append(value)
    return out


def test_no_readme_command_refuses_a_file_an_earlier_one_wrote():
    """A user runs the README's blocks in order in one directory, and no
    ``v2v`` command overwrites a file without ``--force``: so no command may
    write a file an earlier README command already wrote (the Foxglove block
    once regenerated ``t.mcap`` and the report block ``junit.xml``)."""
    written: dict[str, str] = {}
    clashes = []
    for line in _commands():
        if "--force" in shlex.split(line):
            continue
        for path in _outputs(line):
            if path in written and line.startswith("v2v "):
                clashes.append(f"{line!r} writes {path}, already written by {written[path]!r}")
            written.setdefault(path, line)
    assert clashes == []


def test_the_rules_the_readme_says_have_no_case_are_the_uncovered_ones():
    """``v2v spec coverage --check`` exits 1 while an implementation rule has
    no case; the README names those rules, and must name exactly them."""
    from conformance.cases import coverage

    m = re.search(r"--check` exits 0 only when every implementation rule has a case(.*?)\n\n", README, flags=re.S)
    assert m, "the README no longer says what v2v spec coverage --check checks"
    named = set(re.findall(r"\b[A-Z]{2,4}-\d{3}\b", m.group(1)))
    assert named == set(coverage()["uncoveredImplementation"])


@pytest.mark.parametrize(
    "argv, words",
    [
        ([], ["fuzz", "replay", "mutation"]),
        (["conformance"], ["--differential", "replay", "mutate"]),
        (["verify"], ["canonical COER", "SEC-001", "PKI-004"]),
        (["iut"], ["tx.congestion"]),
        (["trace", "export"], ["foxglove"]),
        (["trace", "generate"], ["context-update", "--context"]),
        (["sign"], ["--as-is"]),
        (["conformance", "fuzz"], ["--differential"]),
        (["campaign"], ["congestion"]),
    ],
)
def test_the_help_names_what_the_readme_describes(argv, words):
    got = subprocess.run([sys.executable, "-m", "v2vproto.cli", *argv, "--help"], capture_output=True, text=True, timeout=60)
    assert got.returncode == 0, got.stderr
    for word in words:
        assert word in got.stdout, (argv, word)


@pytest.mark.parametrize("script", sorted({_argv(c)[1] for c in _commands() if c.startswith("python tools/")}))
def test_every_script_the_readme_runs_answers_help_without_working(script, tmp_path):
    """``--help`` prints a usage and does nothing else: regen_app_vectors.py
    once ignored it and rewrote conformance/vectors/app."""
    got = subprocess.run([sys.executable, str(ROOT / script), "--help"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert got.returncode == 0 and got.stdout.startswith("usage:"), (script, got.stdout[:200], got.stderr[-500:])
