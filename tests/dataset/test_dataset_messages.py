"""Messages of the dataset verbs: glitch advice that is true, non-datasets refused as such, help with defaults."""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.cli import main
from sparsemocap.sensors.dataset import DatasetError, TrainingDataset, _glitch_warnings
from sparsemocap.sensors.imu import SensorSignals


def _ideal(bad_frames, n=100):
    accel = np.zeros((n, 2, 3))
    accel[bad_frames, 0, 1] = 500.0  # ~51 g
    return SensorSignals(np.arange(n) / 120.0, accel, np.zeros_like(accel), ("a", "b"), 120.0, {})


def test_glitch_at_the_start_advises_cutting_it_off_with_motion_convert_start():
    (w,) = _glitch_warnings(_ideal([0, 1, 2]), 120.0, 0, "124_04")
    assert "3 source frame(s) 0-2" in w
    assert "`sparsemocap motion convert 124_04 --start 3 -o cut.bvh`" in w and "--frames" not in w


def test_glitch_at_the_end_advises_stop_and_counts_from_the_first_source_frame():
    (w,) = _glitch_warnings(_ideal([97, 98]), 120.0, 10, "takes/my walk.bvh")
    assert "source frame(s) 107-108" in w
    assert "`sparsemocap motion convert 'takes/my walk.bvh' --stop 107 -o cut.bvh`" in w


def test_clean_signals_give_no_warning():
    assert _glitch_warnings(_ideal([]), 120.0, 0, "02_01") == []


@pytest.mark.parametrize("content", [b"HIERARCHY\nROOT Hips\n", b"", b"\x80\x03pickle-ish"])
def test_a_non_npz_file_is_not_a_dataset_file_without_pickle_advice(tmp_path, capsys, content):
    path = tmp_path / "walk.bvh"
    path.write_bytes(content)
    with pytest.raises(DatasetError, match=r"not a sparsemocap dataset file \(\.npz\)") as exc:
        TrainingDataset.load(path)
    assert "pickle" not in str(exc.value)
    assert main(["dataset", "info", str(path)]) == 1
    err = capsys.readouterr().err
    assert "not a sparsemocap dataset file (.npz)" in err and "allow_pickle" not in err


def test_a_folder_is_not_a_dataset_file(tmp_path, capsys):
    folder = tmp_path / "d.npz"
    folder.mkdir()
    assert main(["dataset", "info", str(folder)]) == 1
    assert "is a folder, not a sparsemocap dataset (.npz) file" in capsys.readouterr().err


def _help(capsys, *verb) -> str:
    with pytest.raises(SystemExit):
        main([*verb, "--help"])
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines


def test_help_texts_state_their_defaults(capsys):
    text = _help(capsys, "dataset", "simulate-collect")
    assert "the remotes (default 0)" in text
    assert "--warp {activity,buttons,none} how each recording" in text and "(default activity)" in text
    text = _help(capsys, "dataset", "info")
    assert "FILE dataset files (.npz)" in text
