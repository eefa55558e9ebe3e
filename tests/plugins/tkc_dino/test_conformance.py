"""tkc.testing's descriptor conformance on the DINO descriptor (a tiny random-weight ViT, exact and
log-binned): torch tensors, u/v in pixels, a known shift recovered, batch independence."""
from __future__ import annotations

import pytest

from tkc import testing


@pytest.mark.parametrize("options", [{"bin": False}, {"bin": True}], ids=["plain", "binned"])
def test_dino_descriptor_conforms(make, options):
    testing.check_descriptor(make(**options))
