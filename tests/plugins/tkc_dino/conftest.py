"""Fixtures for tkc_dino: checkpoints in the official DINO key layout with random weights, and an
independent, straightforward implementation of the reference method's maths (Amir et al. on
DINO's ViT) written directly on the state dict: manual softmax attention, all blocks run with the
facet captured on the way, the reference's interpolation call, Python-loop log-binning."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from PIL import Image as PILImage


def official_state_dict(patch: int, dim: int, depth: int, grid: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random weights in the flat key layout of dino_deitsmall8_pretrain.pth (and its siblings).

    Scales are chosen so attention is far from uniform and LayerNorm affine terms matter.
    """
    g = torch.Generator().manual_seed(seed)

    def r(*shape: int, std: float = 0.02, mean: float = 0.0) -> torch.Tensor:
        return torch.randn(*shape, generator=g) * std + mean

    hid = 4 * dim
    sd = {
        "cls_token": r(1, 1, dim, std=0.5),
        "pos_embed": r(1, grid * grid + 1, dim, std=0.5),
        "patch_embed.proj.weight": r(dim, 3, patch, patch, std=0.1),
        "patch_embed.proj.bias": r(dim, std=0.1),
    }
    for i in range(depth):
        b = f"blocks.{i}."
        sd[b + "norm1.weight"] = r(dim, std=0.1, mean=1.0)
        sd[b + "norm1.bias"] = r(dim, std=0.1)
        sd[b + "attn.qkv.weight"] = r(3 * dim, dim, std=1.5 / math.sqrt(dim))
        sd[b + "attn.qkv.bias"] = r(3 * dim, std=0.2)
        sd[b + "attn.proj.weight"] = r(dim, dim, std=1.0 / math.sqrt(dim))
        sd[b + "attn.proj.bias"] = r(dim, std=0.05)
        sd[b + "norm2.weight"] = r(dim, std=0.1, mean=1.0)
        sd[b + "norm2.bias"] = r(dim, std=0.1)
        sd[b + "mlp.fc1.weight"] = r(hid, dim, std=1.0 / math.sqrt(dim))
        sd[b + "mlp.fc1.bias"] = r(hid, std=0.05)
        sd[b + "mlp.fc2.weight"] = r(dim, hid, std=1.0 / math.sqrt(hid))
        sd[b + "mlp.fc2.bias"] = r(dim, std=0.05)
    sd["norm.weight"] = r(dim, std=0.1, mean=1.0)
    sd["norm.bias"] = r(dim, std=0.1)
    return sd


# ---------------------------------------------------------------- the reference maths, by hand
def ref_preprocess(image: np.ndarray, load_size: int | None) -> torch.Tensor:
    """PIL resize of the short side (torchvision.transforms.Resize(int) semantics), ToTensor, Normalize."""
    pil = PILImage.fromarray(image)
    if load_size is not None:
        w, h = pil.size
        if w <= h:
            size = (load_size, int(load_size * h / w))
        else:
            size = (int(load_size * w / h), load_size)
        if size != (w, h):
            pil = pil.resize(size, PILImage.LANCZOS)
    x = torch.from_numpy(np.array(pil)).permute(2, 0, 1).contiguous().float().div(255)
    mean = torch.tensor([0.485, 0.456, 0.406])
    std = torch.tensor([0.229, 0.224, 0.225])
    return ((x - mean[:, None, None]) / std[:, None, None])[None]


def ref_pos_encoding(sd: dict, npatch: int, w: int, h: int, patch: int, stride: int) -> torch.Tensor:
    """The reference's interpolate_pos_encoding (``w``, ``h`` = dims 2 and 3 of the input, as DINO names them)."""
    pos = sd["pos_embed"]
    n = pos.shape[1] - 1
    if npatch == n and w == h:
        return pos
    cls_pos, patch_pos = pos[:, 0], pos[:, 1:]
    dim = pos.shape[-1]
    w0 = 1 + (w - patch) // stride
    h0 = 1 + (h - patch) // stride
    assert w0 * h0 == npatch
    w0, h0 = w0 + 0.1, h0 + 0.1
    patch_pos = F.interpolate(
        patch_pos.reshape(1, int(math.sqrt(n)), int(math.sqrt(n)), dim).permute(0, 3, 1, 2),
        scale_factor=(w0 / math.sqrt(n), h0 / math.sqrt(n)),
        mode="bicubic",
        align_corners=False,
        recompute_scale_factor=False,
    )
    assert int(w0) == patch_pos.shape[-2] and int(h0) == patch_pos.shape[-1]
    patch_pos = patch_pos.permute(0, 2, 3, 1).view(1, -1, dim)
    return torch.cat((cls_pos.unsqueeze(0), patch_pos), dim=1)


