"""Weight resolution (explicit path, torch hub cache, download with integrity check) and every error."""
from __future__ import annotations

import dataclasses
import hashlib
import shutil
from pathlib import Path

import pytest
import torch

from tkc import registry
from tkc.errors import InputError
from tkc.testing import assert_says
from tkc_dino import weights as W
from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.specs import SPECS

VITS8 = SPECS["vits8"]


def md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def assert_same_weights(d: DinoDescriptor, path: Path) -> None:
    sd = torch.load(path, weights_only=True)
    got = d.vit.state_dict()
    assert set(got) == set(sd)
    for k in ("pos_embed", "blocks.11.mlp.fc2.weight", "blocks.9.attn.qkv.bias", "norm.bias"):
        assert torch.equal(got[k], sd[k]), k


def test_official_urls_and_names():
    assert VITS8.url == "https://dl.fbaipublicfiles.com/dino/dino_deitsmall8_pretrain/dino_deitsmall8_pretrain.pth"
    assert SPECS["vitb16"].url.endswith("/dino_vitbase16_pretrain/dino_vitbase16_pretrain.pth")
    assert [s.descriptor_name for s in SPECS.values()] == ["dino_vits8", "dino_vits16", "dino_vitb8", "dino_vitb16"]


def test_explicit_path_wins_and_loads_strictly(vits8_checkpoint, torch_home):
    d = DinoDescriptor(weights=str(vits8_checkpoint))
    assert d.weights_path == vits8_checkpoint
    assert_same_weights(d, vits8_checkpoint)
    assert not torch_home.exists()  # nothing downloaded or cached


def test_torch_hub_cache_is_used(vits8_checkpoint, torch_home):
    torch_home.mkdir(parents=True)
    shutil.copy(vits8_checkpoint, torch_home / "dino_deitsmall8_pretrain.pth")
    d = DinoDescriptor(url="file:///nonexistent/never-used.pth")
    assert d.weights_path == torch_home / "dino_deitsmall8_pretrain.pth"
    assert_same_weights(d, vits8_checkpoint)


def test_registry_builds_with_weights_option(vits8_checkpoint, torch_home):
    d = registry.build("descriptor", {"name": "dino", "weights": str(vits8_checkpoint), "layer": 11, "bin": False})
    assert d.name == "dino" and d.spec.model == "vits8" and d.layer == 11 and d.channels == 384


@pytest.mark.parametrize("preset, model", [("dino_vits8", "vits8"), ("dino_vits16", "vits16"), ("dino_vitb8", "vitb8"),
                                           ("dino_vitb16", "vitb16")])
def test_each_preset_is_the_one_dino_plugin_with_its_model(preset, model):
    """`descriptor=dino_vits16` keeps working as typed: a preset of `dino` with `model: vits16`."""
    from tkc_testing import compose

    node = compose([f"descriptor={preset}"])["descriptor"]
    assert node["name"] == "dino" and node["model"] == model and node["layer"] == 9
    assert compose(["descriptor=dino", f"descriptor.model={model}"])["descriptor"] == node


def test_an_unknown_model_is_one_sentence(vits8_checkpoint):
    from tkc.errors import ConfigError

    with pytest.raises(ConfigError, match="model"):
        registry.build("descriptor", {"name": "dino", "model": "vitl14", "weights": str(vits8_checkpoint)})


def test_download_into_cache_with_md5_check(vits8_checkpoint, torch_home, monkeypatch):
    # the downloaded file's MD5 must start with the spec's prefix: point it at our random file
    monkeypatch.setitem(SPECS, "vits8", dataclasses.replace(VITS8, md5_prefix=md5(vits8_checkpoint)[:6]))
    d = DinoDescriptor(url=vits8_checkpoint.as_uri())
    cached = torch_home / "dino_deitsmall8_pretrain.pth"
    assert d.weights_path == cached and cached.is_file()
    assert md5(cached) == md5(vits8_checkpoint)
    assert [p.name for p in torch_home.iterdir()] == [cached.name]  # no temporary file left
    assert_same_weights(d, vits8_checkpoint)


def test_download_with_wrong_checksum_is_refused_and_not_cached(vits8_checkpoint, torch_home):
    with pytest.raises(InputError) as e:
        DinoDescriptor(url=vits8_checkpoint.as_uri())
    assert_says(e, says=["not the official dino_deitsmall8_pretrain.pth", "(MD5 ", "expected 230cd5"])
    assert not any(torch_home.iterdir())


