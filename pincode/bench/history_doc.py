"""docs/benchmarks.md from the bench history: the hand-written page with a table of runs per bench, by CPU kind.

``pincode bench report [--history H] [--template T] [--out docs/benchmarks.md]`` reads the history
(:mod:`pincode.bench.history`) and the template (:data:`DEFAULT_TEMPLATE`, the page's prose: how each
bench measures and what the figures say) and writes the page: every line ``<!-- bench-history: KIND -->``
of the template becomes the table of KIND's runs (``inference``, ``pipeline``, ``training``,
``forecast``), one row per record in date order, grouped under a heading per CPU kind
(:func:`pincode.bench.machine.cpu_kind`: ``AVX-512``, ``AVX2``, ``AVX2 (emulated on AVX-512)``), and
each row names its CPU kind too. A regression on either CPU kind is then a row below its predecessors.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pincode.bench.history import KINDS, REPO_ROOT
from pincode.core.errors import DataError

DEFAULT_TEMPLATE = REPO_ROOT / "docs" / "benchmarks" / "template.md"
"""The page's fixed parts (edit this, not docs/benchmarks.md)."""
DEFAULT_PAGE = REPO_ROOT / "docs" / "benchmarks.md"
"""The generated page."""
MARKER = "<!-- bench-history: {kind} -->"
"""The template line a table replaces."""
KIND_ORDER = ("AVX-512", "AVX2", "AVX2 (emulated on AVX-512)")
"""CPU kinds in the order their groups appear (others after, by name)."""


def _num(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}".replace(",", " ")
    if isinstance(value, float):
        if abs(value) >= 1e3:
            return f"{value:,.0f}".replace(",", " ")
        return f"{value:.{digits}g}"
    return str(value)


def _get(doc, *keys):
    """``doc[k1][k2]...`` or None where any level is missing or not a mapping."""
    for key in keys:
        if not isinstance(doc, dict) or key not in doc:
            return None
        doc = doc[key]
    return doc


def cpu_kind_of(record: dict) -> str:
    """The record's CPU kind: ``machine.cpu_kind``, else from its flags (records of older benches)."""
    machine = record.get("machine") or {}
    if machine.get("cpu_kind"):
        return str(machine["cpu_kind"])
    flags = machine.get("cpu_flags") or []
    return "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "unknown"


def _common(record: dict) -> list[str]:
    machine = record.get("machine") or {}
    commit = record.get("commit")
    commit_text = "-" if not commit else commit[:7] + ("+" if record.get("dirty") else "")
    source = "imported" if str(record.get("source", "")).startswith("imported") else "bench"
    load = record.get("load_before")
    return [
        str(record.get("date", "-"))[:16].replace("T", " "),
        commit_text,
        source,
        cpu_kind_of(record),
        str(machine.get("cpu", "-")),
        _num(machine.get("threads")),
        "-" if not load else _num(float(load[0]), 2),
    ]


COMMON = ["date (UTC)", "commit", "source", "CPU kind", "CPU", "threads", "load before"]


def inference_row(record: dict) -> list[str]:
    """One inference run: size, library / plain torchcde seconds, the ratios, bf16, the champion."""
    r = record["result"]
    fp32 = r.get("fp32") or {}
    size = f"{_num(r.get('batch'))} x {_num(r.get('robots'))} x {_num(r.get('horizon_s'))} s"
    others = fp32.get("other_solvers") or {}
    fixed = _get(others, "fixed_rk4", "median_s")
    bound = fp32.get("x_matmul_bound")
    bound_cpu = fp32.get("x_matmul_bound_cpu")
    bf16 = r.get("bf16")
    bf16_text = "-" if not isinstance(bf16, dict) else f"{_num(bf16.get('median_s'))} ({_num(bf16.get('x_torchcde'))}x)"
    return [
        size,
        _num(fp32.get("median_s")),
        _num(fixed),
        _num(_get(fp32, "torchcde", "median_s")),
        _num(fp32.get("x_torchcde")),
        _num(fp32.get("x_torchcde_cpu")),
        f"{_num(bound)} / {_num(bound_cpu)}",
        _num(fp32.get("x_matmul_bound_mkl")),
        bf16_text,
        _num(_get(r, "champion", "fp32", "robot_seconds_per_s")),
    ]


INFERENCE = [
    "batch x robots x horizon",
    "library s",
    "library fixed_rk4 s",
    "plain torchcde s",
    "x torchcde",
    "x torchcde CPU s",
    "x matmul bound (wall / CPU)",
    "x MKL bound",
    "bf16 s (x torchcde)",
    "champion robot-s/s",
]


def pipeline_row(record: dict) -> list[str]:
    """One pipeline run: its cases as ``days x robots: seconds`` (with workers where run) and the rows."""
    cases = _get(record, "result", "cases") or []
    parts, rows = [], 0
    for case in cases:
        text = f"{case.get('days')} d x {case.get('robots')} r: {_num(case.get('total_s'))} s"
        parallel = _get(case, "parallel", "total_s")
        if parallel is not None:
            text += f" ({_num(parallel)} s with {_get(case, 'parallel', 'workers') or 2} workers)"
        parts.append(text)
        rows += int(case.get("rows") or 0)
    return ["; ".join(parts) or "-", _num(rows)]


