"""Finding, downloading and strictly loading DINO checkpoints.

Resolution order: an explicit path (``descriptor.weights=PATH``); else the torch hub cache
``<torch.hub.get_dir()>/checkpoints/<official file name>``; else a download from the official
URL (or a mirror) into that cache, checked against the official file's MD5 prefix and loaded
strictly before it is moved into place.
"""
from __future__ import annotations

import hashlib
import os
import re
import sys
import urllib.error
from pathlib import Path
from typing import Callable, Mapping

import torch

from tkc.errors import InputError
from tkc.fsutil import atomic_path, one_line
from tkc_dino.specs import SPECS, ViTSpec

#: set to 1 to never attempt a download (CI, air-gapped machines).
OFFLINE_ENV = "TKC_OFFLINE"


def cache_path(spec: ViTSpec) -> Path:
    """Where torch hub keeps the official file: ``$TORCH_HOME/hub/checkpoints/<file>``."""
    return Path(torch.hub.get_dir()) / "checkpoints" / spec.file_name


def md5_of(path: Path) -> str:
    h = hashlib.md5()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def download(url: str, dst: Path) -> None:
    """The network boundary: fetch ``url`` to ``dst`` (torch hub's downloader; file:// works)."""
    torch.hub.download_url_to_file(url, str(dst), progress=sys.stderr.isatty())


def _missing_message(spec: ViTSpec, url: str, reason: str) -> str:
    return (
        f"the {spec.descriptor_name} weights {spec.file_name} are not available ({reason}); "
        f"download {url} on a machine with internet and copy it to {cache_path(spec)}, "
        f"or pass descriptor.weights=/path/to/{spec.file_name}, "
        "or use an offline descriptor such as descriptor=sift"
    )


def _cache_message(spec: ViTSpec, folder: Path, e: OSError) -> str:
    return (f"the torch hub cache folder {str(folder)!r} cannot be used ({e.strerror or type(e).__name__}; it is "
            f"$TORCH_HOME/hub/checkpoints); set TORCH_HOME to a writable folder, or pass "
            f"descriptor.weights=/path/to/{spec.file_name}")


def resolve(
    spec: ViTSpec,
    weights: str | os.PathLike | None = None,
    url: str | None = None,
    fetch: Callable[[str, Path], None] | None = None,
) -> Path:
    """Path of a checkpoint for ``spec``, downloading it into the cache if needed.

    Args:
        spec: the backbone.
        weights: explicit checkpoint path; wins over everything else.
        url: download from here instead of the official URL (a mirror of the same file).
        fetch: downloader ``(url, dst)``; defaults to :func:`download`.
    Raises:
        InputError: explicit path missing, offline, download failed or corrupt.
    """
    if weights is not None and str(weights) != "":
        path = Path(os.path.expanduser(str(weights)))
        if path.is_dir():
            raise InputError(
                f"descriptor.weights={weights} is a folder; point it at the checkpoint file {spec.file_name} "
                f"(e.g. descriptor.weights={path / spec.file_name})"
            )
        if not path.is_file():
            raise InputError(
                f"descriptor.weights={weights} does not exist; point it at {spec.file_name} "
                f"(from {spec.url}) or leave it unset to use {cache_path(spec)}"
            )
        return path
    cached = cache_path(spec)
    try:
        if cached.is_file():
            return cached
    except OSError as e:  # TORCH_HOME below a file, unreadable: one sentence, as for an unwritable cache
        raise InputError(_cache_message(spec, cached.parent, e)) from None
    url = url or spec.url
    if os.environ.get(OFFLINE_ENV, "") not in ("", "0"):
        raise InputError(_missing_message(spec, url, f"not in the cache and {OFFLINE_ENV} is set"))
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # TORCH_HOME on a read-only disk, in /proc, below a file ...
        raise InputError(_cache_message(spec, cached.parent, e)) from None
    try:
        with atomic_path(cached) as tmp:  # cached whole or not at all: a failed or refused download leaves nothing
            try:
                (fetch or download)(url, tmp)
            except (urllib.error.URLError, OSError, ValueError) as e:
                raise InputError(_missing_message(spec, url, f"download failed: {e}")) from e
            digest = md5_of(tmp)
            if not digest.startswith(spec.md5_prefix):
                raise InputError(
                    f"the file downloaded from {url} is not the official {spec.file_name} (MD5 {digest[:12]}..., "
                    f"expected {spec.md5_prefix}...); download it again or pass descriptor.weights=PATH"
                )
            load_state_dict(tmp, spec)  # refuse to cache a file that does not load
    except OSError as e:  # no temporary file can be made there
        raise InputError(_missing_message(spec, url, f"download failed: {e}")) from e
    return cached


def expected_shapes(spec: ViTSpec) -> dict[str, tuple[int, ...]]:
    """Key -> shape of the official checkpoint of ``spec`` (flat backbone state dict)."""
    d, p, hid = spec.embed_dim, spec.patch_size, spec.embed_dim * spec.mlp_ratio
    out: dict[str, tuple[int, ...]] = {
        "cls_token": (1, 1, d),
        "pos_embed": (1, spec.grid_size**2 + 1, d),
        "patch_embed.proj.weight": (d, 3, p, p),
        "patch_embed.proj.bias": (d,),
    }
    for i in range(spec.depth):
        b = f"blocks.{i}."
        out.update(
            {
                b + "norm1.weight": (d,), b + "norm1.bias": (d,),
                b + "attn.qkv.weight": (3 * d, d), b + "attn.qkv.bias": (3 * d,),
                b + "attn.proj.weight": (d, d), b + "attn.proj.bias": (d,),
                b + "norm2.weight": (d,), b + "norm2.bias": (d,),
                b + "mlp.fc1.weight": (hid, d), b + "mlp.fc1.bias": (hid,),
                b + "mlp.fc2.weight": (d, hid), b + "mlp.fc2.bias": (d,),
            }
        )
    out.update({"norm.weight": (d,), "norm.bias": (d,)})
    return out


