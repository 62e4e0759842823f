"""Damaged model files: meta.json of the wrong shape or types is an ArtifactError naming field and file, on load."""

import json
import zipfile

import pytest

from sparsemocap.model import ArtifactError, KNNBaseline, ReconstructionModel, load_model, save_model
from sparsemocap.model.artifact import read_meta


@pytest.fixture(scope="module")
def saved(takes, tmp_path_factory):
    """A set of methods as `sparsemocap train` writes it (a dict tree, provenance with rate and sites)."""
    methods = {"ours": ReconstructionModel(start="uniform", emission="clip").fit(takes), "knn": KNNBaseline().fit(takes)}
    path = tmp_path_factory.mktemp("artifact") / "m.smc"
    prov = {"kind": "sparsemocap-methods", "skeleton": {}, "rate": 60.0, "sites": ["left_wrist", "right_ankle"]}
    return save_model(path, methods, provenance=prov)


def _rewrite(src, dst, edit):
    """Copy model file ``src`` to ``dst`` with ``meta.json`` replaced by ``edit(meta)``."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for n in zi.namelist():
            data = zi.read(n)
            if n == "meta.json":
                data = json.dumps(edit(json.loads(data)))
            zo.writestr(n, data)
    return dst


def _set(path, value):
    """An edit setting the entry at ``path`` (keys into the meta tree) to ``value``."""
    def edit(meta):
        node = meta
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return meta
    return edit


OURS = ("model", "__dict__", "ours")

DAMAGE = {
    "meta is a list": (lambda m: [m], r"'meta.json' must be a JSON object, got a list"),
    "version a string": (_set(("version",), "5"), r"version '5' \(a str, not an integer\), expected 1, 2, 3, 4 or 5"),
    "version a bool": (_set(("version",), True), r"version True \(a bool, not an integer\)"),
    "version a float": (_set(("version",), 5.0), r"version 5\.0 \(a float, not an integer\)"),
    "version from newer code": (_set(("version",), 6), r"version 6, expected 1, 2, 3, 4 or 5"),
    "provenance a list": (_set(("provenance",), []), r"'provenance' must be a JSON object, got a list"),
    "rate a word": (_set(("provenance", "rate"), "fast"), r"provenance\.rate must be a finite number of Hz > 0, got 'fast'"),
    "rate zero": (_set(("provenance", "rate"), 0), r"provenance\.rate must be .*got 0"),
    "sites a string": (_set(("provenance", "sites"), "left_wrist"), r"provenance\.sites: .*got 'left_wrist'"),
    "model a list": (_set(("model",), []), r"'model' in 'meta.json' must be an encoded model"),
}


@pytest.mark.parametrize("name", DAMAGE)
def test_damaged_meta_is_refused_by_read_meta_naming_the_field(saved, tmp_path, name):
    edit, match = DAMAGE[name]
    bad = _rewrite(saved, tmp_path / "bad.smc", edit)
    with pytest.raises(ArtifactError, match=match) as exc:
        read_meta(bad)
    assert str(exc.value).startswith(f"{bad}: ")
    with pytest.raises(ArtifactError, match=match):
        load_model(bad)


def test_a_bad_parameter_is_refused_on_load_by_the_estimators_own_validation(saved, tmp_path):
    bad = _rewrite(saved, tmp_path / "bad.smc", _set((*OURS, "params", "__dict__", "emission"), "bogus"))
    with pytest.raises(ArtifactError, match=r"bad.smc: model\.ours\.params: The 'emission' parameter of "
                                            r"ReconstructionModel must be a str among .* Got 'bogus' instead"):
        load_model(bad)


def test_a_bad_nested_parameter_names_its_place_in_the_tree(saved, tmp_path):
    bad = _rewrite(saved, tmp_path / "bad.smc", _set((*OURS, "state", "hmm_", "params", "__dict__", "emission"), 3))
    with pytest.raises(ArtifactError, match=r"model\.ours\.hmm_\.params: The 'emission' parameter of ClipHMM"):
        load_model(bad)


def test_an_empty_state_is_refused_on_load_not_as_not_fitted_later(saved, tmp_path):
    bad = _rewrite(saved, tmp_path / "bad.smc", _set((*OURS, "state"), {}))
    with pytest.raises(ArtifactError, match=r"model\.ours\.state must hold the fitted ReconstructionModel.*empty"):
        load_model(bad)


def test_a_folder_is_not_a_model_file(tmp_path):
    (tmp_path / "h2").mkdir()
    with pytest.raises(ArtifactError, match=r"h2: is a folder, not a model file"):
        read_meta(tmp_path / "h2")


def test_the_good_file_still_loads(saved):
    back = load_model(saved)
    assert set(back) == {"ours", "knn"} and back["ours"].emission == "clip"


def test_reconstruct_shows_one_line_for_a_damaged_model(saved, tmp_path, capsys):
    from sparsemocap.cli import main

    cases = {"is a folder": tmp_path / "h2",
             "provenance.rate": _rewrite(saved, tmp_path / "rate.smc", _set(("provenance", "rate"), "fast")),
             "model.ours.state": _rewrite(saved, tmp_path / "state.smc", _set((*OURS, "state"), {}))}
    cases["is a folder"].mkdir()
    for what, model in cases.items():
        rc = main(["reconstruct", "--model", str(model), "--motion", "02_02", "-o", str(tmp_path / "o.bvh")])
        err = capsys.readouterr().err.strip()
        assert rc != 0 and "Traceback" not in err and len(err.splitlines()) == 1, (what, err)
        assert str(model) in err and what in err
