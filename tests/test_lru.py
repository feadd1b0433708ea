"""The LRU cache behind the env's built scenes and SPTM's waypoint followers."""

import pytest

from memnav.lru import LRU


def test_lru_drops_the_least_recently_used_and_get_counts_as_use():
    cache = LRU(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # now b is the least recently used
    cache.put("c", 3)
    assert "b" not in cache and cache.get("a") == 1 and cache.get("c") == 3
    cache.put("a", 10)  # a re-put replaces, keeps the size
    assert len(cache) == 2 and cache.get("a") == 10
    assert cache.get("missing") is None


def test_lru_of_capacity_zero_keeps_nothing_and_a_negative_one_is_refused():
    cache = LRU(0)
    cache.put("a", 1)
    assert len(cache) == 0 and cache.get("a") is None
    with pytest.raises(ValueError, match="capacity"):
        LRU(-1)