PIPELINE = ["cases (ingest + dataset build)", "rows"]


def training_row(record: dict) -> list[str]:
    """One training run: profile, layout, batch, windows/s fp32 / bf16 / DDP, speed-ups."""
    r = record["result"]
    rates = r.get("windows_per_s") or {}
    before_after = _get(r, "before_after", "by_horizon_s") or {}
    at = str(r.get("windows_per_s_horizon_s", ""))
    return [
        f"{r.get('profile', '-')} / {r.get('layout', '-')}",
        _num(r.get("batch")),
        at or "-",
        _num(rates.get("fp32")),
        _num(rates.get("bf16")) if not isinstance(rates.get("bf16"), str) else "not run",
        _num(rates.get("ddp2")),
        _num(r.get("speedup_over_torchcde")),
        _num(_get(before_after, at, "speedup")),
    ]


TRAINING = [
    "profile / layout",
    "batch",
    "horizon s",
    "fp32 windows/s",
    "bf16 windows/s",
    "DDP 2 windows/s",
    "x plain torchcde",
    "x issue-16 trainer",
]


def forecast_row(record: dict) -> list[str]:
    """One forecast run: per model, batch-1 latency and the peak throughput."""
    r = record["result"]
    parts = []
    for name, res in (r.get("models") or {}).items():
        peak = _get(res, "by_batch", str(res.get("peak_batch")))
        if peak is None:
            peak = _get(res, "by_batch", res.get("peak_batch"))
        rate = None if not isinstance(peak, dict) else peak.get("robot_s_per_s")
        parts.append(f"{name}: {_num(res.get('latency_s'))} s, {_num(rate)} robot-s/s")
    return [f"{_num(r.get('robots'))} robots x {_num(r.get('horizon_s'))} s", "; ".join(parts) or "-"]


FORECAST = ["floor", "per model: batch-1 latency, peak robot-s/s"]

TABLES: dict[str, tuple[list[str], Callable[[dict], list[str]]]] = {
    "inference": (INFERENCE, inference_row),
    "pipeline": (PIPELINE, pipeline_row),
    "training": (TRAINING, training_row),
    "forecast": (FORECAST, forecast_row),
}
"""Per kind: the columns after :data:`COMMON` and the function that fills them from a record."""


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def kind_table(records: list[dict], kind: str) -> str:
    """The markdown of ``kind``'s runs: a heading per CPU kind, then one row per record (date order)."""
    columns, row_of = TABLES[kind]
    mine = sorted((r for r in records if r["kind"] == kind), key=lambda r: str(r.get("date", "")))
    if not mine:
        return f"_No {kind} run in the history yet._"
    groups: dict[str, list[dict]] = {}
    for record in mine:
        groups.setdefault(cpu_kind_of(record), []).append(record)
    order = [k for k in KIND_ORDER if k in groups] + sorted(k for k in groups if k not in KIND_ORDER)
    parts = []
    for cpu_kind in order:
        rows = [_common(r) + row_of(r) for r in groups[cpu_kind]]
        parts.append(
            f"**{cpu_kind}** ({len(rows)} run{'s' if len(rows) != 1 else ''})\n\n" + _markdown(COMMON + columns, rows)
        )
    return "\n\n".join(parts)


def render_page(template: str, records: list[dict], history_name: str, template_name: str) -> str:
    """The page: ``template`` with each :data:`MARKER` line replaced by its kind's table, and a note on top.

    Raises:
        DataError: the template names an unknown kind (``"<!-- bench-history: X -->"``).
    """
    out = [
        f"<!-- Generated by `pincode bench report` from {history_name} and {template_name}; edit the template "
        "and rerun, do not edit this file. -->",
    ]
    for number, line in enumerate(template.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("<!-- bench-history:") and stripped.endswith("-->"):
            kind = stripped[len("<!-- bench-history:") : -len("-->")].strip()
            if kind not in KINDS:
                raise DataError(
                    f"{template_name} line {number}: unknown bench kind {kind!r} (one of {', '.join(KINDS)})"
                )
            out.append(kind_table(records, kind))
        else:
            out.append(line)
    return "\n".join(out).rstrip("\n") + "\n"


def regenerate(history: Path, template: Path = DEFAULT_TEMPLATE, out: Path = DEFAULT_PAGE) -> int:
    """Write ``out`` from ``history`` and ``template``; returns the number of records.

    Raises:
        DataError: the history has a bad line (file and line named) or the template is missing.
    """
    from pincode.bench.history import read_history
    from pincode.core.atomic import write_text_atomic

    records = read_history(history)
    if not template.is_file():
        raise DataError(f"{template}: no page template there")
    write_text_atomic(out, render_page(template.read_text(), records, _shown(history), _shown(template)))
    return len(records)


def _shown(path: Path) -> str:
    """``path`` relative to the repository where it lies inside it (the page names no machine's folders)."""
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return path.name
