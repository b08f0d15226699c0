"""``pincode.train.launch``: launcher names, the stage's command line, and real child processes."""

from __future__ import annotations

import sys

import pytest

from pincode.core.errors import ConfigError, DataError
from pincode.train.launch import (
    CHILD_TAIL_LINES,
    check_launcher,
    is_launched,
    launch_stage,
    run_forwarding,
    stage_command,
)


def test_a_childs_lines_are_forwarded_as_they_come_and_kept_for_the_error():
    script = "import sys; print('one', flush=True); print('two', file=sys.stderr, flush=True); print(); sys.exit(3)"
    seen: list[str] = []
    returncode, lines = run_forwarding([sys.executable, "-c", script], seen.append)
    assert returncode == 3
    assert lines == ["one", "two"]  # both streams, in order, blank lines dropped
    assert seen == ["one", "two"]


def test_each_line_reaches_the_callback_before_the_child_ends():
    """The child waits for a file the callback writes on its first line: it ends only if that line
    was handed over while it ran (not after it exited)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        flag = Path(tmp) / "seen"
        script = (
            "import sys, time, pathlib; print('ready', flush=True); f = pathlib.Path(sys.argv[1]);\n"
            "for _ in range(400):\n    time.sleep(0.05)\n    if f.exists(): print('done', flush=True); sys.exit(0)\n"
            "sys.exit(5)"
        )
        seen: list[str] = []

        def on_line(line: str) -> None:
            seen.append(line)
            flag.touch()

        returncode, _ = run_forwarding([sys.executable, "-c", script, str(flag)], on_line)
    assert (returncode, seen) == (0, ["ready", "done"])


def test_only_the_last_lines_are_kept():
    script = f"for i in range({CHILD_TAIL_LINES + 50}): print(i)"
    seen: list[str] = []
    returncode, lines = run_forwarding([sys.executable, "-c", script], seen.append)
    assert returncode == 0 and len(seen) == CHILD_TAIL_LINES + 50
    assert lines == [str(i) for i in range(50, CHILD_TAIL_LINES + 50)]


def test_the_stage_command_is_built_from_names_only(tmp_path):
    cmd = stage_command("subprocess", "cde", "ds", "out", "demo", tmp_path / "r.json", run_id="abc")
    assert cmd == [
        sys.executable,
        *("-m", "pincode", "train", "cde", "--dataset", "ds", "--out", "out", "--profile", "demo", "--resume"),
        *("--json", str(tmp_path / "r.json"), "--tracking-run", "abc"),
    ]
    assert stage_command("torchrun-3", "ae", "ds", "out", "demo", "r.json")[1:6] == [
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "3",
    ]
    assert (check_launcher(""), is_launched(""), is_launched("subprocess")) == ("local", False, True)
    with pytest.raises(ValueError, match="not 'local'"):
        stage_command("local", "ae", "ds", "out", "demo", "r.json")
    with pytest.raises(ConfigError, match="^train_launcher 'torchrun-2;id'"):
        stage_command("torchrun-2;id", "ae", "ds", "out", "demo", "r.json")


def test_a_stage_the_child_refuses_is_a_data_error_with_its_last_lines(tmp_path):
    """A real ``python -m pincode train ae`` on a dataset folder that does not exist: the CLI's usage
    error (exit status 2) becomes a DataError carrying what the child said."""
    seen: list[str] = []
    missing = str(tmp_path / "no-dataset")
    with pytest.raises(DataError, match=r"(?s)train ae under 'subprocess' failed with exit status 2: .*no-dataset"):
        launch_stage("subprocess", "ae", missing, str(tmp_path / "run"), "demo", on_line=seen.append)
    assert any("no-dataset" in line for line in seen)
