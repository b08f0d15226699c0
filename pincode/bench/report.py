"""Plain-text tables of the benchmark JSON, as ``pincode bench`` prints them."""

from __future__ import annotations

from typing import Any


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


def format_inference(inf: dict) -> str:
    """The inference section: library beside plain torchcde per precision, the champion, the targets."""
    header = [
        "precision",
        "forecast",
        "median s",
        "min s",
        "robot-s/s",
        "GFLOP/s",
        "peak GFLOP/s",
        "of peak",
        "x matmul bound",
        "x torchcde",
    ]
    rows: list[list] = []
    for precision in ("fp32", "bf16"):
        entry: Any = inf.get(precision)  # the reason string or the timings: the bench JSON is untyped
        if isinstance(entry, str):  # not timed: the reason
            rows.append([precision, "not run: no native bf16"] + ["-"] * (len(header) - 2))  # the reason below
            continue
        ref = entry["torchcde"]
        peak, bound = entry["matmul_peak_flops_per_s"], entry["matmul_bound_s"]
        for label, lib in [(f"library ({entry.get('solver', 'torchcde')})", entry)] + [
            (f"library ({name})", other) for name, other in entry.get("other_solvers", {}).items()
        ]:
            rows.append(
                [
                    precision,
                    label,
                    lib["median_s"],
                    lib["min_s"],
                    lib["robot_seconds_per_s"],
                    lib["flops_per_s"] / 1e9,
                    peak / 1e9,
                    lib["flops_per_s"] / peak,
                    lib["median_s"] / bound,
                    lib["x_torchcde"],
                ]
            )
        rows.append(
            [
                precision,
                "plain torchcde",
                ref["median_s"],
                ref["min_s"],
                ref["robot_seconds_per_s"],
                inf["flops_per_forward"] / ref["median_s"] / 1e9,
                peak / 1e9,
                inf["flops_per_forward"] / ref["median_s"] / peak,
                ref["median_s"] / bound,
                1.0,
            ]
        )
    champ = inf["champion"]
    cf = champ["fp32"]
    rows.append(
        [
            "fp32",
            "champion per_robot",
            cf["median_s"],
            cf["min_s"],
            cf["robot_seconds_per_s"],
            cf["flops_per_s"] / 1e9,
            None,
            cf.get("peak_fraction"),
            None,
            None,
        ]
    )
    lines = [
        f"\ninference: batch {inf['batch']} x {inf['robots']} robots x {inf['horizon_s']} s; "
        f"{inf.get('model', 'joint')}, "
        f"{inf['parameters']['vector_field']:,} vector-field parameters, "
        f"{inf['flops_per_forward'] / 1e12:.3g} TFLOP a forward",
        table(header, rows),
    ]
    fp32 = inf["fp32"]
    for label, lib in [(fp32.get("solver", "torchcde"), fp32)] + list(fp32.get("other_solvers", {}).items()):
        lines.append(
            f"fp32 library ({label}) vs plain torchcde: CDE solve alone {lib['solve_median_s']:.3g} s vs "
            f"{fp32['torchcde']['solve_median_s']:.3g} s (x {lib['x_torchcde_solve']:.3g}); best runs "
            f"x {lib['x_torchcde_min']:.3g}; CPU seconds x {lib.get('x_torchcde_cpu', float('nan')):.3g}; "
            f"largest pose difference "
            f"{lib['max_difference_vs_torchcde']['position_m']:.2g} m"
        )
    engines = fp32.get("matmul_peak_by_engine")
    if engines:
        lines.append(
            "fp32 matmul peak by engine: "
            + ", ".join(f"{name} {rate / 1e9:.4g} GFLOP/s" for name, rate in engines.items())
            + f" (the bound takes the best; x MKL bound {fp32.get('x_matmul_bound_mkl', float('nan')):.3g})"
        )
    lines.append(f"champion ({champ['model']}; {champ['source']}): {cf['robot_seconds_per_s']:,.0f} robot-s/s")
    bf16: Any = inf.get("bf16")
    if isinstance(bf16, str):
        lines.append(
            f"bf16: {bf16}: bf16 would be emulated (slower than fp32), so nothing bf16 was run or timed, "
            "and there is no bf16 ADE change"
        )
    elif bf16.get("ade_change") is None:
        lines.append(f"bf16 ADE change: not measured, {bf16.get('ade_model')}")
    else:
        lines.append(
            f"bf16 ADE change vs fp32: {bf16['ade_change']:.2e} relative "
            f"({bf16['ade_fp32_m']:.4g} -> {bf16['ade_bf16_m']:.4g} m; {bf16['ade_model']})"
        )
    t = inf.get("targets")
    if t:
        lines.append(
            f"targets: fp32 <= {t['x_torchcde_max']:g}x plain torchcde: {t['x_torchcde']:.3g}x "
            f"({'met' if t['x_torchcde_met'] else 'missed'}); within {t['x_matmul_bound_max']:g}x of the "
            f"matmul-bound limit ({fp32['matmul_bound_s']:.3g} s): {t['x_matmul_bound']:.3g}x "
            f"({'met' if t['x_matmul_bound_met'] else 'missed'}); in CPU seconds "
            f"{t.get('x_torchcde_cpu', float('nan')):.3g}x torchcde, "
            f"{t.get('x_matmul_bound_cpu', float('nan')):.3g}x the bound"
        )
    lat = inf.get("latency_batch1")
    if lat:
        lines.append(
            "batch-1 latency\n"
            + table(
                ["robots", "joint by groups s", "per_robot s"],
                [[r, lat[r]["joint_grouped_s"], lat[r]["per_robot_s"]] for r in lat],
            )
        )
    return "\n".join(lines)


