"""Gyro-sensed heading (sparsemocap.model.heading) and the blender's complementary filter toward it."""

import numpy as np
import pytest

from sparsemocap.model import ReconstructionModel
from sparsemocap.model.blend import Blender
from sparsemocap.model.heading import (YawRateTracker, sensed_heading, sensed_yaw_rate, site_weights, track_up,
                                       vertical_rate)
from sparsemocap.motion import quat
from sparsemocap.sensors.imu import imu_from_trajectory

X = np.array([1.0, 0, 0])
Y = np.array([0.0, 1, 0])
Z = np.array([0.0, 0, 1])
FPS = 60.0


def _imu_window(orientations):
    """(F, 1, 6) ideal accel + gyro of a sensor at a fixed point with these orientations (sensor → world)."""
    F = len(orientations)
    acc, gyr = imu_from_trajectory(np.zeros((F, 3)), orientations, FPS, None, None)
    return np.concatenate([acc, gyr], axis=-1)[:, None]


def _tilts():
    """Three sensor mountings: flat, tilted 35° about X, tilted 60° about an oblique axis."""
    return [quat.identity(()), quat.from_axis_angle(X, np.radians(35.0)),
            quat.from_axis_angle(np.array([1.0, 0.0, 1.0]) / np.sqrt(2), np.radians(60.0))]


@pytest.mark.parametrize("k", range(3))
def test_constant_turn_of_a_tilted_sensor_gives_the_turn_rate(k):
    omega, F = 1.3, 120  # rad/s
    t = np.arange(F) / FPS
    # the tilted sensor spins about the world vertical: q(t) = R_y(ω t) q_tilt
    q = quat.mul(quat.from_axis_angle(Y, omega * t), np.broadcast_to(_tilts()[k], (F, 4)))
    w = _imu_window(q)
    inner = slice(2, -2)  # the finite differences are one-sided at the ends
    np.testing.assert_allclose(sensed_yaw_rate(w)[inner], omega, rtol=1e-6)
    # the exact heading rate of any sensor axis that is not vertical is ω too
    for axis in (X, Z):
        np.testing.assert_allclose(sensed_yaw_rate(w, axis=axis)[inner], omega, rtol=1e-6)
    # and with the tilt tracked by gyro + accelerometer (it starts from the accelerometer: exact here)
    up = track_up(w[..., :3], w[..., 3:], FPS)
    np.testing.assert_allclose(sensed_yaw_rate(w, up=up, axis=X)[inner], omega, rtol=1e-4)


def test_a_tilted_sensor_turning_about_its_own_horizontal_axis_gives_zero():
    F = 120
    t = np.arange(F) / FPS
    # tilted 35° about X, then rotating about that same (horizontal) X axis, back and forth by ±50°
    q = quat.from_axis_angle(X, np.radians(35.0) + np.radians(50.0) * np.sin(2 * np.pi * 1.5 * t))
    w = _imu_window(q)
    assert np.abs(w[2:-2, 0, 3]).max() > 1.0  # it does turn, fast
    np.testing.assert_allclose(sensed_yaw_rate(w)[2:-2], 0.0, atol=1e-9)
    np.testing.assert_allclose(sensed_yaw_rate(w, axis=X)[2:-2], 0.0, atol=1e-9)
    # the gyros alone (no accelerometer correction) carry the tilt: up in the sensor frame is R(t)ᵀ ŷ, to
    # within one frame's turn (each step uses the rate sampled at its end frame, as a causal stream has it)
    up = track_up(w[..., :3], w[..., 3:], FPS, gain=0.0)[:, 0]
    truth = quat.rotate(quat.conj(q), Y)
    one_frame = np.degrees(np.radians(50.0) * 2 * np.pi * 1.5 / FPS)  # the peak rate's turn in one frame, 7.9°
    assert np.degrees(np.arccos(np.clip(np.sum(up * truth, -1), -1, 1))).max() < one_frame
    assert np.degrees(np.arccos(truth[0] @ truth[30])) > 30  # while the tilt changes a lot


def test_vertical_rate_ignores_free_fall_and_checks_channels():
    w = np.zeros((3, 2, 6))
    w[..., 4] = 2.0  # spinning, but no accelerometer direction
    np.testing.assert_array_equal(vertical_rate(w), 0.0)
    with pytest.raises(ValueError, match="6 channels"):
        vertical_rate(np.zeros((3, 2, 3)))


