"""MP4/PNG output, read back with imageio."""

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest

from pixels import is_blue, is_red
from sparsemocap.viz import VideoWriter, render_sequence


def _count_frames(path):
    with imageio.get_reader(str(path)) as r:
        return sum(1 for _ in r), r.get_meta_data()


def test_video_writer_writes_every_frame(tmp_path):
    path = tmp_path / "sub" / "v.mp4"
    with VideoWriter(path, fps=30) as w:
        for i in range(7):
            w.write(np.full((64, 96, 3), 30 * i, dtype=np.uint8))
    assert w.n_frames == 7
    n, meta = _count_frames(path)
    assert n == 7
    assert meta["fps"] == pytest.approx(30)
    assert tuple(meta["size"]) == (96, 64)


def test_video_writer_refuses_a_frame_of_another_shape(tmp_path):
    with VideoWriter(tmp_path / "v.mp4", fps=30) as w:
        w.write(np.zeros((64, 96, 3), np.uint8))
        with pytest.raises(ValueError, match=r"frame 1 has shape \(64, 64, 3\), the first had \(64, 96, 3\)"):
            w.write(np.zeros((64, 64, 3), np.uint8))
        with pytest.raises(ValueError, match="must be uint8"):
            w.write(np.zeros((64, 96, 3), np.float32))


def test_render_sequence_decimates_120fps_and_writes_png(tmp_path, stick):
    parents, names, pose = stick
    F = 12  # 120 fps stream -> every 2nd frame -> 6 video frames at 60 fps
    walk = np.repeat(pose[None], F, axis=0)
    walk[:, :, 2] += np.linspace(0.0, 0.2, F)[:, None]
    short = walk[:5]  # a shorter stream holds its last pose
    out = render_sequence(
        {"ours": walk, "truth": short}, parents, 120.0, tmp_path / "c.mp4", tmp_path / "c.png",
        png_frame=7, joint_names=names, window_size=(320, 180), progress=False,
        info_per_frame=[{"frame": i} for i in range(F)],
    )
    assert out["frames"] == 6 and out["step"] == 2 and out["video_fps"] == pytest.approx(60.0)
    n, meta = _count_frames(tmp_path / "c.mp4")
    assert n == 6 and tuple(meta["size"]) == (320, 180)
    png = iio.imread(tmp_path / "c.png")
    assert png.shape == (180, 320, 3)
    # ours (red) in the left lane, truth (blue) in the right one
    cols = np.nonzero(is_red(png[40:]))[1], np.nonzero(is_blue(png[40:]))[1]
    assert cols[0].size > 100 and cols[1].size > 100
    assert cols[0].mean() < 160 < cols[1].mean()
    assert out["png"] == str(tmp_path / "c.png")


def test_render_sequence_checks_its_inputs(tmp_path, stick):
    parents, names, pose = stick
    with pytest.raises(ValueError, match="stream 'ours' must have shape"):
        render_sequence({"ours": pose}, parents, 60, tmp_path / "x.mp4", progress=False)
    with pytest.raises(ValueError, match="no parents for stream"):
        render_sequence({"ours": pose[None]}, {"truth": parents}, 60, tmp_path / "x.mp4", progress=False)
    with pytest.raises(ValueError, match="'png_frame' must be in"):
        render_sequence({"ours": pose[None]}, parents, 60, tmp_path / "x.mp4", png_frame=3, progress=False)


def test_fit_frame_keeps_the_whole_picture():
    from sparsemocap.viz import fit_frame

    # a 4x6 image of four coloured quadrants, doubled (8x12) and halved (2x3): each output
    # pixel takes the input pixel under its centre, so quadrants stay quadrants
    img = np.zeros((4, 6, 3), np.uint8)
    img[:2, :3], img[:2, 3:], img[2:, :3], img[2:, 3:] = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)
    big = fit_frame(img, 8, 12)
    np.testing.assert_array_equal(big, img.repeat(2, axis=0).repeat(2, axis=1))
    small = fit_frame(img, 2, 3)
    assert small.shape == (2, 3, 3)
    np.testing.assert_array_equal(small[0, 0], (255, 0, 0))
    np.testing.assert_array_equal(small[1, 2], (255, 255, 255))
    assert fit_frame(img, 4, 6) is img  # already that size: untouched
