"""The one trial loader: a BVH conversion loses its frame-0 reference pose, everywhere a trial is loaded.

The shared BVH files have one frame more than CMU's index (727 for 124_04's 726, 480 for
06_14): frame 0 is a reference pose the converter added (zero root rotation), not a
captured frame (shared data README, "BVH: cmu_bvh/", "Frames").
"""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.motion import load_motion, load_trial, trial_path, write_bvh
from sparsemocap.motion.data import DataNotFoundError

BVH = {"124_04": "cmu_bvh/124/124_04.bvh", "06_14": "cmu_bvh/06/06_14.bvh"}


def _file_frame_values(path, k: int) -> list[float]:
    """The channel values of frame ``k`` as written in the BVH file (root: X/Y/Z position, Z/Y/X rotation)."""
    lines = path.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    return [float(v) for v in lines[first + k].split()]


@pytest.mark.parametrize("trial", sorted(BVH))
def test_a_bvh_trial_loses_its_reference_pose(shared_data, trial):
    path = shared_data / BVH[trial]
    whole = load_motion(path)
    assert _file_frame_values(path, 0)[3:6] == [0.0, 0.0, 0.0]  # frame 0 as written: no root rotation at all
    assert _file_frame_values(path, 1)[3:6] != [0.0, 0.0, 0.0]

    m = load_trial(trial, shared_data)
    assert m.n_frames == whole.n_frames - 1
    # Exactly the file's frames 1.. (the reader's own numbers, no interpolation or re-reading).
    np.testing.assert_array_equal(m.rotations, whole.rotations[1:])
    np.testing.assert_array_equal(m.root_translation, whole.root_translation[1:])
    np.testing.assert_array_equal(m.rotations[0], whole.rotations[1])
    np.testing.assert_array_equal(m.root_translation[0], whole.root_translation[1])
    assert m.fps == whole.fps and m.name == trial and m.source == str(path)
    assert m.meta["cut"] == (1, whole.n_frames)  # the file's own frame numbers of what is kept


def test_124_04_has_cmus_frame_count(shared_data):
    assert load_trial("124_04", shared_data).n_frames == 726  # CMU's index: 726 frames, 6.05 s


def test_an_amc_trial_keeps_every_frame(shared_data):
    whole = load_motion(shared_data / "cmu/02/02_01.amc")
    m = load_trial("02_01", shared_data)
    assert m.n_frames == whole.n_frames == 343
    np.testing.assert_array_equal(m.rotations, whole.rotations)
    np.testing.assert_array_equal(m.root_translation, whole.root_translation)


def test_frames_cut_after_the_drop(shared_data):
    whole = load_motion(shared_data / BVH["124_04"])
    m = load_trial("124_04", shared_data, frames=(5, 20))
    assert m.n_frames == 15
    np.testing.assert_array_equal(m.rotations, whole.rotations[6:21])
    np.testing.assert_array_equal(m.root_translation, whole.root_translation[6:21])
    assert m.meta["cut"] == (6, 21)
    # A stop past the end is clamped.
    tail = load_trial("124_04", shared_data, frames=(700, 10_000))
    assert tail.n_frames == 26
    np.testing.assert_array_equal(tail.rotations[-1], whole.rotations[-1])
    # On an AMC, frames are the file's.
    amc = load_trial("02_01", shared_data, frames=(5, 20))
    np.testing.assert_array_equal(amc.rotations, load_motion(shared_data / "cmu/02/02_01.amc").rotations[5:20])


def test_a_path_works_as_the_id(shared_data):
    path = shared_data / BVH["124_04"]
    by_id = load_trial("124_04", shared_data)
    for given in (path, str(path)):
        assert trial_path(given) == path
        m = load_trial(given)
        assert m.n_frames == by_id.n_frames
        np.testing.assert_array_equal(m.rotations, by_id.rotations)
    assert trial_path("124_04", shared_data) == path


def test_a_missing_trial_is_named(shared_data, tmp_path):
    with pytest.raises(DataNotFoundError, match=r"trial 99_99 not found") as exc:
        load_trial("99_99", shared_data)
    assert isinstance(exc.value, OSError) and "sparsemocap data fetch 99_99" in str(exc.value)
    missing = tmp_path / "nope" / "x.bvh"
    with pytest.raises(DataNotFoundError, match=rf"no such file: {missing}"):
        load_trial(str(missing))
    with pytest.raises(ValueError, match="trial id must look like"):
        load_trial("walking", shared_data)