def test_site_weights_pick_the_named_sites():
    np.testing.assert_array_equal(site_weights(4, "ankles"), [0, 0, 0.5, 0.5])
    np.testing.assert_array_equal(site_weights(4, "wrists"), [0.5, 0.5, 0, 0])
    np.testing.assert_array_equal(site_weights(2, "all"), [0.5, 0.5])
    with pytest.raises(ValueError, match="2 sensor sites but 4 site names"):
        site_weights(2, "ankles")
    # the weighted mean over sites
    w = np.zeros((1, 4, 6))
    w[..., 1] = 9.81
    w[0, :, 4] = [1.0, 2.0, 3.0, 5.0]
    assert sensed_yaw_rate(w, site_weights(4, "ankles"))[0] == pytest.approx(4.0)


def test_tracker_over_overlapping_windows_equals_the_whole_stream():
    rng = np.random.default_rng(0)
    F, D, hop = 60, 10, 5
    s = rng.normal(size=(F, 2, 6))
    s[..., 1] += 9.81
    whole = sensed_yaw_rate(s, None, track_up(s[..., :3], s[..., 3:], FPS), X) / FPS
    tr = YawRateTracker(FPS, site_weights(2), X)
    got = [tr.dheading(s[:D], D)]
    for i in range(1, (F - D) // hop + 1):
        got.append(tr.dheading(s[i * hop : i * hop + D], hop)[-hop:])
    np.testing.assert_allclose(np.concatenate(got), whole[: D + (len(got) - 1) * hop], atol=1e-12)


def test_sensed_heading_integrates_the_rate():
    np.testing.assert_allclose(sensed_heading(np.full(5, 6.0), 60.0, 1.0), 1.0 + 0.1 * np.arange(5))


def _still_clip(D, J=2):
    return quat.identity((D, J)), np.zeros((D, 3))


def _yaw(b, n_steps, sensed=None):
    rot = [b.step([0], [1.0], prefix=(i == 0), sensed_dheading=sensed)[0] for i in range(n_steps)]
    return quat.yaw(np.concatenate(rot)[:, 0])


def test_complementary_filter_settles_to_the_sensed_heading():
    D, hop, n, tau, omega = 10, 5, 60, 20.0, 0.6  # tau in frames, omega rad/s
    r, t = _still_clip(D)
    b = Blender(r[None], t[None], hop=hop, heading_tau=tau)
    delta = omega / FPS
    yaw = np.unwrap(_yaw(b, n, np.full(D, delta)))
    # clip yaw change 0, sensed δ per frame: s_f = f δ, e_f = a (e_{f−1} − δ), e_0 = 0
    #   =>  heading_f = f δ − δ a (1 − a^f) / (1 − a), a = exp(−1/τ)
    a = np.exp(-1 / tau)
    f = np.arange(len(yaw))
    np.testing.assert_allclose(yaw, f * delta - delta * a * (1 - a**f) / (1 - a), atol=1e-9)
    # it follows the sensed turn with a constant lag of about ω τ instead of staying at the start heading
    assert yaw[-1] > 0.9 * f[-1] * delta
    assert abs((f[-1] * delta - yaw[-1]) - delta * a / (1 - a)) < 1e-6


def test_zero_sensed_rate_and_no_leak_reproduce_the_start_heading_blender_exactly():
    rng = np.random.default_rng(3)
    D, hop = 10, 5
    rot = quat.normalize(rng.normal(size=(3, D, 4, 4)))
    root = rng.normal(size=(3, D, 3))
    states = [rng.choice(3, 2, replace=False) for _ in range(8)]
    weights = [rng.uniform(0.2, 1, 2) for _ in range(8)]

    def run(tau, sensed):
        b = Blender(rot, root, hop, heading_tau=tau)
        out = [b.step(s, w, prefix=(i == 0), sensed_dheading=sensed) for i, (s, w) in enumerate(zip(states, weights))]
        return np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out])

    for tau in (None, 15.0):
        ref = run(tau, None)
        for got in (run(tau, np.zeros(D)), ) + ((run(tau, np.full(D, 0.05)),) if tau is None else ()):
            np.testing.assert_array_equal(got[0], ref[0])
            np.testing.assert_array_equal(got[1], ref[1])