def _ln(x: torch.Tensor, sd: dict, key: str) -> torch.Tensor:
    mu = x.mean(-1, keepdim=True)
    var = ((x - mu) ** 2).mean(-1, keepdim=True)
    return (x - mu) / torch.sqrt(var + 1e-6) * sd[key + ".weight"] + sd[key + ".bias"]


def ref_facet(sd: dict, x: torch.Tensor, heads: int, stride: int, layer: int, facet: str,
              kv_keep: torch.Tensor | None = None) -> torch.Tensor:
    """Run ALL blocks (as the reference's hooked forward does) and capture the facet of ``layer``.

    ``kv_keep``: bool ``[T]``, attend only to these tokens' keys/values (tkc's approximate
    ``attention_subsample``; None = the reference). Returns ``[B, heads, T, hd]`` for q/k/v and
    ``[B, T, D]`` for token, CLS included.
    """
    patch = sd["patch_embed.proj.weight"].shape[-1]
    b, _, w, h = x.shape
    t = F.conv2d(x, sd["patch_embed.proj.weight"], sd["patch_embed.proj.bias"], stride=stride)
    t = t.flatten(2).transpose(1, 2)
    t = torch.cat((sd["cls_token"].expand(b, -1, -1), t), dim=1)
    t = t + ref_pos_encoding(sd, t.shape[1] - 1, w, h, patch, stride)
    depth = len({k.split(".")[1] for k in sd if k.startswith("blocks.")})
    captured = None
    for i in range(depth):
        p = f"blocks.{i}."
        n, c = t.shape[1], t.shape[2]
        y = _ln(t, sd, p + "norm1")
        qkv = y @ sd[p + "attn.qkv.weight"].T + sd[p + "attn.qkv.bias"]
        qkv = qkv.reshape(b, n, 3, heads, c // heads).permute(2, 0, 3, 1, 4)
        if i == layer and facet != "token":
            captured = qkv[["query", "key", "value"].index(facet)]
        q, k, v = qkv[0], qkv[1], qkv[2]
        if kv_keep is not None:
            k, v = k[:, :, kv_keep], v[:, :, kv_keep]
        attn = ((q @ k.transpose(-2, -1)) * (c // heads) ** -0.5).softmax(dim=-1)
        a = (attn @ v).transpose(1, 2).reshape(b, n, c)
        t = t + (a @ sd[p + "attn.proj.weight"].T + sd[p + "attn.proj.bias"])
        y = _ln(t, sd, p + "norm2")
        hid = F.gelu(y @ sd[p + "mlp.fc1.weight"].T + sd[p + "mlp.fc1.bias"])
        t = t + (hid @ sd[p + "mlp.fc2.weight"].T + sd[p + "mlp.fc2.bias"])
        if i == layer and facet == "token":
            captured = t.clone()
    _ = _ln(t, sd, "norm")  # the model output; never part of a facet
    return captured


def ref_log_bin(x: torch.Tensor, num_patches: tuple[int, int], hierarchy: int = 2) -> torch.Tensor:
    """The reference's log-binning, Python loop over cells. ``x`` ``[B, h, t, d]`` -> ``[B, 1, t, 17*h*d]``."""
    b = x.shape[0]
    num_bins = 1 + 8 * hierarchy
    bin_x = x.permute(0, 2, 3, 1).flatten(start_dim=-2, end_dim=-1).permute(0, 2, 1)
    bin_x = bin_x.reshape(b, bin_x.shape[1], num_patches[0], num_patches[1])
    sub = bin_x.shape[1]
    pools = []
    for k in range(hierarchy):
        win = 3**k
        pools.append(torch.nn.AvgPool2d(win, stride=1, padding=win // 2, count_include_pad=False)(bin_x))
    out = torch.zeros((b, sub * num_bins, num_patches[0], num_patches[1]))
    for y in range(num_patches[0]):
        for xx in range(num_patches[1]):
            part = 0
            for k in range(hierarchy):
                ks = 3**k
                for i in range(y - ks, y + ks + 1, ks):
                    for j in range(xx - ks, xx + ks + 1, ks):
                        if i == y and j == xx and k != 0:
                            continue
                        ii = max(0, min(i, num_patches[0] - 1))
                        jj = max(0, min(j, num_patches[1] - 1))
                        out[:, part * sub : (part + 1) * sub, y, xx] = pools[k][:, :, ii, jj]
                        part += 1
    return out.flatten(start_dim=-2, end_dim=-1).permute(0, 2, 1).unsqueeze(dim=1)


def ref_descriptors(
    sd: dict, image: np.ndarray, heads: int, stride: int, layer: int, facet: str, bin: bool, load_size: int | None,
    subsample: int = 1,
) -> tuple[torch.Tensor, tuple[int, int], tuple[int, int]]:
    """Reference descriptors ``[t, C]`` (row = patch index iy*w + ix), the grid, and the resized size.

    ``subsample`` > 1: attention reads keys/values only from CLS and the patches whose grid row
    and column are multiples of it (tkc's approximate ``attention_subsample``).
    """
    x = ref_preprocess(image, load_size)
    patch = sd["patch_embed.proj.weight"].shape[-1]
    grid = (1 + (x.shape[2] - patch) // stride, 1 + (x.shape[3] - patch) // stride)
    keep = None
    if subsample > 1:
        iy, ix = np.divmod(np.arange(grid[0] * grid[1]), grid[1])
        keep = torch.from_numpy(np.concatenate([[True], (iy % subsample == 0) & (ix % subsample == 0)]))
    f = ref_facet(sd, x, heads, stride, layer, facet, keep)
    if facet == "token":
        f = f.unsqueeze(1)
    f = f[:, :, 1:, :]
    if bin:
        desc = ref_log_bin(f, grid)
    else:
        desc = f.permute(0, 2, 3, 1).flatten(start_dim=-2, end_dim=-1).unsqueeze(dim=1)
    return desc[0, 0], grid, (x.shape[2], x.shape[3])


@pytest.fixture
def ref():
    """The reference functions, for tests."""
    return {
        "descriptors": ref_descriptors,
        "preprocess": ref_preprocess,
        "state_dict": official_state_dict,
    }


@pytest.fixture
def make(ref):
    """``make(**options)``: a DinoDescriptor around a tiny ViT (patch 8, embed 48, 4 blocks, 3 heads,
    trained on 64x64) with fixed random weights in the official layout; layer 3 unless given."""
    from tkc_dino.descriptor import DinoDescriptor
    from tkc_dino.specs import ViTSpec
    from tkc_dino.vit import VisionTransformer

    tiny = ViTSpec("tiny8", "ViT-tiny/8", 8, 48, 4, 3, "tiny8.pth", "", img_size=64)

    def _make(**options) -> DinoDescriptor:
        vit = VisionTransformer(tiny)
        vit.load_state_dict(official_state_dict(8, 48, 4, 8, seed=0), strict=True)
        options.setdefault("layer", 3)
        return DinoDescriptor.from_vit(vit, **options)

    return _make


@pytest.fixture
def torch_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty TORCH_HOME; returns its hub/checkpoints folder."""
    home = tmp_path / "torch_home"
    monkeypatch.setenv("TORCH_HOME", str(home))
    monkeypatch.delenv("TKC_OFFLINE", raising=False)
    assert Path(torch.hub.get_dir()) == home / "hub"
    return home / "hub" / "checkpoints"


def sensor_like(h: int = 240, w: int = 320, seed: int = 0) -> np.ndarray:
    """A smooth random RGB image with some structure (uint8 [h, w, 3])."""
    rng = np.random.default_rng(seed)
    small = rng.uniform(0, 255, size=(h // 8 + 1, w // 8 + 1, 3)).astype(np.uint8)
    img = np.asarray(PILImage.fromarray(small).resize((w, h), PILImage.BICUBIC))
    noise = rng.normal(0, 6, size=img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


@pytest.fixture
def image():
    return sensor_like


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: takes more than ~10 s on a 2-core CPU")


@pytest.fixture(scope="session")
def vits8_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A ViT-S/8 checkpoint in the official layout with random weights, saved as DINO saves it."""
    path = tmp_path_factory.mktemp("ckpt") / "dino_deitsmall8_pretrain.pth"
    torch.save(official_state_dict(8, 384, 12, 28, seed=3), path)
    return path


@pytest.fixture(scope="session")
def vits16_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ckpt16") / "dino_deitsmall16_pretrain.pth"
    torch.save(official_state_dict(16, 384, 12, 14, seed=4), path)
    return path
