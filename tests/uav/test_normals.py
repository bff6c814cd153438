"""NormalStream: block draws handed out in the generator's own order."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.uav.normals import NormalStream


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=200), st.integers(0, 2**31),
       st.integers(1, 64))
def test_takes_equal_the_per_call_draws(sizes, seed, block):
    # the values (bits) of any sequence of takes are those of one standard_normal(k) per take
    stream = NormalStream(np.random.default_rng(seed), block=block)
    ref = np.random.default_rng(seed)
    for k in sizes:
        got = stream.take(k)
        want = ref.standard_normal(k)
        assert len(got) == k and all(type(v) is float for v in got)
        assert np.array(got).tobytes() == want.tobytes()


def test_a_take_larger_than_the_block():
    s = NormalStream(np.random.default_rng(3), block=4)
    a = s.take(3) + s.take(10) + s.take(1)
    assert np.array_equal(a, np.random.default_rng(3).standard_normal(14))
