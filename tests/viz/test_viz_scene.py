"""AvatarScene rendered off-screen, checked from its pixels and its VTK actors."""

import numpy as np
import pytest

from pixels import is_blue, is_red
from sparsemocap.viz import PALETTE, STATE_COLORS, AvatarScene, color_for, exemplar_scene, format_info

W, H = 320, 180
BACKGROUND = np.array([0.11, 0.12, 0.14]) * 255


@pytest.fixture
def scene():
    s = AvatarScene((W, H), off_screen=True, follow_time_constant=0.0)
    yield s
    s.close()


def test_first_avatar_left_second_right_background_elsewhere(scene, stick):
    parents, names, pose = stick
    scene.add_avatar("ours", parents, joint_names=names)
    scene.add_avatar("truth", parents, joint_names=names)
    # World positions deliberately the other way round: "relative" root motion
    # puts each avatar's first pose on its own lane's centre line.
    scene.update("ours", pose + [5.0, 0.0, 0.0])
    scene.update("truth", pose + [-5.0, 0.0, 3.0])
    img = scene.render()
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    red, blue = is_red(img), is_blue(img)
    cols = np.arange(W)[None, :]
    assert red.sum() > 200 and blue.sum() > 200
    assert (red & (cols < W // 2)).sum() >= 0.98 * red.sum()
    assert (blue & (cols >= W // 2)).sum() >= 0.98 * blue.sum()
    # upright: each figure is much taller than wide on screen (legend at the top excluded)
    top = int(0.1 * H)
    for mask in (red[top:], blue[top:]):
        rows, cs = np.nonzero(mask)
        assert rows.max() - rows.min() > 1.5 * (cs.max() - cs.min())
        assert rows.max() - rows.min() > 0.35 * H
    # above the heads, between HUD and legend: plain background
    np.testing.assert_allclose(img[2, W // 2], BACKGROUND, atol=4)
    # the gap between the lanes at hip height holds neither colour
    rows_r = np.nonzero(red)[0]
    mid_row = (rows_r.min() + rows_r.max()) // 2
    gap = img[mid_row - 3 : mid_row + 3, W // 2 - 3 : W // 2 + 3]
    assert not is_red(gap).any() and not is_blue(gap).any()


def test_world_up_is_screen_up():
    """Two chains in one spot (lane spacing 0, world root motion): the red one
    from 1.0 to 1.7 m high must appear above the blue one from 0.0 to 0.7 m."""
    chain = np.array([-1, 0, 1])
    with AvatarScene((W, H), off_screen=True, lane_spacing=0.0, root_motion="world", show_labels=False) as s:
        s.add_avatar("ours", chain)
        s.add_avatar("truth", chain)
        s.update("ours", [[0.0, 1.0, 0.0], [0.0, 1.35, 0.0], [0.0, 1.7, 0.0]])
        s.update("truth", [[0.0, 0.0, 0.0], [0.0, 0.35, 0.0], [0.0, 0.7, 0.0]])
        img = s.render()[int(0.12 * H):]  # below the legend
    red_rows, blue_rows = np.nonzero(is_red(img))[0], np.nonzero(is_blue(img))[0]
    assert red_rows.size > 30 and blue_rows.size > 30
    assert red_rows.max() < blue_rows.min()  # image rows grow downwards


def test_hidden_until_first_pose(scene, stick):
    parents, names, pose = stick
    scene.add_avatar("ours", parents, joint_names=names)
    assert not is_red(scene.render()[H // 4 :]).any()
    scene.update("ours", pose)
    assert is_red(scene.render()[H // 4 :]).sum() > 100


def _red_centroid_x(img):
    return np.nonzero(is_red(img[H // 5 :]))[1].mean()


@pytest.mark.parametrize("mode, moves", [("relative", True), ("inplace", False)])
def test_root_motion_modes(stick, mode, moves):
    parents, names, pose = stick
    with AvatarScene((W, H), off_screen=True, root_motion=mode, follow_time_constant=0.0, show_labels=False) as s:
        s.add_avatar("ours", parents, joint_names=names)
        s.add_avatar("truth", parents, joint_names=names)
        s.update("ours", pose)
        s.update("truth", pose)
        x0 = _red_centroid_x(s.render())
        s.update("ours", pose + [0.4, 0.0, 0.0])  # walk 0.4 m to the right
        x1 = _red_centroid_x(s.render())
    if moves:
        assert x1 - x0 > 3.0  # pixels
    else:
        assert abs(x1 - x0) < 0.5


def test_legend_lists_labels_in_lane_order_with_palette_colours(scene, stick):
    parents, names, _ = stick
    scene.add_avatar("truth", parents, label="ground truth")
    scene.add_avatar("ours", parents, label="ours (HMM)")
    scene.add_avatar("/pose/knn", parents)
    assert scene.legend_labels() == ["ground truth", "ours (HMM)", "/pose/knn"]
    legends = [p for p in scene.plotter.renderer.GetViewProps() if p.IsA("vtkLegendBoxActor")]
    assert len(legends) == 1
    leg = legends[0]
    assert [leg.GetEntryString(i) for i in range(3)] == ["ground truth", "ours (HMM)", "/pose/knn"]
    colours = [leg.GetEntryColor(i) for i in range(3)]
    # pyvista stores colours as 8-bit
    np.testing.assert_allclose(colours, [PALETTE["truth"], PALETTE["ours"], PALETTE["knn"]], atol=1 / 255)


def test_thesis_palette_by_name():
    assert PALETTE["truth"][2] > 0.9 and PALETTE["ours"][0] > 0.9  # blue, red
    assert color_for("pose_truth") == PALETTE["truth"]
    assert color_for("/pose/Polynomial") == PALETTE["polynomial"]
    assert color_for("gt") == PALETTE["truth"]
    assert color_for("lda") == PALETTE["lda"]
    assert color_for("something", 0) not in PALETTE.values()
    assert len(set(PALETTE.values())) == 6


def test_hud_shows_info(scene, stick):
    parents, names, pose = stick
    scene.add_avatar("ours", parents)
    scene.update("ours", pose, {"fps": 59.87, "latency_ms": 12.34})
    scene.set_info({"clip": "02_01 #12"}, replace=False)
    assert scene._hud.GetInput() == "fps: 59.9\nlatency: 12.3 ms\nclip: 02_01 #12"
    scene.set_info({"category": "walking"})
    assert scene._hud.GetInput() == "category: walking"


def test_format_info():
    assert format_info(None) == ""
    assert format_info({"latency_ms": 7.0, "n": 3}) == "latency: 7.0 ms\nn: 3"


def test_update_errors_name_the_problem(scene, stick):
    parents, names, pose = stick
    scene.add_avatar("ours", parents)
    with pytest.raises(KeyError, match="no avatar named 'knn'"):
        scene.update("knn", pose)
    with pytest.raises(ValueError, match=r"must have shape \(18, 3\). Got \(17, 3\)"):
        scene.update("ours", pose[:-1])
    with pytest.raises(ValueError, match="already exists"):
        scene.add_avatar("ours", parents)
    with pytest.raises(ValueError, match="one name per joint"):
        scene.add_avatar("truth", parents, joint_names=names[:3])
    with pytest.raises(ValueError, match="'root_motion' parameter of AvatarScene"):
        AvatarScene((W, H), off_screen=True, root_motion="floating")


def test_non_finite_pose_keeps_the_last_good_one(scene, stick):
    parents, names, pose = stick
    scene.add_avatar("ours", parents, joint_names=names)
    scene.update("ours", pose)
    before = scene.render()
    bad = pose.copy()
    bad[3] = np.nan
    scene.update("ours", bad)
    np.testing.assert_array_equal(scene.render(), before)


def test_exemplar_state_label_and_progress_bar(stick):
    parents, names, pose = stick
    with exemplar_scene(parents, names, window_size=(W, H), off_screen=True) as s:
        s.update("exemplar", pose)
        s.set_state("RECORDING", 0.5, "segment 2/4")
        img = s.render()
        assert s._state_text.GetInput() == "RECORDING"
        assert s._segment_text.GetInput() == "segment 2/4"
        # bar spans x in [0.2, 0.8] of the width, y in [0.05, 0.08] of the height from the bottom
        row = int(round(H * (1 - 0.065)))
        filled, empty = img[row, int(0.3 * W)], img[row, int(0.7 * W)]
        np.testing.assert_allclose(filled, np.array(STATE_COLORS["RECORDING"]) * 255, atol=6)
        np.testing.assert_allclose(empty, [0.30 * 255, 0.31 * 255, 0.34 * 255], atol=25)  # 85 % opaque over the floor
        assert is_blue(img).sum() > 100  # the exemplar is truth-blue
        s.set_state(None)
        img = s.render()
        assert not np.allclose(img[row, int(0.3 * W)], np.array(STATE_COLORS["RECORDING"]) * 255, atol=30)
        assert s._state_text.GetInput() == ""


def _red_box(img):
    rows, cols = np.nonzero(is_red(img))
    return rows.max() - rows.min(), cols.mean()


def test_camera_follows_a_steady_walker_without_lag(stick):
    """Walking at 1.3 m/s towards the camera, after a few time constants the
    avatar has the size and place on screen it had standing with the camera
    snapped on it. (A plain first-order lag would trail by v * tau = 0.8 m and
    show it ~20 % bigger.)"""
    parents, names, pose = stick
    dt, v = 1.0 / 15.0, 1.3
    with AvatarScene((W, H), off_screen=True, follow_time_constant=0.6, show_labels=False) as s:
        s.add_avatar("ours", parents, joint_names=names)
        s.update("ours", pose)
        h0, x0 = _red_box(s.render(dt=dt))
        for k in range(1, 76):  # 5 s
            s.update("ours", pose + [0.0, 0.0, v * k * dt])
            img = s.render(dt=dt)
        h1, x1 = _red_box(img)
    assert h1 / h0 == pytest.approx(1.0, abs=0.04)
    assert x1 == pytest.approx(x0, abs=3.0)


def test_camera_stays_put_when_not_following(stick):
    parents, names, pose = stick
    with AvatarScene((W, H), off_screen=True, follow=False, show_labels=False) as s:
        s.add_avatar("ours", parents, joint_names=names)
        s.render()  # nothing to frame yet: the first pose still gets framed
        s.update("ours", pose)
        h0, x0 = _red_box(s.render(dt=0.1))
        s.update("ours", pose + [0.5, 0.0, 0.0])
        h1, x1 = _red_box(s.render(dt=0.1))
    assert x1 - x0 > 5.0  # the avatar moves on screen; the camera did not follow
    assert abs(h1 - h0) <= 2
    assert x0 == pytest.approx(W / 2, abs=W / 8)  # framed at its first pose


@pytest.mark.parametrize("env, display, expected", [
    ("1", ":0", True), ("true", ":0", True), ("0", None, False), ("no", None, False),
    (None, None, True), (None, ":5", False),
])
def test_off_screen_default_follows_the_environment(monkeypatch, env, display, expected):
    import sys

    from sparsemocap.viz import OFF_SCREEN_ENV, default_off_screen

    if display is None and not sys.platform.startswith("linux"):
        pytest.skip("only Linux decides by DISPLAY")
    for k, v in ((OFF_SCREEN_ENV, env), ("DISPLAY", display), ("WAYLAND_DISPLAY", None)):
        if v is None:
            monkeypatch.delenv(k, raising=False)
        else:
            monkeypatch.setenv(k, v)
    assert default_off_screen() is expected


def test_off_screen_environment_value_is_checked(monkeypatch):
    from sparsemocap.viz import OFF_SCREEN_ENV, default_off_screen

    monkeypatch.setenv(OFF_SCREEN_ENV, "maybe")
    with pytest.raises(ValueError, match="SPARSEMOCAP_OFF_SCREEN must be 1, 0, true or false. Got 'maybe'"):
        default_off_screen()
