"""The ``dino`` descriptor plugin: dense DINO ViT features as in Amir et al. (the paper's f^D);
``model`` picks the backbone (the options ``dino_vits8`` ... ``dino_vitb16`` are its presets)."""
from __future__ import annotations

from typing import Annotated, Literal, Sequence

import torch

from tkc.errors import ConfigError, InputError
from tkc.interfaces import DescriptorModel
from tkc.settings import Range, check_options, checked
from tkc.types import DenseDescriptors, Image
from tkc_dino.binning import LogBinnedDescriptors
from tkc_dino.preprocess import cell_centres, check_image, preprocess, resized_size
from tkc_dino.specs import SPECS, ViTSpec
from tkc_dino.vit import VisionTransformer
from tkc_dino.weights import load_state_dict, resolve

DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}
DEVICES = ("cpu", "cuda", "auto")


def pick_device(device: str) -> torch.device:
    """``cpu`` | ``cuda`` | ``cuda:N`` | ``auto`` -> a torch device; ConfigError if unusable."""
    d = str(device)
    if d == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if d == "cpu":
        return torch.device("cpu")
    if d == "cuda" or d.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise ConfigError(
                f"descriptor.device={d} but this torch ({torch.__version__}) sees no CUDA GPU; "
                "use descriptor.device=cpu (or auto), or install a CUDA build of torch"
            )
        return torch.device(d)
    raise ConfigError(f"descriptor.device must be one of {', '.join(DEVICES)}, got {d!r}")