def test_only_a_reference_pose_is_dropped(shared_data, tmp_path):
    """A BVH written from the file keeps the pose recognisable; one cut past it (``motion convert --start``)
    keeps its frame 0, which is a captured frame."""
    whole = load_motion(shared_data / BVH["124_04"])
    with_pose, cut = tmp_path / "with_pose.bvh", tmp_path / "cut.bvh"
    write_bvh(whole.cut(0, 40), with_pose)
    write_bvh(whole.cut(9, 40), cut)
    assert load_trial(with_pose).n_frames == 39
    m = load_trial(cut)
    assert m.n_frames == 31
    np.testing.assert_allclose(m.root_translation[0], whole.root_translation[9], atol=1e-6)


# --------------------------------------------------------------------------- every caller agrees


def test_evaluation_and_live_graph_use_the_one_loader():
    from sparsemocap.eval import takes
    from sparsemocap.pipeline import sim

    assert sim.load_trial is load_trial and takes.load_trial is load_trial and takes.trial_path is trial_path


def test_every_caller_starts_at_the_first_captured_frame(shared_data, monkeypatch):
    from sparsemocap.eval import takes
    from sparsemocap.pipeline import sim
    from sparsemocap.sensors.dataset import synth_take

    whole = load_motion(shared_data / BVH["124_04"])
    first_rot, first_root = whole.rotations[1], whole.root_translation[1]
    for m in (sim.load_trial("124_04", shared_data), takes.load_trial("124_04", shared_data)):
        np.testing.assert_array_equal(m.rotations[0], first_rot)
        np.testing.assert_array_equal(m.root_translation[0], first_root)

    # The live graph's nodes load their `trial` parameter from the default data root.
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(shared_data))

    class Node:
        def get_fully_qualified_name(self):
            return "/sim_imu"

    m = sim.load_trial_parameter(Node(), "124_04")
    np.testing.assert_array_equal(m.rotations[0], first_rot)

    # Training data (`sparsemocap dataset synth`, `train`'s `dataset:`): model frame 0 is mocap frame 0
    # (Motion.resample copies the frames it falls on), here the file's frame 1.
    take = synth_take("124_04", data_root=shared_data, frames=(0, 30), noise=False)
    np.testing.assert_array_equal(take.rotations[0], first_rot)
    np.testing.assert_array_equal(take.root_translation[0], first_root)
    assert take.n_frames == 15 and take.provenance["source"]["frames"] == [1, 31]


def test_the_virtual_wii_remote_is_driven_from_the_first_captured_frame(shared_data, monkeypatch):
    # `wiimote_driver trial:=124_04` (a virtual remote playing a trial): the motion its signals are synthesised
    # from starts at the file's frame 1
    import sparsemocap.sensors.sites as sites
    from sparsemocap.sensors.driver import virtual_remote

    monkeypatch.setenv("SPARSEMOCAP_DATA", str(shared_data))
    seen, synthesize = [], sites.synthesize
    monkeypatch.setattr(sites, "synthesize", lambda motion, *a, **k: seen.append(motion) or synthesize(motion, *a, **k))
    virtual_remote("124_04", "left_wrist", seed=1, paced=False, rest_s=0.0, loop=False)
    whole = load_motion(shared_data / BVH["124_04"])
    assert len(seen) == 1 and seen[0].n_frames == whole.n_frames - 1
    np.testing.assert_array_equal(seen[0].rotations[0], whole.rotations[1])


def test_a_missing_trial_parameter_is_a_parameter_error(shared_data, monkeypatch):
    from sparsemocap.graph.params import ParameterError
    from sparsemocap.pipeline import sim

    monkeypatch.setenv("SPARSEMOCAP_DATA", str(shared_data))

    class Node:
        def get_fully_qualified_name(self):
            return "/ground_truth"

    with pytest.raises(ParameterError, match=r"node '/ground_truth': parameter 'trial': trial 99_99 not found"):
        sim.load_trial_parameter(Node(), "99_99")


def test_simulate_collect_imitates_the_first_captured_frame(shared_data, tmp_path, monkeypatch):
    from sparsemocap.cli import main
    from sparsemocap.sensors import collection

    seen = []

    def capture(motion, **kwargs):
        seen.append(motion)
        raise ValueError("captured")  # stop here: the collection itself is tested elsewhere

    monkeypatch.setattr(collection, "simulate_collection", capture)
    rc = main(["dataset", "simulate-collect", "124_04", "--frames", "0:240", "-o", str(tmp_path / "c.npz"),
               "--data", str(shared_data)])
    assert rc == 1 and len(seen) == 1
    whole = load_motion(shared_data / BVH["124_04"])
    assert seen[0].n_frames == 240
    np.testing.assert_array_equal(seen[0].rotations, whole.rotations[1:241])
