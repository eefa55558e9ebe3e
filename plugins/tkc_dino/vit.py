"""tkc's own ViT, with the parameter names and maths of DINO's official ``vision_transformer.py``.

Pre-norm blocks ``x += attn(norm1(x)); x += mlp(norm2(x))``, LayerNorm eps 1e-6, qkv with bias,
exact (erf) GELU, attention scale ``head_dim**-0.5``, no dropout. The forward stops at the block
whose facet is asked for and never applies the final ``norm`` to a facet.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from tkc_dino.specs import ViTSpec

FACETS = ("query", "key", "value", "token")
LN_EPS = 1e-6


class Attention(nn.Module):
    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, kv_index: torch.Tensor | None = None) -> torch.Tensor:
        """``[B, T, D]`` -> ``[B, T, D]``, fused attention (scaled_dot_product_attention).

        ``kv_index`` ``[T']``: attend only to these tokens (keys and values of a subset; every
        token still queries). None: all tokens, the exact model.
        """
        b, t, d = x.shape
        hd = d // self.num_heads
        if kv_index is None:
            qkv = self.qkv(x).view(b, t, 3, self.num_heads, hd).permute(2, 0, 3, 1, 4)
            q, k, v = qkv[0], qkv[1], qkv[2]
        else:
            w, bias = self.qkv.weight, self.qkv.bias
            q = F.linear(x, w[:d], bias[:d]).view(b, t, self.num_heads, hd).transpose(1, 2)
            kv = F.linear(x[:, kv_index], w[d:], bias[d:]).view(b, -1, 2, self.num_heads, hd).permute(2, 0, 3, 1, 4)
            k, v = kv[0], kv[1]
        y = F.scaled_dot_product_attention(q, k, v)  # [B, heads, T, hd]
        return self.proj(y.transpose(1, 2).reshape(b, t, d))

    def facet(self, x: torch.Tensor, facet: str) -> torch.Tensor:
        """One of q, k, v of ``x`` ``[B, T, D]`` (already normed), unscaled, ``[B, heads, T, hd]``.

        Only the rows of ``qkv`` that the facet needs are computed.
        """
        b, t, d = x.shape
        i = FACETS.index(facet)
        w = self.qkv.weight[i * d : (i + 1) * d]
        bias = self.qkv.bias[i * d : (i + 1) * d]
        return F.linear(x, w, bias).view(b, t, self.num_heads, d // self.num_heads).transpose(1, 2)


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()  # exact erf form, as in DINO
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Block(nn.Module):
    def __init__(self, dim: int, num_heads: int, mlp_ratio: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=LN_EPS)
        self.attn = Attention(dim, num_heads)
        self.norm2 = nn.LayerNorm(dim, eps=LN_EPS)
        self.mlp = Mlp(dim, dim * mlp_ratio)

    def forward(self, x: torch.Tensor, kv_index: torch.Tensor | None = None) -> torch.Tensor:
        x = x + self.attn(self.norm1(x), kv_index)
        return x + self.mlp(self.norm2(x))


class PatchEmbed(nn.Module):
    def __init__(self, patch_size: int, dim: int) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.proj = nn.Conv2d(3, dim, kernel_size=patch_size, stride=patch_size)


class VisionTransformer(nn.Module):
    """DINO's ViT backbone (no head). State-dict keys equal the official checkpoints'.

    Args:
        spec: architecture (patch size, width, depth, heads, training resolution).
    """

    def __init__(self, spec: ViTSpec) -> None:
        super().__init__()
        self.spec = spec
        d = spec.embed_dim
        self.patch_embed = PatchEmbed(spec.patch_size, d)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, d))
        self.pos_embed = nn.Parameter(torch.zeros(1, spec.grid_size**2 + 1, d))
        self.blocks = nn.ModuleList(Block(d, spec.num_heads, spec.mlp_ratio) for _ in range(spec.depth))
        self.norm = nn.LayerNorm(d, eps=LN_EPS)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.trunc_normal_(self.cls_token, std=0.02)
        self._pos_cache: dict[tuple[int, int, int, torch.dtype, torch.device], torch.Tensor] = {}

    def _load_from_state_dict(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003
        self._pos_cache.clear()
        return super()._load_from_state_dict(*args, **kwargs)

    def grid(self, height: int, width: int, stride: int) -> tuple[int, int]:
        """Patch grid ``(h, w)`` of a ``height x width`` input at ``stride`` (px)."""
        p = self.spec.patch_size
        return 1 + (height - p) // stride, 1 + (width - p) // stride

    def pos_embedding(self, height: int, width: int, stride: int) -> torch.Tensor:
        """Positional embedding ``[1, 1 + h*w, D]`` for an input of ``height x width`` px.

        The reference's interpolation: bicubic with ``scale_factor = (n + 0.1) / N`` and
        ``recompute_scale_factor=False`` (not ``size=``); unchanged for the trained grid of a
        square input. Computed in float32 from the stored parameter, cached per size.
        """
        pe = self.pos_embed
        key = (height, width, stride, pe.dtype, pe.device)
        hit = self._pos_cache.get(key)
        if hit is not None and not torch.is_grad_enabled():
            return hit
        gh, gw = self.grid(height, width, stride)
        n_trained = pe.shape[1] - 1
        if gh * gw == n_trained and height == width:
            out = pe
        else:
            side = int(math.sqrt(n_trained))
            dim = pe.shape[-1]
            patch = pe[:, 1:].float().reshape(1, side, side, dim).permute(0, 3, 1, 2)
            patch = F.interpolate(
                patch,
                scale_factor=((gh + 0.1) / math.sqrt(n_trained), (gw + 0.1) / math.sqrt(n_trained)),
                mode="bicubic",
                align_corners=False,
                recompute_scale_factor=False,
            )
            patch = patch.permute(0, 2, 3, 1).reshape(1, -1, dim).to(pe.dtype)
            out = torch.cat((pe[:, :1], patch), dim=1)
        if not torch.is_grad_enabled():
            self._pos_cache[key] = out
        return out

    def tokens(self, x: torch.Tensor, stride: int) -> torch.Tensor:
        """Normalised images ``[B, 3, H, W]`` -> tokens ``[B, 1 + h*w, D]`` (CLS first)."""
        pe = self.patch_embed.proj
        t = F.conv2d(x, pe.weight, pe.bias, stride=stride).flatten(2).transpose(1, 2)
        t = torch.cat((self.cls_token.expand(t.shape[0], -1, -1), t), dim=1)
        return t + self.pos_embedding(x.shape[-2], x.shape[-1], stride)

    def kv_index(self, height: int, width: int, stride: int, subsample: int) -> torch.Tensor | None:
        """Tokens attention reads keys/values from when ``subsample`` > 1: CLS and every
        ``subsample``-th patch along each grid axis (``[T']`` long); None for 1 (all tokens)."""
        if subsample == 1:
            return None
        gh, gw = self.grid(height, width, stride)
        cells = torch.arange(gh * gw).view(gh, gw)[::subsample, ::subsample].flatten() + 1
        return torch.cat((torch.zeros(1, dtype=torch.long), cells)).to(self.pos_embed.device)

    def facet(self, x: torch.Tensor, layer: int, facet: str, stride: int, attention_subsample: int = 1) -> torch.Tensor:
        """Facet of block ``layer`` (0-based) for images ``[B, 3, H, W]``; CLS included.

        ``attention_subsample`` > 1 makes every block attend only to the keys/values of every
        n-th patch along each axis (plus CLS): about n^2 times less attention work, an
        approximation; 1 is the exact model.

        Returns:
            ``[B, heads, T, hd]`` for query/key/value (``qkv(norm1(x))`` with bias, unscaled),
            ``[B, T, D]`` for token (the block's output, no final norm). Blocks after
            ``layer`` are not run.
        """
        if facet not in FACETS:
            raise ValueError(f"facet must be one of {FACETS}, got {facet!r}")
        if not 0 <= layer < len(self.blocks):
            raise ValueError(f"layer must be in 0..{len(self.blocks) - 1}, got {layer}")
        kv = self.kv_index(x.shape[-2], x.shape[-1], stride, attention_subsample)
        t = self.tokens(x, stride)
        for blk in self.blocks[:layer]:
            t = blk(t, kv)
        last = self.blocks[layer]
        if facet == "token":
            return last(t, kv)
        return last.attn.facet(last.norm1(t), facet)

    def forward(self, x: torch.Tensor, stride: int | None = None) -> torch.Tensor:
        """Full backbone: the normed CLS token ``[B, D]``, as DINO's ``forward``."""
        t = self.tokens(x, stride or self.spec.patch_size)
        for blk in self.blocks:
            t = blk(t)
        return self.norm(t)[:, 0]
