"""The estimator contract over every stage: init stores only params, fit leaves them, refit is identical."""

import numpy as np
import pytest
import scipy.sparse as sp
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from sparsemocap.model import (ActionGraph, CategoryDetector, ClipHMM, ClipKMeans, ClusterLDA, KNNBaseline,
                               LDABaseline, PCABaseline, PolynomialBaseline, ReconstructionModel, SensorPCA)
from sparsemocap.model.category import FeatureCategoryVote
from sparsemocap.model.clips import Clips, make_clips


@pytest.fixture(scope="module")
def cases(takes):
    clips = make_clips(takes, 10)
    feats = SensorPCA().fit_transform(clips.sensors)
    km = ClipKMeans(4).fit(feats)
    labels = km.labels_
    graph = ActionGraph().fit(clips)
    disc = ClusterLDA().fit(feats, labels).discriminant(feats[graph.nodes_])
    templates = feats[graph.nodes_][:, None]
    return [
        (SensorPCA(variance=0.9), (clips.sensors,)),
        (ClipKMeans(n_clusters=4), (feats,)),
        (ClusterLDA(shrinkage=0.01), (feats, labels)),
        (ActionGraph(threshold=0.3), (clips,)),
        (ClipHMM(start="uniform"), (graph.dist_, disc)),
        (ClipHMM(emission="feature", feature_scale=0.5), (graph.dist_, disc, None, None, templates, km.cluster_centers_)),
        (CategoryDetector(), (clips.sensors[..., 3:], clips.category)),
        (FeatureCategoryVote(n_neighbors=3), (feats, clips.category)),
        (ReconstructionModel(n_clusters=4), (takes,)),
        (ReconstructionModel(n_clusters=4, emission="feature", feature_history=1, category_source="features",
                             category_bonus=1.0), (takes,)),
        (KNNBaseline(k=2), (takes,)),
        (PCABaseline(), (takes,)),
        (LDABaseline(n_clusters=4), (takes,)),
        (PolynomialBaseline(degree=1), (takes,)),
    ]


def _fitted_state(est):
    return {k: v for k, v in vars(est).items() if k.endswith("_") and not k.startswith("_")}


def _same(a, b):
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    if sp.issparse(a):
        return (a != b).nnz == 0 and a.shape == b.shape
    if isinstance(a, Clips):
        return all(_same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    if hasattr(a, "get_params"):
        sa, sb = _fitted_state(a), _fitted_state(b)
        return sa.keys() == sb.keys() and all(_same(sa[k], sb[k]) for k in sa)
    return a == b


def test_contract(cases):
    for est, args in cases:
        name = type(est).__name__
        params = est.get_params()
        assert set(vars(est)) == set(params), f"{name}: __init__ sets more than its parameters"
        est2 = clone(est)
        assert est.fit(*args) is est, f"{name}: fit must return self"
        assert est.get_params() == params, f"{name}: fit changed a parameter"
        assert _fitted_state(est), f"{name}: no fitted attributes"
        est2.fit(*args)
        s1, s2 = _fitted_state(est), _fitted_state(est2)
        assert s1.keys() == s2.keys()
        for k in s1:
            assert _same(s1[k], s2[k]), f"{name}: refit gives a different {k}"


@pytest.mark.parametrize("est, method, arg", [
    (SensorPCA(), "transform", np.zeros((1, 10, 2, 6))),
    (ClipKMeans(), "predict", np.zeros((1, 3))),
    (ClusterLDA(), "predict", np.zeros((1, 3))),
    (ClipHMM(), "log_likelihood", 0),
    (ReconstructionModel(), "reconstruct", np.zeros((30, 2, 6))),
    (KNNBaseline(), "select", np.zeros((1, 10, 2, 6))),
])
def test_unfitted_estimators_refuse(est, method, arg):
    with pytest.raises(NotFittedError, match="is not fitted yet"):
        getattr(est, method)(arg)


def test_parameter_messages_follow_one_template():
    with pytest.raises(ValueError, match=r"The 'n_clusters' parameter of ClipKMeans must be an int in the range \[1, inf\). Got 0 instead."):
        ClipKMeans(n_clusters=0).fit(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"The 'start' parameter of ClipHMM must be a str among"):
        ClipHMM(start="middle").fit(sp.csr_matrix((2, 2)), np.zeros((2, 2)))


def test_transform_refuses_other_feature_shape(takes):
    clips = make_clips(takes, 10)
    pca = SensorPCA().fit(clips.sensors)
    with pytest.raises(ValueError, match=r"feature shape \(8, 2, 6\), but SensorPCA was fitted with feature shape \(10, 2, 6\)"):
        pca.transform(clips.sensors[:, :8])
