"""The results table as its own checkpoint [CMP-003], [CMP-004]: rows are
durable as written, a half-written last line is dropped, a changed spec is
refused unless kept (--force) or discarded (--new)."""

from __future__ import annotations

import pytest

from v2vproto.campaign.results import ResultsError, ResultsFile, format_value, read_results, row_columns

COLUMNS = row_columns(["prr", "latency_p95_ms"])


def a_row(key, spec="aaaa", status="ok", prr=0.5, seed=0):
    return {
        "cell": key, "spec": spec, "status": status, "task": "replay", "scenario": "crossing",
        "density": 50.0, "impairment": "N0", "fault": "none", "auth": True, "seed": seed,
        "duration": 5.0, "aircraft": 40, "link": "calibrated", "prr": prr, "latency_p95_ms": None, "elapsed_s": 0.1,
        "error": "" if status == "ok" else "boom\nsecond line",
    }


def write(path, rows, spec="aaaa"):
    table, _ = ResultsFile.open(path, COLUMNS, spec)
    with table:
        for r in rows:
            table.append(r)


@pytest.mark.rule("CMP-003")
def test_rows_are_readable_while_the_table_is_still_open(tmp_path):
    path = tmp_path / "r.csv"
    table, resume = ResultsFile.open(path, COLUMNS, "aaaa")
    assert resume.rows == [] and not resume.dropped_partial
    table.append(a_row("k1", prr=0.25))
    # not closed yet: the row is already on disk
    header, rows = read_results(path)
    assert header == COLUMNS
    assert rows[0]["prr"] == 0.25 and rows[0]["auth"] is True and rows[0]["latency_p95_ms"] is None
    table.close()


@pytest.mark.rule("CMP-003")
def test_reopening_lists_the_done_cells(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1"), a_row("k2", status="error")])
    table, resume = ResultsFile.open(path, COLUMNS, "aaaa")
    table.close()
    assert resume.done() == {"k1", "k2"}
    assert resume.done(retry_errors=True) == {"k1"}


@pytest.mark.rule("CMP-003")
def test_a_half_written_last_line_is_dropped_and_cut_from_the_file(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1"), a_row("k2")])
    whole = path.read_bytes()
    path.write_bytes(whole + b"k3,aaaa,ok,replay,cross")  # the writer died mid-row
    assert [r["cell"] for r in read_results(path)[1]] == ["k1", "k2"]
    table, resume = ResultsFile.open(path, COLUMNS, "aaaa")
    assert resume.dropped_partial and resume.done() == {"k1", "k2"}
    table.append(a_row("k3"))
    table.close()
    assert path.read_bytes().startswith(whole)
    assert [r["cell"] for r in read_results(path)[1]] == ["k1", "k2", "k3"]


@pytest.mark.rule("CMP-004")
def test_a_table_of_another_spec_is_refused_with_what_to_do(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1")])
    with pytest.raises(ResultsError, match=r"different campaign spec.*--force.*--new"):
        ResultsFile.open(path, COLUMNS, "bbbb")
    # nothing was changed by the refusal
    assert [r["cell"] for r in read_results(path)[1]] == ["k1"]


@pytest.mark.rule("CMP-004")
def test_force_keeps_the_rows_and_new_discards_them(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1")])
    table, resume = ResultsFile.open(path, COLUMNS, "bbbb", force=True)
    table.append(a_row("k2", spec="bbbb"))
    table.close()
    assert resume.done() == {"k1"} and resume.other_specs == {"aaaa"}
    # the last row is now of spec bbbb: reopening under bbbb needs no --force
    table, resume = ResultsFile.open(path, COLUMNS, "bbbb")
    table.close()
    assert resume.done() == {"k1", "k2"}
    table, resume = ResultsFile.open(path, COLUMNS, "cccc", new=True)
    table.close()
    assert resume.rows == [] and read_results(path)[1] == []


def test_a_table_with_other_columns_is_refused(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1")])
    with pytest.raises(ResultsError, match="missing passed.*--new"):
        ResultsFile.open(path, row_columns(["prr", "latency_p95_ms", "passed"]), "aaaa")


def test_a_damaged_row_in_the_middle_is_refused(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1"), a_row("k2")])
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = "k1,aaaa,ok\n"
    path.write_text("".join(lines))
    with pytest.raises(ResultsError, match="line 2 has 3 fields"):
        ResultsFile.open(path, COLUMNS, "aaaa")


def test_two_campaigns_cannot_write_one_table(tmp_path):
    path = tmp_path / "r.csv"
    first, _ = ResultsFile.open(path, COLUMNS, "aaaa")
    try:
        with pytest.raises(ResultsError, match="in use"):
            ResultsFile.open(path, COLUMNS, "aaaa")
    finally:
        first.close()


def test_values_are_written_on_one_line_and_read_back_typed(tmp_path):
    assert format_value(True) == "true" and format_value(None) == "" and format_value(0.1) == "0.1"
    assert format_value("a\nb") == "a b"
    path = tmp_path / "r.csv"
    write(path, [a_row("k1", status="error", seed=7)])
    (r,) = read_results(path)[1]
    assert r["error"] == "boom second line" and r["seed"] == 7 and r["density"] == 50.0


def test_a_rerun_cell_counts_once_in_the_report(tmp_path):
    path = tmp_path / "r.csv"
    write(path, [a_row("k1", status="error"), a_row("k2"), a_row("k1", prr=0.75)])
    rows = read_results(path)[1]
    assert [(r["cell"], r["status"]) for r in rows] == [("k2", "ok"), ("k1", "ok")]
    assert len(read_results(path, dedupe=False)[1]) == 3


def test_reading_something_else_is_a_clear_error(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ResultsError, match="not a campaign results table"):
        read_results(path)
    with pytest.raises(ResultsError, match="no such file"):
        read_results(tmp_path / "missing.csv")
