"""tkc_baselines.ncc: the normalised-patch descriptor (template matching with argmax)."""
import numpy as np
import pytest
import torch

from tkc import registry
from tkc.errors import ConfigError
from tkc_testing import blurred_texture, build_from_config


_texture, _build = blurred_texture, build_from_config


def test_ncc_descriptor_contract():
    d = _build("descriptor", ["descriptor=ncc"])
    img = _texture()
    (out,) = d.describe([img])
    assert out.desc.shape == (15 * 15, 30, 40) and out.image_size == (120, 160)
    assert torch.equal(out.u, torch.arange(40.0) * 4) and torch.equal(out.v, torch.arange(30.0) * 4)
    assert out.desc.norm(dim=0) == pytest.approx(torch.ones(30, 40), abs=1e-4)  # unit length
    assert out.desc.mean(dim=0).abs().max() < 1e-5  # mean-centred
    assert out.image is img or np.array_equal(out.image, img)
    flat = d.describe_one(np.full((120, 160, 3), 90, np.uint8))
    assert torch.isfinite(flat.desc).all()  # a textureless image gives no NaNs


def test_ncc_with_argmax_is_template_matching():
    d = _build("descriptor", ["descriptor=ncc"])
    c = _build("correspondence", ["correspondence=argmax"])
    goal = _texture()
    cur = np.roll(goal, shift=(8, -12), axis=(0, 1))  # content moves 12 px left, 8 px down
    kp = np.array([[60.0, 40.0], [100.0, 72.0]])
    m = c.match(d.describe_one(goal), d.describe_one(cur), kp)
    assert m.current_uv == pytest.approx(kp + [-12, 8])
    assert m.scores == pytest.approx([1.0, 1.0], abs=1e-4)


@pytest.mark.parametrize("opts, msg", [({"patch": 4}, "odd"), ({"patch": 1}, r"patch must be in \[3, 99\]"), ({"stride": 0}, "stride")])
def test_ncc_rejects_bad_options(opts, msg):
    with pytest.raises(ConfigError, match=msg):
        registry.build("descriptor", {"name": "ncc", **opts})
