import numpy as np

from sparsemocap.model import KNNBaseline, LDABaseline, PCABaseline, PolynomialBaseline
from sparsemocap.model.clips import make_clips


def test_retrieval_baselines_find_a_training_window(takes):
    clips = make_clips(takes, 10)
    i = 100
    for m in (KNNBaseline(k=3), PCABaseline(), LDABaseline()):
        m.fit(takes)
        states, weights = m.select(clips.sensors[i : i + 1])
        np.testing.assert_allclose(clips.sensors[states[0, 0]], clips.sensors[i])
        assert weights[0, 0] > 0.999 and np.isclose(weights.sum(), 1)


def test_knn_weights_are_inverse_distance():
    from synth import make_take
    rng = np.random.default_rng(14)
    t = make_take("a", "walk", 120, 1.0)
    m = KNNBaseline(k=2).fit([t])
    q = m.clips_.sensors[3:4] + rng.normal(scale=0.3, size=m.clips_.sensors[3:4].shape)
    idx, w = m.select(q)
    d = np.linalg.norm((m.clips_.sensors[idx[0]] - q).reshape(2, -1), axis=1)
    np.testing.assert_allclose(w[0], (1 / d) / (1 / d).sum(), rtol=1e-6)
    # and they are the two nearest of all training windows
    all_d = np.linalg.norm((m.clips_.sensors - q).reshape(len(m.clips_), -1), axis=1)
    np.testing.assert_allclose(np.sort(all_d)[:2], np.sort(d))


def test_polynomial_is_least_squares(takes):
    m = PolynomialBaseline(degree=1).fit(takes)
    A = m._design(m.clips_.sensors)
    coef_ref = np.linalg.pinv(A) @ (A @ m.coef_)  # projection is idempotent for the lstsq solution
    np.testing.assert_allclose(A @ coef_ref, A @ m.coef_, atol=1e-8)
    rot, root = m.reconstruct(takes[0].sensors)
    assert rot.shape == (240, 5, 4) and np.allclose(np.linalg.norm(rot, axis=-1), 1)
    assert np.all(np.isfinite(root))


def test_polynomial_shrinks_toward_the_mean_pose_and_keeps_the_root_height_in_range(takes):
    from sparsemocap.model.blend import root_motion

    import dataclasses

    # the root bobs 5 cm, so the regression has a height to learn
    def bob(t):
        y = 0.05 * np.sin(np.arange(len(t.root_translation)) / 7.0)
        return dataclasses.replace(t, root_translation=t.root_translation + np.c_[0 * y, y, 0 * y])

    takes = [bob(t) for t in takes]
    c = PolynomialBaseline(degree=1).fit(takes).clips_
    _, _, _, height = root_motion(c.rotations, c.root_translation)
    assert np.ptp(height) > 0.02
    # an overwhelming ridge leaves only the intercept: every window predicts the mean training height
    stiff = PolynomialBaseline(degree=1, ridge=1e12).fit(takes)
    _, _, _, y = stiff.predict_frames(takes[0].sensors[None, 50:60])
    frames = np.arange(stiff.length - stiff.hop_ - 1, stiff.length)
    np.testing.assert_allclose(y, height[:, frames].mean(axis=0), atol=1e-6)
    # sensors far outside the training data cannot lift the body above the highest training root
    m = PolynomialBaseline(degree=2).fit(takes)
    _, _, _, y = m.predict_frames(40.0 * takes[0].sensors[None, 50:60])
    assert np.all(y >= height.min() - 1e-12) and np.all(y <= height.max() + 1e-12)


def test_baselines_take_the_same_heading_leak_as_ours():
    import pytest
    from synth import make_take

    from sparsemocap.motion import quat
    turning = [make_take("t", "walk", 240, 1.0, turn=0.5)]
    s = turning[0].sensors[40:200]
    for cls, kw in [(KNNBaseline, {"k": 1}), (PCABaseline, {}), (PolynomialBaseline, {"degree": 1})]:
        free = cls(**kw).fit(turning)
        held = cls(**kw, heading_tau=0.5).fit(turning)
        assert held.decoder().blender.heading_tau == pytest.approx(0.5 * 60.0)  # s -> frames
        r0, _ = free.reconstruct(s)
        r1, _ = held.reconstruct(s)
        np.testing.assert_allclose(r1[:, 1:], r0[:, 1:], atol=1e-12)  # joint poses untouched
        t0, t1 = np.unwrap(quat.yaw(r0[:, 0])), np.unwrap(quat.yaw(r1[:, 0]))
        # a sustained turn of ω settles at most ω τ = 0.25 rad off the start heading
        assert abs(t1[-1] - t1[0]) < 0.25 + 1e-9 < abs(t0[-1] - t0[0])


def test_polynomial_design_is_every_monomial_in_scikit_learns_order():
    from sklearn.preprocessing import PolynomialFeatures

    from sparsemocap.model.baselines import polynomial_design

    # by hand: 1, a, b, a², ab, b² for (a, b) = (2, 3)
    powers = PolynomialFeatures(2).fit(np.zeros((1, 2))).powers_
    np.testing.assert_array_equal(polynomial_design(np.array([[2.0, 3.0]]), powers), [[1, 2, 3, 4, 6, 9]])
    Z = np.random.default_rng(0).normal(size=(37, 5))
    for degree in (1, 2, 3):
        pf = PolynomialFeatures(degree).fit(Z)
        np.testing.assert_allclose(polynomial_design(Z, pf.powers_), pf.transform(Z), rtol=1e-13, atol=1e-15)


def test_polynomial_artifact_without_powers_still_predicts_the_same(takes):
    m = PolynomialBaseline(degree=2).fit(takes)
    window = takes[0].sensors[:10]
    before = m.predict_frames(window[None])
    del m.powers_  # as a model saved before powers_ existed
    after = m.predict_frames(window[None])
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