def test_offline_error_names_file_url_cache_override_and_alternative(torch_home):
    url = "file:///nonexistent/dino_deitsmall8_pretrain.pth"
    with pytest.raises(InputError) as e:
        DinoDescriptor(url=url)
    msg = str(e.value)
    for part in ("dino_deitsmall8_pretrain.pth", url, str(torch_home / "dino_deitsmall8_pretrain.pth"),
                 "descriptor.weights=", "descriptor=sift", "download failed"):
        assert part in msg, part
    assert not list(torch_home.glob("*"))


def test_offline_env_never_tries_the_network(torch_home, monkeypatch):
    monkeypatch.setenv("TKC_OFFLINE", "1")

    def boom(url, dst):  # the network boundary must not be reached
        raise AssertionError("download attempted")

    monkeypatch.setattr(W, "download", boom)
    with pytest.raises(InputError) as e:
        DinoDescriptor()
    msg = str(e.value)
    assert VITS8.url in msg and "TKC_OFFLINE" in msg and "descriptor=sift" in msg


def test_default_download_goes_to_the_official_url(torch_home, monkeypatch):
    seen = []

    def offline(url, dst):  # stands in for the network being unreachable
        seen.append((url, Path(dst).parent))
        raise OSError("Network is unreachable")

    monkeypatch.setattr(W, "download", offline)
    with pytest.raises(InputError, match="Network is unreachable"):
        DinoDescriptor()
    assert seen == [(VITS8.url, torch_home)]


def test_missing_explicit_path(tmp_path):
    with pytest.raises(InputError) as e:
        DinoDescriptor(weights=str(tmp_path / "nope.pth"))
    assert_says(e, key="descriptor.weights", says=["nope.pth", "does not exist", "dino_deitsmall8_pretrain.pth"])


def test_truncated_file(vits8_checkpoint, tmp_path):
    bad = tmp_path / "dino_deitsmall8_pretrain.pth"
    bad.write_bytes(vits8_checkpoint.read_bytes()[: 10_000_000])
    with pytest.raises(InputError) as e:
        DinoDescriptor(weights=str(bad))
    assert_says(e, says=["10000000 bytes", "not a readable PyTorch checkpoint", "probably truncated"])


def test_not_a_checkpoint(tmp_path):
    bad = tmp_path / "x.pth"
    bad.write_text("hello")
    with pytest.raises(InputError, match="not a readable PyTorch checkpoint"):
        DinoDescriptor(weights=str(bad))


def test_other_architecture_is_named(vits16_checkpoint):
    with pytest.raises(InputError) as e:
        DinoDescriptor(weights=str(vits16_checkpoint))
    msg = str(e.value)
    assert "does not match dino_vits8, ViT-S/8 (patch 8, embed 384, 12 blocks)" in msg
    assert "patch 16, embed 384, 12 blocks" in msg
    assert "patch_embed.proj.weight [384, 3, 16, 16] (expected [384, 3, 8, 8])" in msg
    assert "descriptor=dino_vits16" in msg


def test_missing_and_unexpected_keys_are_named(ref, tmp_path):
    sd = ref["state_dict"](8, 384, 12, 28, seed=0)
    del sd["blocks.11.norm2.weight"]
    sd["head.weight"] = torch.zeros(10, 384)
    path = tmp_path / "x.pth"
    torch.save(sd, path)
    with pytest.raises(InputError) as e:
        DinoDescriptor(weights=str(path))
    assert_says(e, says=["1 missing key(s) blocks.11.norm2.weight", "1 unexpected key(s) head.weight"])


def test_fewer_blocks_is_named(ref, tmp_path):
    path = tmp_path / "x.pth"
    torch.save(ref["state_dict"](8, 384, 6, 28, seed=0), path)
    with pytest.raises(InputError, match=r"holds a ViT with patch 8, embed 384, 6 blocks"):
        DinoDescriptor(weights=str(path))


@pytest.mark.parametrize("prefix", ["module.", "backbone.", "model."])
def test_prefixed_keys_load(vits8_checkpoint, tmp_path, prefix):
    """timm / DDP / DINO-teacher copies: same tensors, keys under a prefix (a projection head is ignored)."""
    sd = torch.load(vits8_checkpoint, weights_only=True)
    wrapped = {prefix + k: v for k, v in sd.items()}
    wrapped["head.mlp.0.weight"] = torch.zeros(4, 384)
    path = tmp_path / "prefixed.pth"
    torch.save({"teacher": wrapped} if prefix == "backbone." else wrapped, path)
    d = DinoDescriptor(weights=str(path))
    assert_same_weights(d, vits8_checkpoint)


def test_load_state_dict_returns_exact_official_keys(vits8_checkpoint):
    sd = W.load_state_dict(vits8_checkpoint, VITS8)
    assert len(sd) == 4 + 12 * 12 + 2
    assert sum(v.numel() for v in sd.values()) == pytest.approx(21.67e6, rel=0.01)
