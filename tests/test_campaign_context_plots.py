"""`v2v campaign report -o DIR` on the context-update task's table draws
the context figures (one line per context class) [CTX-012], [CMP-005]; a
table with none of the plotted metrics says so instead of writing nothing
silently."""

from __future__ import annotations

import json

import pytest

from v2vproto.cli import main

pytestmark = pytest.mark.rule("CTX-012", "CMP-005")

CONTEXT = """
[campaign]
name = "tiny-context"
task = "context"
duration = 20.0
aircraft = 12
[grid]
scenario = ["context-C0", "context-C2"]
density = [50, 150]
impairment = ["N1"]
fault = ["none"]
auth = [true]
seeds = 2
"""


def test_context_table_gets_its_figures_written_whole(tmp_path, capsys):
    spec = tmp_path / "c.toml"
    spec.write_text(CONTEXT)
    table = tmp_path / "c.csv"
    assert main(["campaign", "run", str(spec), "-o", str(table), "--workers", "1"]) == 0
    figs = tmp_path / "figs"
    capsys.readouterr()
    assert main(["campaign", "report", str(table), "--json", "-o", str(figs)]) == 0
    report = json.loads(capsys.readouterr().out)
    names = sorted(p.name for p in figs.iterdir())
    assert names == sorted(
        ["context_awareness_strategic_vs_density.png", "context_awareness_vs_density.png", "context_gain_vs_density.png"]
    )
    assert sorted(p.rsplit("/", 1)[-1] for p in report["plots"]) == names
    assert all((figs / n).read_bytes().startswith(b"\x89PNG") for n in names)  # no temporary file left beside


def test_a_table_without_plotted_metrics_says_no_figure_was_written(tmp_path, capsys):
    table = tmp_path / "t.csv"
    spec = tmp_path / "c.toml"
    spec.write_text(CONTEXT.replace("seeds = 2", "seeds = 1"))
    assert main(["campaign", "run", str(spec), "-o", str(table), "--workers", "1"]) == 0
    # keep only columns no figure draws: the factors and the relay count
    lines = table.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h not in {"v2v_gain_s", "awareness_combined_s", "awareness_strategic_s"}]
    (tmp_path / "u.csv").write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in lines) + "\n")
    capsys.readouterr()
    code = main(["campaign", "report", str(tmp_path / "u.csv"), "-o", str(tmp_path / "figs")])
    err = capsys.readouterr().err
    assert code == 0 and "no figure written" in err and "Traceback" not in err