def test_heading_source_parameter(takes):
    with pytest.raises(ValueError, match="'heading_source' parameter of ReconstructionModel"):
        ReconstructionModel(heading_source="north").fit(takes)
    with pytest.raises(ValueError, match="heading_sites='ankles': 2 sensor sites but 4 site names"):
        ReconstructionModel(heading_source="gyro", heading_tau=1.0).fit(takes)  # the test takes have 2 sites
    base = dict(start="uniform", heading_tau=0.5, heading_sites="all")
    start = ReconstructionModel(**base).fit(takes)
    gyro = ReconstructionModel(heading_source="gyro", **base).fit(takes)
    assert start.decoder().heading is None and gyro.decoder().heading is not None
    s = takes[2].sensors[:200]
    r0, t0 = start.reconstruct(s)
    r1, t1 = gyro.reconstruct(s)
    # same clips played: every joint below the root is identical, only the root's heading (and path) differ
    np.testing.assert_array_equal(r0[:, 1:], r1[:, 1:])
    np.testing.assert_allclose(t0[:, 1], t1[:, 1])
    assert not np.allclose(quat.yaw(r0[:, 0]), quat.yaw(r1[:, 0]))
    # without a leak the gyro source changes nothing (the thesis)
    a = ReconstructionModel(start="uniform", heading_sites="all").fit(takes).reconstruct(s)
    b = ReconstructionModel(start="uniform", heading_sites="all", heading_source="gyro").fit(takes).reconstruct(s)
    np.testing.assert_array_equal(a[0], b[0])


def test_sensed_heading_tracks_real_sword_play(shared_data):
    from sparsemocap.eval.takes import make_take

    et = make_take("02_09", category="sword playing", seed=2, data_root=shared_data)
    truth = np.unwrap(quat.yaw(et.truth.rotations[:, 0]))
    s = et.sensors
    tr = YawRateTracker(et.take.fps, site_weights(s.shape[1], "ankles"))
    h = sensed_heading(tr.update(s), et.take.fps)
    err = np.degrees(np.sqrt(np.mean(((h - h[0]) - (truth - truth[0])) ** 2)))
    none = np.degrees(np.sqrt(np.mean((truth - truth[0]) ** 2)))
    # the body turns by up to 140° over the take; the ankles' gyros follow it (measured: 12° vs 100°)
    assert none > 60.0
    assert err < 0.3 * none


@pytest.mark.parametrize("name", ["KNNBaseline", "PolynomialBaseline"])
def test_baselines_follow_a_sensed_turn_with_the_gyro_source(takes, name):
    import sys
    from pathlib import Path

    from sparsemocap.model import baselines

    sys.path.insert(0, str(Path(__file__).parent))
    from synth import make_take

    turn, F = 0.4, 240  # rad/s, frames: the test take turns by 1.6 rad, no training take turns at all
    test = make_take("t", "walk", F, 1.2, turn=turn)
    cls = getattr(baselines, name)
    played = {}
    for source in ("start", "gyro"):
        m = cls(heading_tau=0.25, heading_source=source, heading_sites="all").fit(takes)
        rot, _ = m.reconstruct(test.sensors)
        h = np.unwrap(quat.yaw(rot[:, 0]))
        played[source] = h[-1] - h[0]
    assert abs(played["start"]) < 0.3 * turn * F / FPS  # the leak holds the start heading
    assert played["gyro"] == pytest.approx(turn * F / FPS, rel=0.15)  # the gyros carry the turn


def test_tracker_skips_unweighted_sites_and_equals_the_vectorised_functions():
    # the stream form tracks only the weighted sites, frame by frame in plain floats: it must give what
    # track_up + sensed_yaw_rate give over all sites, for per-site axes, ω·û (axis None) and any chunking
    rng = np.random.default_rng(1)
    F, W = 47, 4
    s = rng.normal(size=(F, W, 6))
    s[..., 1] += 9.81
    s[..., 3:] *= 2.0
    w = np.array([0.0, 0.3, 0.0, 0.7])
    axes = rng.normal(size=(W, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for axis in (axes, None):
        want = sensed_yaw_rate(s, w, track_up(s[..., :3], s[..., 3:], FPS, gain=3.0), axis)
        tr = YawRateTracker(FPS, w, axis, gain=3.0)
        cuts = [0, 1, 8, 13, 20, 20, 33, F]  # uneven chunks, one empty
        got = np.concatenate([tr.update(s[a:b]) for a, b in zip(cuts[:-1], cuts[1:])])
        np.testing.assert_allclose(got, want, atol=1e-12)
    with pytest.raises(ValueError, match=r"frames must have shape \(k, 4, 6\).*got \(3, 2, 6\)"):
        tr.update(s[:3, :2])
    with pytest.raises(ValueError, match="site_weights must be"):
        YawRateTracker(FPS, np.zeros(4))
    with pytest.raises(ValueError, match=r"axis must have shape \(3,\) or \(4, 3\)"):
        YawRateTracker(FPS, w, np.ones((2, 3)))