def format_tables(out: dict) -> str:
    """Every section present in ``out`` as a titled table."""
    m = out["machine"]
    line = f"machine: {m['cpu']} | {m['cores']} cores | torch {m['torch']} | {m['threads']} threads"
    if m.get("cpu_flags") is not None:
        line += f" | flags {' '.join(m['cpu_flags']) or '-'}"
    if m.get("bf16"):
        line += f" | bf16 {m['bf16']['reason']}"
    if m.get("cpu_kind"):
        line += f" | kernels {m['cpu_kind']}"
    if m.get("isa_emulation"):
        line += " (" + " ".join(f"{k}={v}" for k, v in m["isa_emulation"].items()) + ")"
    parts = [line]
    if "inference" in out:
        parts.append(format_inference(out["inference"]))
    if "pipeline" in out:
        pipe = out["pipeline"]
        rows = [
            [
                c["days"],
                c["robots"],
                c["rows"],
                c["total_s"],
                c["rows_per_s"],
                c["raw_scan_rows_per_s"],
                c["peak_rss_mb"],
            ]
            for c in pipe["cases"]
        ]
        parts.append(
            "\npipeline (ingest + dataset build)\n"
            + table(["days", "robots", "rows", "seconds", "rows/s", "raw scan rows/s", "peak MB"], rows)
            + f"\ngrowth exponent (seconds vs rows): {_fmt(pipe['growth_exponent'])}"
        )
    if "training" in out:
        tr = out["training"]
        rows = [[h, v["fp32"], v["bf16"]] for h, v in tr["by_horizon_s"].items()]
        at = tr["windows_per_s_horizon_s"]
        parts.append(
            f"\ntraining windows/s (profile {tr['profile']}, layout {tr.get('layout', '?')}, "
            f"solver {tr.get('solver', '?')}, batch {tr['batch']})\n"
            + table(["horizon s", "fp32", "bf16"], rows)
            + f"\nDDP 2 processes at {at} s: {_fmt(tr['windows_per_s']['ddp2'])} windows/s"
        )
        if "torchcde_windows_per_s" in tr:
            parts.append(
                f"plain torchcde.cdeint at {at} s (fp32, the same model): {_fmt(tr['torchcde_windows_per_s'])} "
                f"windows/s; {tr.get('solver', '?')} {_fmt(tr['speedup_over_torchcde'])}x that"
            )
        if "before_after" in tr:
            ba = tr["before_after"]
            b, a = ba["before"], ba["after"]
            rows = [[h, v["before"], v["after"], v["speedup"]] for h, v in ba["by_horizon_s"].items()]
            parts.append(
                f"before (issue 16: batch {b['batch']}, {b['solver']}, history per step) against after (batch "
                f"{a['batch']}, {a['solver']}, history pooled), fp32, {ba['threads']} threads, windows/s\n"
                + table(["horizon s", "before", "after", "speedup"], rows)
            )
    return "\n".join(parts)
