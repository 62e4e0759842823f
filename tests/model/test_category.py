import numpy as np

from sparsemocap.model.category import CategoryDetector, limb_variation, limb_variation_shares
from sparsemocap.motion import quat


def test_shares_from_gyro_and_from_orientations():
    F = 50
    gyro = np.zeros((F, 4, 3))
    gyro[:, 0, 0] = 1.0   # 1 rad/s
    gyro[:, 1, 1] = -3.0  # 3 rad/s
    gyro[:, 2, 2] = 0.0
    gyro[:, 3] = [0.0, 3.0, 4.0]  # |ω| = 5 rad/s
    np.testing.assert_allclose(limb_variation(gyro, 60.0), [1 / 60, 3 / 60, 0, 5 / 60])
    np.testing.assert_allclose(limb_variation_shares(gyro), [100 / 9, 300 / 9, 0, 500 / 9])
    # orientations turning at the same rates give the same variation
    t = np.arange(F) / 60.0
    ori = quat.from_axis_angle(np.array([1.0, 0, 0]), np.stack([1.0 * t, 3.0 * t, 0 * t, 5.0 * t], 1))
    np.testing.assert_allclose(limb_variation(ori, 60.0), [1 / 60, 3 / 60, 0, 5 / 60], atol=1e-12)
    np.testing.assert_allclose(limb_variation_shares(np.zeros((5, 4, 3))), 25.0)


def test_category_detector_and_stop():
    rng = np.random.default_rng(13)
    n, D = 40, 10
    wrists = rng.normal(size=(n, D, 4, 3)) * np.array([3, 3, 0.5, 0.5])[None, None, :, None]
    legs = rng.normal(size=(n, D, 4, 3)) * np.array([0.5, 0.5, 3, 3])[None, None, :, None]
    det = CategoryDetector(stop_ratio=0.2).fit(np.concatenate([wrists, legs]), np.repeat([0, 1], n))
    assert det.category_shares_[0, :2].sum() > 70 and det.category_shares_[1, 2:].sum() > 70
    assert det.predict(wrists[0]) == 0 and det.predict(legs[0]) == 1
    assert det.is_stopped(0.01 * legs[0]) and not det.is_stopped(legs[0])


def test_feature_category_vote_on_a_constructed_case():
    from sparsemocap.model.category import FeatureCategoryVote, knn_category_votes
    # category 0 at x = 0, 1, 2; category 1 at x = 10, 11; category 2 unused
    X = np.array([[0.0], [1.0], [2.0], [10.0], [11.0]])
    c = np.array([0, 0, 0, 1, 1])
    # query 9: nearest three are 10, 11 (cat 1) and 2 (cat 0); query 1.2: 1, 2, 0 (all cat 0)
    np.testing.assert_array_equal(knn_category_votes(np.array([[9.0], [1.2]]), X, c, 3, 3), [[1, 2, 0], [3, 0, 0]])
    vote = FeatureCategoryVote(n_neighbors=3, memory=2).fit(X, c, 3)
    assert vote.n_categories_ == 3
    # one window near cat 1 alone: 2 votes vs 1
    assert vote.predict(np.array([[9.0]])) == 1
    # with the window before it (1.2, all cat 0) the vote is 3 + 1 = 4 for cat 0 against 2
    np.testing.assert_array_equal(vote.votes(np.array([[1.2], [9.0]])), [4, 2, 0])
    assert vote.predict(np.array([[1.2], [9.0]])) == 0
    # only the last `memory` = 2 observations vote: a third, older one is forgotten
    np.testing.assert_array_equal(vote.votes(np.array([[11.0], [1.2], [9.0]])), [4, 2, 0])
    # a tie goes to the lower category index: k = 2 at x = 6 (2 -> cat 0 and 10 -> cat 1, equally far)
    assert FeatureCategoryVote(n_neighbors=2, memory=1).fit(X, c).predict(np.array([[6.0]])) == 0
