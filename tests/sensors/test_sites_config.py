"""Sites in configs: names of the default sites (as ``dataset synth --sites``) or full mappings."""

import pytest

from sparsemocap.sensors.sites import DEFAULT_SITES, SensorSite, sites_from_config


def test_names_pick_default_sites_in_the_given_order():
    by_name = {s.name: s for s in DEFAULT_SITES}
    assert sites_from_config(["right_ankle", "left_wrist"]) == (by_name["right_ankle"], by_name["left_wrist"])


def test_names_and_mappings_mix():
    got = sites_from_config(["left_wrist", {"name": "hip", "bone": "root", "mounting": [1, 0, 0, 0], "offset": [0, 0.1, 0]}])
    assert got[0].name == "left_wrist"
    assert got[1] == SensorSite("hip", "root", (1.0, 0.0, 0.0, 0.0), (0.0, 0.1, 0.0))


def test_an_unknown_name_is_named_with_the_known_ones():
    with pytest.raises(ValueError, match=r"sensors.sites\[1\]: unknown site 'left_knee'; known: left_wrist, "
                                         r"right_wrist, left_ankle, right_ankle"):
        sites_from_config(["left_wrist", "left_knee"])


def test_a_bare_string_is_not_read_as_characters():
    with pytest.raises(ValueError, match=r"expected a list of site names.*got 'left_wrist'"):
        sites_from_config("left_wrist")


@pytest.mark.parametrize("entry, match", [
    (5, r"sensors.sites\[0\]: expected a site name or a mapping"),
    ({"name": "x"}, r"sensors.sites\[0\]: expected keys name, bone, mounting\?, offset\?; got \['name'\]"),
    ({"name": "x", "bone": "root", "offset": 5}, r"sensors.sites\[0\] \('x'\): .*offset 3 numbers"),
])
def test_malformed_entries_name_the_entry(entry, match):
    with pytest.raises(ValueError, match=match):
        sites_from_config([entry])
