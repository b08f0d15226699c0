"""CLI errors and summary; the layout scales with the fleet and is strongly connected."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from pincode.cli import main
from pincode.sim import SimConfig, build_layout
from pincode.sim.layout import EMPTY


def run_cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", *args])
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--robots", "0"], "robots (--robots) must be an integer >= 1, got 0"),
        (["--days", "-2"], "days (--days) must be an integer >= 1, got -2"),
        (["--profile", "nope"], "--profile: unknown profile 'nope'"),
        (["--start", "2026-02-30"], "start (--start) must be a date"),
    ],
)
def test_impossible_options_fail_with_one_line_naming_the_option(tmp_path, capsys, args, message):
    code, _, err = run_cli(["--out", str(tmp_path / "o"), *args], capsys)
    assert code == 2
    assert message in err and err.count("\n") == 1 and err.startswith("error: ")


def test_out_path_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    code, _, err = run_cli(["--out", str(target), "--robots", "1", "--days", "1"], capsys)
    assert code == 2 and "--out:" in err and "is a file" in err


def test_cli_writes_files_and_a_summary(tmp_path, capsys):
    main(
        [
            "simulate",
            "--out",
            str(tmp_path),
            "--robots",
            "2",
            "--days",
            "1",
            "--workers",
            "1",
            "--json",
            str(tmp_path / "s.json"),
        ]
    )
    out = capsys.readouterr()
    assert "rows/s" in out.out and "simulate: 1/1 days" in out.err
    assert (tmp_path / "poses" / "poses_2026-01-05.parquet").is_file()
    assert (tmp_path / "plans" / "plans_2026-01-05.parquet").is_file()


@pytest.mark.parametrize("robots", [1, 20, 100])
def test_layout_scales_and_is_strongly_connected(robots):
    layout = build_layout(SimConfig(robots=robots))
    assert len(layout.homes) == robots and len(set(layout.homes)) == robots
    assert len(layout.pods) >= 8 * robots and len(layout.stations) >= max(1, robots // 9)
    assert len(layout.chargers) >= robots / 5
    a, b = zip(*[(e[0], e[1]) for e in layout.edges])
    graph = csr_matrix((np.ones(len(a)), (a, b)), shape=(layout.n_cells, layout.n_cells))
    _, labels = connected_components(graph, directed=True, connection="strong")
    used = np.flatnonzero(layout.kind != EMPTY)
    assert len(set(labels[used])) == 1