class DinoDescriptor(DescriptorModel):
    """Dense DINO ViT descriptors, numerically the reference method's (Amir et al.).

    Args:
        model: backbone, ``vits8`` (ViT-S/8, the paper's), ``vits16``, ``vitb8`` or ``vitb16``.
        weights: checkpoint path; default: the torch hub cache, else the official download.
        stride: patch-embedding stride in px (the patch size divided by an integer; 4 in the paper).
        load_size: short side the image is resized to (LANCZOS) before the ViT; null = as is.
        layer: 0-based block whose facet is the descriptor.
        facet: ``key`` | ``query`` | ``value`` | ``token``.
        bin: log-binning (17 bins, 17*D channels).
        device: ``cpu`` | ``cuda`` | ``auto``.
        dtype: ``fp32`` | ``bf16`` | ``fp16`` compute precision (fp16 needs cuda); the returned
            descriptors are float32 either way.
        batch_size: most images per forward pass in :meth:`describe`.
        attention_subsample: 1 (default) = the exact model. n > 1: every block attends only to
            the keys/values of every n-th patch per grid axis (n = 2 at stride 4 puts them on
            ViT-S/8's native 8 px patch grid): about n^2 times less attention work, an
            approximation whose agreement with the exact descriptors ``tkc bench`` measures.
        url: download from this mirror of the official file instead of the official URL.

    ``describe`` returns per image a :class:`DenseDescriptors` with ``desc`` float32
    ``[C, h, w]`` on ``device`` (C = D, or 17*D binned), channels in the reference's order,
    and ``u``/``v`` the centres of the patches in pixels of the image passed in. Binned
    descriptors come as :class:`~tkc_dino.binning.LogBinnedDescriptors`, which keep the two
    D-channel levels and build the 17*D map only when ``desc`` is read.
    """

    @checked("descriptor")
    def __init__(
        self,
        model: Literal["vits8", "vits16", "vitb8", "vitb16"] = "vits8",
        weights: str | None = None,
        stride: Annotated[int, Range(ge=1, le=16)] = 4,
        load_size: Annotated[int, Range(ge=8, le=4096)] | None = 224,
        layer: Annotated[int, Range(ge=0, le=11)] = 9,
        facet: Literal["key", "query", "value", "token"] = "key",
        bin: bool = True,
        device: str = "cpu",
        dtype: Literal["fp32", "bf16", "fp16"] = "fp32",
        batch_size: Annotated[int, Range(ge=1)] = 4,
        attention_subsample: Annotated[int, Range(ge=1)] = 1,
        url: str | None = None,
    ) -> None:
        spec = SPECS[model]
        self._configure(spec, stride, load_size, layer, facet, bin, device, dtype, batch_size, attention_subsample)
        path = resolve(spec, weights, url=url)
        vit = VisionTransformer(spec)
        vit.load_state_dict(load_state_dict(path, spec), strict=True)
        self.weights_path = path
        self._set_model(vit)

    @classmethod
    def from_vit(cls, vit: VisionTransformer, **options: object) -> "DinoDescriptor":
        """A descriptor around an already built ViT (random weights in tests and benchmarks); the
        options are checked as the constructor's (its signature is their schema)."""
        options = check_options(cls, {k: v for k, v in options.items() if k not in ("weights", "url")}, "descriptor")
        self = cls.__new__(cls)
        self._configure(vit.spec, **options)  # type: ignore[arg-type]
        self.weights_path = None
        self._set_model(vit)
        return self

    def _configure(
        self,
        spec: ViTSpec,
        stride: int = 4,
        load_size: int | None = 224,
        layer: int = 9,
        facet: str = "key",
        bin: bool = True,
        device: str = "cpu",
        dtype: str = "fp32",
        batch_size: int = 4,
        attention_subsample: int = 1,
    ) -> None:
        """Options already checked against the constructor's signature; what depends on the model
        (the patch size, the depth) is checked here."""
        p = spec.patch_size
        if p % stride:
            raise ConfigError(f"descriptor.stride must divide the patch size {p} (e.g. {p // 2}), got {stride!r}")
        if load_size is not None and load_size < p:
            raise ConfigError(f"descriptor.load_size must be an integer >= {p} px or null, got {load_size!r}")
        if not 0 <= layer < spec.depth:
            raise ConfigError(f"descriptor.layer must be 0..{spec.depth - 1} (0-based block), got {layer!r}")
        dev = pick_device(device)
        if dtype == "fp16" and dev.type == "cpu":
            raise ConfigError("descriptor.dtype=fp16 is for cuda; on cpu use descriptor.dtype=bf16 (or fp32)")
        self.spec = spec
        self.stride, self.load_size, self.layer, self.facet, self.bin = stride, load_size, layer, facet, bool(bin)
        self.device, self.dtype, self.batch_size = dev, DTYPES[str(dtype)], batch_size
        self.attention_subsample = attention_subsample

    def _set_model(self, vit: VisionTransformer) -> None:
        self.vit = vit.eval().requires_grad_(False).to(device=self.device, dtype=self.dtype)

    @property
    def channels(self) -> int:
        """Descriptor length C."""
        return self.spec.embed_dim * (17 if self.bin else 1)

    def grid_for(self, height: int, width: int) -> tuple[int, int]:
        """Descriptor grid ``(h, w)`` for a source image of ``height x width`` px."""
        rh, rw = resized_size(height, width, self.load_size)
        return self.vit.grid(rh, rw, self.stride)

    @torch.no_grad()  # not inference_mode: callers may modify the returned tensors
    def describe(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        """Describe uint8 ``[H, W, 3]`` RGB images; images of equal size share a forward pass."""
        if isinstance(images, torch.Tensor) or (hasattr(images, "ndim") and getattr(images, "ndim") == 3):
            raise InputError("describe() takes a list of images; use describe_one(image) for a single image")
        imgs = [check_image(im, i) for i, im in enumerate(images)]
        out: list[DenseDescriptors | None] = [None] * len(imgs)
        by_size: dict[tuple[int, int], list[int]] = {}
        for i, im in enumerate(imgs):
            by_size.setdefault(im.shape[:2], []).append(i)
        for (h, w), idx in by_size.items():
            self._check_size(h, w)
            for s in range(0, len(idx), self.batch_size):
                chunk = idx[s : s + self.batch_size]
                for i, d in zip(chunk, self._describe_batch([imgs[i] for i in chunk])):
                    out[i] = d
        return out  # type: ignore[return-value]

    def _check_size(self, h: int, w: int) -> None:
        rh, rw = resized_size(h, w, self.load_size)
        p = self.spec.patch_size
        if rh < p or rw < p:
            raise InputError(
                f"a {h}x{w} px image becomes {rh}x{rw} px for the ViT, smaller than one {p}x{p} patch; "
                f"use larger images or set descriptor.load_size (e.g. 224)"
            )
        if (rh * rw) > 16_000_000:
            raise InputError(f"a {h}x{w} px image becomes {rh}x{rw} px for the ViT, too large; check the image")

    def _describe_batch(self, images: list[Image]) -> list[DenseDescriptors]:
        h, w = images[0].shape[:2]
        x = preprocess(images, self.load_size).to(device=self.device, dtype=self.dtype)
        rh, rw = x.shape[-2:]
        gh, gw = self.vit.grid(rh, rw, self.stride)
        f = self.vit.facet(x, self.layer, self.facet, self.stride, self.attention_subsample)
        if f.ndim == 4:  # [B, heads, T, hd] -> [B, T, hd*heads], channel d*heads + head
            f = f.permute(0, 2, 3, 1).flatten(2)
        f = f[:, 1:].float()  # drop CLS; binning and output in float32
        desc = f.transpose(1, 2).reshape(f.shape[0], -1, gh, gw)
        u, v = cell_centres((gh, gw), self.stride, self.spec.patch_size, (rh, rw), (h, w))
        if self.bin:  # factorised: the 17*D-channel map is built only if someone reads .desc
            return [LogBinnedDescriptors(desc[i].contiguous(), u, v, (h, w), images[i]) for i in range(len(images))]
        return [
            DenseDescriptors(desc=desc[i].contiguous(), u=u, v=v, image_size=(h, w), image=images[i])
            for i in range(len(images))
        ]

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.spec.title}, stride={self.stride}, load_size={self.load_size}, "
            f"layer={self.layer}, facet={self.facet}, bin={self.bin}, device={self.device}, "
            f"dtype={str(self.dtype).removeprefix('torch.')}, attention_subsample={self.attention_subsample}, "
            f"weights={self.weights_path})"
        )


__all__ = ["DinoDescriptor", "pick_device"]
