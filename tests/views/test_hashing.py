"""Identity-keyed random numbers: stable, uniform, independent per salt."""

from __future__ import annotations

import zlib

import numpy as np

from geoloc.views.hashing import hash_keys, hash_uniform, string_key


def test_keyed_uniforms_are_stable_uniform_and_independent():
    keys = hash_keys(7, np.arange(20000), 3)
    np.testing.assert_array_equal(keys, hash_keys(7, np.arange(20000), 3))
    assert len(np.unique(keys)) == keys.size
    a, b = hash_uniform(keys, 1), hash_uniform(keys, 2)
    assert a.min() >= 0.0 and a.max() < 1.0
    assert abs(a.mean() - 0.5) < 0.01 and abs(a.var() - 1 / 12) < 0.003
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.03
    assert np.histogram(a, bins=10, range=(0, 1))[0].min() > 1800  # 2000 expected per bin
    # Broadcasting keys against several salts gives the same draws as one salt at a time.
    many = hash_uniform(keys[None, :100], np.arange(5)[:, None])
    np.testing.assert_array_equal(many, np.stack([hash_uniform(keys[:100], s) for s in range(5)]))
    assert not np.array_equal(hash_keys(8, np.arange(10), 3), hash_keys(7, np.arange(10), 3))


def test_string_keys_do_not_depend_on_the_interpreter():
    assert string_key("way/123") == zlib.crc32(b"way/123") == 210856498  # CRC-32 of the UTF-8 bytes
