"""fixed: no genes, the same body for everyone."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from coevo.encoders import FixedConfig, FixedEncoder


def test_no_genes_default_ant_body():
    enc = FixedEncoder()
    assert enc.n_genes == 0
    g = enc.initial_genes(np.random.default_rng(0), 7)
    assert g.shape == (7, 0)
    m = enc.decode(g)
    expected = [0.2 * math.sqrt(2), 0.08, 0.4 * math.sqrt(2), 0.08] * 4
    np.testing.assert_allclose(m, np.tile(expected, (7, 1)))


def test_configured_body_and_encode_gives_no_genes():
    body = tuple(0.2 + 0.01 * i if i % 2 == 0 else 0.08 + 0.005 * i for i in range(16))  # inside the bounds
    enc = FixedEncoder(FixedConfig(body=body))
    m = enc.decode(np.zeros((3, 0)))
    np.testing.assert_array_equal(m, np.tile(body, (3, 1)))
    assert enc.encode(np.ones((3, 16))).shape == (3, 0)
    m[0, 0] = 99.0  # the decoded array is the caller's; the body stays fixed
    assert enc.decode(np.zeros((1, 0)))[0, 0] == body[0]


def test_a_body_outside_the_bounds_is_refused():
    body = (0.3, 0.1) * 8
    FixedEncoder(FixedConfig(body=body))
    with pytest.raises(ValueError, match=r"value 1 \(front_left_upper_width\) = 0.25 m is outside"):
        FixedEncoder(FixedConfig(body=(0.3, 0.25) + (0.3, 0.1) * 7))
    with pytest.raises(ValueError, match="outside the morphology bounds"):
        FixedEncoder(FixedConfig(body=body), lower=np.full(16, 0.2), upper=np.full(16, 0.4))


def test_body_validation():
    with pytest.raises(ValidationError):
        FixedConfig(body=(0.2,) * 15)
    with pytest.raises(ValidationError):
        FixedConfig(body=(0.2,) * 15 + (-0.1,))
    with pytest.raises(ValueError):
        FixedEncoder().decode(np.zeros((2, 1)))  # it takes no genes
