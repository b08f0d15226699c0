"""Plain-text tables of the benchmark JSON, as ``pincode bench`` prints them."""

from __future__ import annotations


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def table(header: list[str], rows: list[list]) -> str:
    """A fixed-width table with a header rule."""
    cells = [header] + [[_fmt(v) for v in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_tables(out: dict) -> str:
    """Every section present in ``out`` as a titled table."""
    m = out["machine"]
    parts = [f"machine: {m['cpu']} | {m['cores']} cores | torch {m['torch']} | {m['threads']} threads"]
    if "inference" in out:
        inf = out["inference"]
        rows = [[p, inf[p]["median_s"], inf[p]["robot_seconds_per_s"], inf[p]["flops_per_s"] / 1e9,
                 inf[p]["matmul_peak_flops_per_s"] / 1e9, inf[p]["peak_fraction"]] for p in ("fp32", "bf16")]
        parts.append(f"\ninference: batch {inf['batch']} x {inf['robots']} robots x {inf['horizon_s']} s, "
                     f"{inf['parameters']['vector_field']:,} vector-field parameters"
                     f"\n" + table(["precision", "median s", "robot-s/s", "GFLOP/s", "peak GFLOP/s", "of peak"], rows)
                     + f"\nbf16 ADE change vs fp32: {inf['bf16']['ade_change']:.2e} (relative)")
        lat = inf["latency_batch1"]
        parts.append("batch-1 latency\n" + table(["robots", "joint by groups s", "per_robot s"],
                                                 [[r, lat[r]["joint_grouped_s"], lat[r]["per_robot_s"]] for r in lat]))
    if "pipeline" in out:
        pipe = out["pipeline"]
        rows = [[c["days"], c["robots"], c["rows"], c["total_s"], c["rows_per_s"], c["raw_scan_rows_per_s"],
                 c["peak_rss_mb"]] for c in pipe["cases"]]
        parts.append("\npipeline (ingest + dataset build)\n" + table(
            ["days", "robots", "rows", "seconds", "rows/s", "raw scan rows/s", "peak MB"], rows)
            + f"\ngrowth exponent (seconds vs rows): {_fmt(pipe['growth_exponent'])}")
    if "training" in out:
        tr = out["training"]
        rows = [[h, v["fp32"], v["bf16"]] for h, v in tr["by_horizon_s"].items()]
        parts.append(f"\ntraining windows/s (profile {tr['profile']}, layout {tr.get('layout', '?')}, batch {tr['batch']})\n"
                     + table(["horizon s", "fp32", "bf16"], rows)
                     + f"\nDDP 2 processes at {tr['windows_per_s_horizon_s']} s: {_fmt(tr['windows_per_s']['ddp2'])} windows/s")
    return "\n".join(parts)
