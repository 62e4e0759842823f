"""Every verb that writes a file or folder checks it first: a bad output path is a clear error, before any work."""

import os

import pytest

from sparsemocap.cli import main
from sparsemocap.resources import OutputError, prepare_output


def test_prepare_output_makes_missing_folders(tmp_path):
    p = prepare_output(tmp_path / "a" / "b" / "model.smc")
    assert (tmp_path / "a" / "b").is_dir() and not p.exists()
    assert prepare_output(tmp_path / "out", directory=True).is_dir()


def test_prepare_output_names_what_is_in_the_way(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match=r"f/x/y\.bvh: .*f is a file, not a folder"):
        prepare_output(tmp_path / "f" / "x" / "y.bvh")
    with pytest.raises(OutputError, match="is a folder; give a file name"):
        prepare_output(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_prepare_output_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="is not writable"):
            prepare_output(ro / "x.bvh")
    finally:
        ro.chmod(0o700)


@pytest.fixture
def blocked(tmp_path):
    """An output path under a regular file: no verb can write it."""
    (tmp_path / "file").write_text("")
    return tmp_path / "file"


@pytest.mark.parametrize("argv", [
    ["train", "{config}", "-o", "{blocked}/m.smc", "-q"],
    ["eval", "--out", "{blocked}/out", "-q"],
    ["reconstruct", "--model", "{blocked}/none.smc", "--motion", "02_02", "-o", "{blocked}/x.bvh"],
    ["demo", "--out", "{blocked}/demo"],
    ["dataset", "synth", "02_01", "-o", "{blocked}/d.npz", "-q"],
    ["motion", "convert", "02_01", "-o", "{blocked}/x.bvh"],
])
def test_each_verb_refuses_an_unwritable_output_before_working(argv, blocked, capsys):
    from sparsemocap.resources import find_resource

    args = [a.format(blocked=blocked, config=find_resource("config", "train.yaml")) for a in argv]
    rc = main(args)
    err = capsys.readouterr().err
    assert rc != 0 and f"{blocked} is a file, not a folder" in err, err
    # the reconstruct case names the output, not the missing model: the output is checked first
    assert "Traceback" not in err and "none.smc" not in err


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_prepare_output_reports_a_folder_that_cannot_be_made():
    # nothing, root included, can make a folder in /proc
    with pytest.raises(OutputError, match=r"/proc/sparsemocap-x/y\.bvh: cannot make the folder /proc/sparsemocap-x"):
        prepare_output("/proc/sparsemocap-x/y.bvh")
