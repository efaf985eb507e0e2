"""The category registry matches the published ids and colours, and the 24-D one-hot is exact."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from geoloc.world import categories as cat


def test_ids_and_names_match_the_published_color_map(published_examples):
    published = yaml.safe_load((published_examples.parent / "color_map.yaml").read_text())
    assert cat.NUM_CATEGORIES == 25
    for name, i in published["labels"].items():
        assert cat.category(name).id == i
        assert cat.category(i).name == name
        assert cat.category(i).color == tuple(published["color_map"][i])


def test_onehot_has_24_slots_and_folds_coastline_into_water():
    labels = np.arange(25)
    oh = cat.onehot(labels)
    assert oh.shape == (25, 24)
    assert np.all(oh.sum(1) == 1)
    assert np.array_equal(oh[cat.COASTLINE], oh[cat.WATER])
    others = [i for i in range(25) if i != cat.COASTLINE]
    assert len({int(np.argmax(oh[i])) for i in others}) == 24
    # slots follow id order, skipping coastline
    assert cat.onehot_slot(np.array([0, 4, 6, 24])).tolist() == [0, 4, 5, 23]


def test_bad_ids_are_reported():
    with pytest.raises(ValueError, match="0..24"):
        cat.onehot_slot(np.array([25]))
    with pytest.raises(KeyError, match="roads_highway"):
        cat.category("roads_highway")
