"""The JSON history of bench runs and docs/benchmarks.md generated from it (``pincode.bench.history``, ``report``).

Real files, real commands: a record appended keeps the lines before it, a page has a row per run and a
CPU-kind column grouped by kind, a bad line is named by file and line, ``--isa avx2`` records its emulation.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pincode.bench import history as hist
from pincode.bench import machine
from pincode.core.errors import DataError

AVX512 = {"cpu": "AMD EPYC", "threads": 2, "cpu_flags": ["avx2", "avx512f"], "cpu_kind": "AVX-512"}
AVX2 = {"cpu": "Old EPYC", "threads": 1, "cpu_flags": ["avx2", "fma"], "cpu_kind": "AVX2"}


def _inference(seconds: float, reference: float) -> dict:
    return {
        "batch": 64,
        "robots": 10,
        "horizon_s": 5,
        "fp32": {
            "median_s": seconds,
            "x_torchcde": seconds / reference,
            "x_matmul_bound": 1.1,
            "x_matmul_bound_cpu": 1.05,
            "torchcde": {"median_s": reference},
        },
    }


def test_append_keeps_every_line_and_fills_the_run(tmp_path):
    """Pass: two appends give two lines, the first kept byte for byte; a record carries the git commit of
    this checkout, the date, the command, the machine and the load; read back equal to what was written."""
    path = tmp_path / "sub" / "history.jsonl"
    first = hist.make_record("inference", _inference(2.0, 2.5), AVX512, {"repeats": 2}, load_before=[1.0, 2.0, 3.0])
    hist.append_record(path, first)
    line_one = path.read_text()
    second = hist.make_record("pipeline", {"cases": []}, AVX2, {}, command="pincode bench pipeline")
    hist.append_record(path, second)
    text = path.read_text()
    assert text.startswith(line_one) and text.count("\n") == 2
    records = hist.read_history(path)
    assert [r["kind"] for r in records] == ["inference", "pipeline"]
    assert records[0] == json.loads(json.dumps(first))
    head = subprocess.run(["git", "-C", str(hist.REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    assert records[0]["commit"] == head.stdout.strip() and isinstance(records[0]["dirty"], bool)
    assert records[0]["date"][:4].isdigit() and records[0]["load_before"] == [1.0, 2.0, 3.0]
    assert records[1]["command"] == "pincode bench pipeline" and records[1]["machine"]["cpu"] == "Old EPYC"
    assert sorted(p.name for p in path.parent.iterdir()) == ["history.jsonl"]  # nothing left beside it
    with pytest.raises(DataError, match="needs result"):
        hist.append_record(path, {k: v for k, v in first.items() if k != "result"})
    assert path.read_text() == text


def test_report_has_a_row_per_run_grouped_by_cpu_kind(tmp_path):
    """Pass: three inference runs on two CPU kinds and one training run: ``pincode bench report`` writes
    the template's prose around one table row per run, under a heading per CPU kind, each row naming its
    kind and its figures; the kinds without runs say so."""
    path = tmp_path / "h.jsonl"
    for date, machine_doc, seconds in (
        ("2026-01-02", AVX2, 9.0),
        ("2026-01-01", AVX2, 8.0),
        ("2026-01-03", AVX512, 3.0),
    ):
        record = hist.make_record("inference", _inference(seconds, 4.0), machine_doc, {}, command="c", date=date)
        hist.append_record(path, record)
    training = {"profile": "demo", "layout": "per_robot", "batch": 128, "windows_per_s_horizon_s": 60}
    hist.append_record(path, hist.make_record("training", training, AVX512, {}, command="c", date="2026-01-04"))
    template = tmp_path / "t.md"
    template.write_text(
        "# B\n\nHand-written method.\n\n<!-- bench-history: inference -->\n\nFindings.\n\n"
        "<!-- bench-history: training -->\n<!-- bench-history: forecast -->\n"
    )
    page = tmp_path / "page.md"
    done = subprocess.run(
        [sys.executable, "-m", "pincode", "bench", "report", "--history", str(path), "--template", str(template),
         "--out", str(page)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    text = page.read_text()
    assert "Hand-written method." in text and "Findings." in text and "bench-history" not in text.split("-->", 1)[1]
    rows = [line for line in text.splitlines() if line.startswith("| 2026-")]
    assert len(rows) == 4
    inference_rows = rows[:3]
    assert [r.split(" | ")[3] for r in inference_rows] == ["AVX-512", "AVX2", "AVX2"]  # the CPU-kind column
    assert inference_rows[1].startswith("| 2026-01-01") and inference_rows[2].startswith("| 2026-01-02")
    assert " | 2 | " in inference_rows[1] and " | 2.25 | " in inference_rows[2]  # x torchcde of each run
    assert text.index("**AVX-512** (1 run)") < text.index("**AVX2** (2 runs)") < text.index("Findings.")
    assert "| demo / per_robot | 128 | 60 |" in rows[3]
    assert "_No forecast run in the history yet._" in text


def test_a_malformed_history_line_is_named(tmp_path):
    """Pass: a line that is not JSON, one that is not an object, and one without a key each raise naming
    the file and the line; the command exits 1 with that message."""
    path = tmp_path / "h.jsonl"
    good = json.dumps(hist.make_record("inference", _inference(1.0, 1.0), AVX512, {}, command="c"))
    for bad, message in (("{not json", "line 3: not JSON"), ("[1, 2]", "line 3: a record is a JSON object"),
                         ('{"kind": "inference"}', "line 3: a record needs schema")):  # fmt: skip
        path.write_text(good + "\n\n" + bad + "\n")
        with pytest.raises(DataError, match=f"^{path} {message}"):
            hist.read_history(path)
    done = subprocess.run(
        [sys.executable, "-m", "pincode", "bench", "report", "--history", str(path), "--out", str(tmp_path / "p.md")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 1 and f"{path} line 3: a record needs schema" in done.stderr
    assert not (tmp_path / "p.md").exists()


def test_cpu_kind_names_the_kernels_that_ran():
    """Pass: the capability decides; AVX2 kernels on an AVX-512 CPU are the emulation."""
    assert machine.cpu_kind(frozenset({"avx2", "avx512f"}), "AVX512") == "AVX-512"
    assert machine.cpu_kind(frozenset({"avx2", "avx512f"}), "AVX2") == "AVX2 (emulated on AVX-512)"
    assert machine.cpu_kind(frozenset({"avx2", "fma"}), "AVX2") == "AVX2"


def test_isa_avx2_runs_the_bench_again_with_avx2_kernels_and_records_it(tmp_path):
    """Pass: ``--isa avx2 --quick --history H`` runs in a child with the three variables: its JSON and its
    record say AVX2 kernels (ATen's capability, the emulation, no bf16); a quick run without --history
    records nothing."""
    path, out = tmp_path / "h.jsonl", tmp_path / "inf.json"
    command = [sys.executable, "-m", "pincode", "bench", "inference", "--quick", "--repeats", "1"]
    done = subprocess.run(
        [*command, "--isa", "avx2", "--history", str(path), "--json", str(out)], capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 MKL_ENABLE_INSTRUCTIONS=AVX2" in done.stderr
    data = json.loads(out.read_text())
    assert data["machine"]["cpu_capability"] == data["inference"]["cpu_capability"] == "AVX2"
    assert data["machine"]["isa_emulation"] == machine.AVX2_EMULATION
    assert data["inference"]["bf16_support"]["native"] is False
    (record,) = hist.read_history(path)
    assert record["kind"] == "inference" and record["options"]["isa"] == "avx2"
    assert record["machine"]["cpu_kind"] in ("AVX2", "AVX2 (emulated on AVX-512)")
    assert record["result"]["fp32"]["median_s"] == data["inference"]["fp32"]["median_s"]
    quiet = subprocess.run([*command, "--json", str(tmp_path / "q.json")], capture_output=True, text=True, timeout=600)
    assert quiet.returncode == 0, quiet.stderr
    assert len(hist.read_history(path)) == 1 and not (tmp_path / "bench-history.jsonl").exists()
