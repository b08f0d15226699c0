"""One writer per training folder: a second process (or a second open in this one) is refused at once with
the folder and the holder named; the lock outlives the folder's removal and dies with its holder."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time

import pytest

from pincode.core.errors import PincodeError
from pincode.core.folder_lock import lock_path, one_writer


def test_a_second_writer_is_refused_and_named_and_the_first_can_go_on(tmp_path):
    with one_writer(tmp_path, "cde_60", "train cde_60"):
        (tmp_path / "cde_60").mkdir()
        with pytest.raises(PincodeError, match=r"train cde_60: pid \d+ on .* is already writing .*cde_60") as err:
            with one_writer(tmp_path, "cde_60", "train cde_60"):
                pass
        assert "--resume" in str(err.value)
        shutil.rmtree(tmp_path / "cde_60")  # a fresh start removes the folder: the lock beside it stays held
        with pytest.raises(PincodeError):
            with one_writer(tmp_path, "cde_60", "train cde_60"):
                pass
        with one_writer(tmp_path, "curriculum_120", "train curriculum_120"):  # another stage: its own lock
            pass
    with one_writer(tmp_path, "cde_60", "train cde_60"):  # released: the next run takes it
        pass
    with one_writer(tmp_path, "cde_60", "rank 1", enabled=False):  # a DDP rank whose rank 0 holds it
        with one_writer(tmp_path, "cde_60", "rank 0"):
            pass


def test_a_killed_holder_leaves_the_folder_free(tmp_path):
    code = (
        "import sys, time\n"
        "from pincode.core.folder_lock import one_writer\n"
        "with one_writer(sys.argv[1], 'ae', 'train ae'):\n"
        "    print('held', flush=True)\n"
        "    time.sleep(60)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(PincodeError, match=f"pid {holder.pid} "):
            with one_writer(tmp_path, "ae", "train ae"):
                pass
    finally:
        holder.kill()
        holder.wait()
    deadline = time.monotonic() + 10
    while True:
        try:
            with one_writer(tmp_path, "ae", "train ae"):
                break
        except PincodeError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    assert lock_path(tmp_path, "ae").is_file()


@pytest.mark.parametrize("stage", ["ae", "cde_60", "baseline"])
def test_every_training_entry_takes_the_lock_before_it_touches_anything(tmp_path, stage):
    """Pass: with the lock held, each trainer is refused with the lock's error (not the missing dataset's),
    and the folder it would have written is not created."""
    from pincode.settings import Settings
    from pincode.train.baselines import train_baseline
    from pincode.train.stages import train_autoencoder, train_cde

    settings = Settings.load("demo")
    missing = tmp_path / "no-such-dataset"
    name = "gru" if stage == "baseline" else stage
    with one_writer(tmp_path, name, "a test"):
        with pytest.raises(PincodeError, match="is already writing"):
            if stage == "ae":
                train_autoencoder(missing, settings.stage, tmp_path)
            elif stage == "cde_60":
                train_cde(missing, settings.stage, tmp_path)
            else:
                train_baseline("gru", missing, settings.baseline_training(), tmp_path)
    assert not (tmp_path / name).exists()
