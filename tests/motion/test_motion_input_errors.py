"""Bad input to the motion verbs and loaders: one clear line naming what and where, never a traceback."""

import shutil
from pathlib import Path

import pytest

from sparsemocap.cli import main
from sparsemocap.motion import MotionFormatError, data, load_motion
from sparsemocap.motion.io import SkeletonNotFoundError

FIXTURES = Path(__file__).parent / "fixtures"


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


# --------------------------------------------------------------------------- trial ids that are paths


@pytest.mark.parametrize("text", ["../bad/02/02_02ok.amc", "takes/walk.bvh", "02.asf", "walk.AMC"])
def test_a_missing_path_is_no_such_file_not_a_bad_trial_id(text, shared_data):
    with pytest.raises(data.DataNotFoundError, match=f"no such file: {text}"):
        data.find_trial(text, shared_data)
    with pytest.raises(data.DataNotFoundError, match="no such file"):
        data.trial_paths(text, shared_data)


def test_a_string_that_is_neither_still_asks_for_a_trial_id(shared_data):
    with pytest.raises(ValueError, match=r"trial id must look like '02_01'.*got 'walking'"):
        data.find_trial("walking", shared_data)


# --------------------------------------------------------------------------- folders and unreadable files


def test_a_folder_named_like_a_motion_file_is_refused_by_name(tmp_path, capsys):
    folder = tmp_path / "d.bvh"
    folder.mkdir()
    with pytest.raises(MotionFormatError, match="d.bvh: is a folder, not a motion"):
        load_motion(folder)
    assert main(["motion", "info", str(folder)]) == 1
    assert "is a folder" in _one_line_error(capsys)


def test_a_folder_given_as_the_asf_is_refused_by_name(tmp_path):
    folder = tmp_path / "skel.asf"
    folder.mkdir()
    with pytest.raises(MotionFormatError, match="skel.asf: is a folder, not a skeleton"):
        load_motion(FIXTURES / "tiny_01.amc", asf=folder)


def test_a_missing_asf_given_explicitly_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="no skeleton .*nope.asf"):
        load_motion(FIXTURES / "tiny_01.amc", asf=tmp_path / "nope.asf")


def test_fetch_into_a_file_is_refused_naming_it(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(data.FetchError, match="afile is a file, not a folder"):
        data.fetch_trials(["02_01"], dest=afile, base_url="http://127.0.0.1:9", progress=None)
    assert main(["data", "fetch", "02_01", "--dest", str(afile)]) == 1
    assert "is a file, not a folder" in _one_line_error(capsys)


def test_a_data_root_that_is_a_file_is_not_a_folder(monkeypatch, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    monkeypatch.setenv(data.ENV_VAR, str(afile))
    with pytest.raises(data.DataNotFoundError, match=r"afile \(from \$SPARSEMOCAP_DATA\) is not a folder"):
        data.data_root()
    with pytest.raises(data.DataNotFoundError, match=r"from --data\) is not a folder"):
        data.data_root(afile)
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path / "gone"))
    with pytest.raises(data.DataNotFoundError, match="does not exist"):  # a missing one still says so
        data.data_root()


# --------------------------------------------------------------------------- option values


@pytest.mark.parametrize("args", [["--unit", "nan"], ["--unit", "inf"], ["--unit", "0"], ["--unit", "-1"],
                                  ["--resample", "0"], ["--resample", "-5"], ["--fps", "0"], ["--unit", "x"]])
def test_non_positive_or_non_finite_numbers_are_refused_by_argparse(args, tmp_path, capsys):
    out = tmp_path / "u.bvh"
    with pytest.raises(SystemExit) as exc:
        main(["motion", "convert", str(FIXTURES / "tiny.bvh"), *args, "-o", str(out)])
    assert exc.value.code == 2
    assert f"argument {args[0]}:" in capsys.readouterr().err
    assert not out.exists()


def test_positive_unit_and_resample_still_work(tmp_path, capsys):
    out = tmp_path / "u.bvh"
    assert main(["motion", "convert", str(FIXTURES / "tiny.bvh"), "--unit", "0.01", "--resample", "30",
                 "-o", str(out)]) == 0
    assert "at 30 fps" in capsys.readouterr().out


# --------------------------------------------------------------------------- messages


def test_an_amc_without_asf_says_asf_in_python_and_dash_dash_asf_on_the_command_line(tmp_path, capsys):
    amc = tmp_path / "tiny_01.amc"
    shutil.copy(FIXTURES / "tiny_01.amc", amc)
    with pytest.raises(SkeletonNotFoundError, match=r"expected tiny.asf beside it; pass asf=\.\.\.$"):
        load_motion(amc)
    assert main(["motion", "info", str(amc)]) == 1
    err = _one_line_error(capsys)
    assert err.endswith("pass --asf ASF") and "asf=" not in err


def test_quoted_binary_content_is_cut_to_about_sixty_characters(tmp_path):
    junk = tmp_path / "junk.amc"
    junk.write_bytes(bytes(range(40, 256)) * 20)  # one long "line" of binary
    with pytest.raises(MotionFormatError) as exc:
        load_motion(junk, asf=FIXTURES / "tiny.asf")
    msg = exc.value.detail  # the message without the file name
    assert "expected a frame number" in msg and "characters)" in msg
    assert len(msg) < 140, msg


def test_short_content_is_quoted_whole():
    from sparsemocap.motion.skeleton import quoted

    assert quoted("HIERARCHX") == "'HIERARCHX'"
    assert quoted("x" * 100) == repr("x" * 60) + "... (100 characters)"
    assert quoted(None) == "None"