def _read(path: Path, spec: ViTSpec) -> object:
    size = path.stat().st_size
    hint = f"delete it and download {spec.url} again, or pass descriptor.weights=PATH"
    try:
        if path.suffix == ".safetensors":
            try:
                from safetensors.torch import load_file
            except ImportError as e:
                raise InputError(f"{path} is a .safetensors file; pip install safetensors to read it") from e
            return load_file(str(path))
        return torch.load(str(path), map_location="cpu", weights_only=True)
    except InputError:
        raise
    except Exception as e:  # truncated zip, pickle garbage, ...
        raise InputError(
            f"{path} ({size} bytes) is not a readable PyTorch checkpoint, probably truncated or corrupt "
            f"({type(e).__name__}: {one_line(str(e), 120)}); {hint}"
        ) from e


def _unwrap(obj: object) -> Mapping[str, object]:
    """The backbone state dict inside a checkpoint (flat, or under teacher/model/state_dict)."""
    if isinstance(obj, Mapping):
        if any(isinstance(v, torch.Tensor) for v in obj.values()):
            return obj
        for key in ("teacher", "state_dict", "model", "student"):
            if isinstance(obj.get(key), Mapping):
                return _unwrap(obj[key])
    return {}


def _strip_prefix(sd: Mapping[str, object]) -> dict[str, object]:
    """Drop a common prefix (``module.``, ``backbone.``, ``model.``) found from ``cls_token``.

    Keys outside the prefix (e.g. DINO's projection ``head.*``) are not the backbone's and are
    ignored; keys under it must match exactly.
    """
    anchor = [k for k in sd if k == "cls_token" or k.endswith(".cls_token")]
    if len(anchor) != 1 or anchor[0] == "cls_token":
        return dict(sd)
    prefix = anchor[0][: -len("cls_token")]
    return {k[len(prefix):]: v for k, v in sd.items() if k.startswith(prefix)}


def describe_checkpoint(sd: Mapping[str, object]) -> str:
    """What ViT a state dict holds, e.g. ``patch 16, embed 768, 12 blocks``."""
    parts = []
    w = sd.get("patch_embed.proj.weight")
    if isinstance(w, torch.Tensor) and w.ndim == 4:
        parts.append(f"patch {w.shape[-1]}")
    c = sd.get("cls_token")
    if isinstance(c, torch.Tensor):
        parts.append(f"embed {c.shape[-1]}")
    blocks = {int(m.group(1)) for k in sd if (m := re.match(r"blocks\.(\d+)\.", k))}
    parts.append(f"{len(blocks)} blocks")
    return ", ".join(parts)


def _guess(sd: Mapping[str, object]) -> str:
    for spec in SPECS.values():
        exp = expected_shapes(spec)
        if set(exp) == set(sd) and all(tuple(getattr(sd[k], "shape", ())) == s for k, s in exp.items()):
            return f" (it looks like {spec.title}: use descriptor={spec.descriptor_name})"
    return ""


def load_state_dict(path: Path, spec: ViTSpec) -> dict[str, torch.Tensor]:
    """Read ``path`` and check it holds exactly the backbone ``spec`` (keys and shapes).

    Raises:
        InputError: unreadable/truncated file, or another architecture (naming what differs).
    """
    sd = _strip_prefix(_unwrap(_read(path, spec)))
    if not sd:
        raise InputError(f"{path} holds no tensors; it is not a DINO ViT checkpoint (expected {spec.file_name})")
    exp = expected_shapes(spec)
    missing = [k for k in exp if k not in sd]
    unexpected = [k for k in sd if k not in exp]
    wrong = [
        f"{k} {list(sd[k].shape)} (expected {list(s)})"
        for k, s in exp.items()
        if k in sd and isinstance(sd[k], torch.Tensor) and tuple(sd[k].shape) != s
    ]
    nontensor = [k for k in exp if k in sd and not isinstance(sd[k], torch.Tensor)]
    if missing or unexpected or wrong or nontensor:
        what = []
        if wrong:
            what.append("shape of " + ", ".join(wrong[:3]) + (" ..." if len(wrong) > 3 else ""))
        if missing:
            what.append(f"{len(missing)} missing key(s) " + ", ".join(missing[:3]) + (" ..." if len(missing) > 3 else ""))
        if unexpected:
            what.append(
                f"{len(unexpected)} unexpected key(s) " + ", ".join(unexpected[:3]) + (" ..." if len(unexpected) > 3 else "")
            )
        if nontensor:
            what.append("non-tensor value(s) " + ", ".join(nontensor[:3]))
        raise InputError(
            f"{path} does not match {spec.descriptor_name}, {spec.describe()}: it holds a ViT with "
            f"{describe_checkpoint(sd)}; mismatch: {'; '.join(what)}{_guess(sd)}"
        )
    return {k: sd[k] for k in exp}  # type: ignore[misc]
