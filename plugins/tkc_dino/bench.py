"""``tkc bench``: time per current image of tkc's DINO descriptor vs a reference-style baseline.

One run on one machine, random ViT weights (the official weights are not needed for timing):
describe the current image and match K goal keypoints (cosine argmax), for

* ``baseline``: the reference's style - manual softmax attention, all blocks plus the final norm
  run, the facet taken on the way, Python-loop log-binning (fp32);
* ``tkc fp32`` and ``tkc bf16`` (plus ``fp16`` on cuda): fused attention, forward stopped at the
  facet's block, factorised binning (the 6528-d map is never built);
* ``tkc bf16 sub2``: bf16 with ``attention_subsample=2`` (keys/values on every other patch per
  axis), an approximation.

Each configuration runs in its own process so its peak memory (RSS) is its own. Then the
agreement of each reduced configuration with exact fp32: per-cell cosine of the descriptors,
and how often the argmax of a keypoint moves (``--weights PATH`` measures it with real weights).
Last, the floor: the least time any exact implementation needs on this machine, from the
forward's FLOPs at the bf16 GEMM speed and its softmax exponentials at the exp speed measured
here. Usage: ``tkc bench [--size 240x320] [--repeats 5] [--keypoints 2] [--pairs 8] ...``.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from tkc import registry
from tkc.cliargs import ArgumentParser, nonneg_int, positive_int
from tkc.errors import ConfigError
from tkc.fsutil import check_output_file
from tkc.types import DenseDescriptors
from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.preprocess import cell_centres, preprocess, resized_size
from tkc_dino.specs import SPECS
from tkc_dino.vit import VisionTransformer
from tkc_dino.weights import load_state_dict

# ----------------------------------------------------------------------------- inputs
def random_vit(model: str = "vits8", seed: int = 0) -> VisionTransformer:
    """A ViT with deterministic random weights, scaled so attention is far from uniform and the
    descriptors are not dominated by the biases (closer to trained weights than torch's init)."""
    g = torch.Generator().manual_seed(seed)
    vit = VisionTransformer(SPECS[model])
    with torch.no_grad():
        for name, p in vit.named_parameters():
            fan_in = p.shape[-1] if p.ndim == 2 else (p[0].numel() if p.ndim == 4 else 1)
            if name.endswith("norm1.weight") or name.endswith("norm2.weight") or name == "norm.weight":
                p.copy_(1 + 0.1 * torch.randn(p.shape, generator=g))
            elif "qkv.weight" in name:
                p.copy_(torch.randn(p.shape, generator=g) * 1.5 / fan_in**0.5)
            elif p.ndim >= 2 and name not in ("cls_token", "pos_embed"):
                p.copy_(torch.randn(p.shape, generator=g) / fan_in**0.5)
            elif name in ("cls_token", "pos_embed"):
                p.copy_(torch.randn(p.shape, generator=g) * 0.5)
            else:
                p.copy_(torch.randn(p.shape, generator=g) * 0.05)
    return vit


SHIFT_PX = 6


def sensor_images(n: int, height: int, width: int, seed: int = 0, shift_px: int = SHIFT_PX) -> list[np.ndarray]:
    """``n`` smooth random RGB images; odd ones are the previous one shifted by ``shift_px``."""
    from PIL import Image as PILImage

    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        if i % 2 and out:
            out.append(np.roll(out[-1], (shift_px, -shift_px), axis=(0, 1)))
            continue
        small = rng.uniform(0, 255, size=(height // 10 + 1, width // 10 + 1, 3)).astype(np.uint8)
        img = np.asarray(PILImage.fromarray(small).resize((width, height), PILImage.BICUBIC)).astype(np.float64)
        out.append(np.clip(img + rng.normal(0, 5, img.shape), 0, 255).astype(np.uint8))
    return out


def keypoints(k: int, height: int, width: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0.2 * width, 0.8 * width, k), rng.uniform(0.2 * height, 0.8 * height, k)], 1)


# ----------------------------------------------------------------------------- the baseline
def _ln(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return F.layer_norm(x, (x.shape[-1],), w, b, 1e-6)


def baseline_descriptors(
    vit: VisionTransformer, image: np.ndarray, stride: int = 4, layer: int = 9, facet: str = "key",
    bin: bool = True, load_size: int = 224,
) -> tuple[torch.Tensor, tuple[int, int], tuple[int, int]]:
    """Reference-style descriptors ``[C, h, w]``: every block runs, attention with softmax kept."""
    x = preprocess([image], load_size)
    sd = dict(vit.named_parameters())
    t = vit.tokens(x, stride)
    b, n, c = t.shape
    heads = vit.spec.num_heads
    feats = None
    for i in range(len(vit.blocks)):
        p = f"blocks.{i}."
        qkv = F.linear(_ln(t, sd[p + "norm1.weight"], sd[p + "norm1.bias"]), sd[p + "attn.qkv.weight"], sd[p + "attn.qkv.bias"])
        qkv = qkv.reshape(b, n, 3, heads, c // heads).permute(2, 0, 3, 1, 4)
        if i == layer and facet != "token":
            feats = qkv[("query", "key", "value").index(facet)].clone()
        q, k, v = qkv[0], qkv[1], qkv[2]
        attn = ((q @ k.transpose(-2, -1)) * (c // heads) ** -0.5).softmax(dim=-1)  # [B, heads, T, T]
        y = (attn @ v).transpose(1, 2).reshape(b, n, c)
        t = t + F.linear(y, sd[p + "attn.proj.weight"], sd[p + "attn.proj.bias"])
        hid = F.gelu(F.linear(_ln(t, sd[p + "norm2.weight"], sd[p + "norm2.bias"]), sd[p + "mlp.fc1.weight"], sd[p + "mlp.fc1.bias"]))
        t = t + F.linear(hid, sd[p + "mlp.fc2.weight"], sd[p + "mlp.fc2.bias"])
        if i == layer and facet == "token":
            feats = t.clone()
    _ = _ln(t, sd["norm.weight"], sd["norm.bias"])
    grid = vit.grid(x.shape[2], x.shape[3], stride)
    if facet == "token":
        feats = feats.unsqueeze(1)
    feats = feats[:, :, 1:, :]
    d = feats.permute(0, 2, 3, 1).flatten(-2)[0].T.reshape(-1, *grid)  # [C, h, w]
    if bin:
        d = loop_log_bin(d)
    return d, grid, (x.shape[2], x.shape[3])


def loop_log_bin(d: torch.Tensor) -> torch.Tensor:
    """The reference's log-binning: a Python loop over cells and bins. ``[C, h, w]`` -> ``[17C, h, w]``."""
    c, h, w = d.shape
    pools = [d[None], F.avg_pool2d(d[None], 3, stride=1, padding=1, count_include_pad=False)]
    out = torch.zeros(17 * c, h, w)
    for y in range(h):
        for x in range(w):
            part = 0
            for k, ks in enumerate((1, 3)):
                for i in range(y - ks, y + ks + 1, ks):
                    for j in range(x - ks, x + ks + 1, ks):
                        if i == y and j == x and k:
                            continue
                        out[part * c : (part + 1) * c, y, x] = pools[k][0, :, min(max(i, 0), h - 1), min(max(j, 0), w - 1)]
                        part += 1
    return out


class BaselineDescriptor:
    """The baseline wrapped like a descriptor plugin (one image at a time)."""

    def __init__(self, vit: VisionTransformer, load_size: int = 224) -> None:
        self.vit = vit.eval().requires_grad_(False)
        self.load_size = load_size

    @torch.inference_mode()
    def describe(self, images: list[np.ndarray]) -> list[Any]:
        out = []
        for img in images:
            d, grid, resized = baseline_descriptors(self.vit, img, load_size=self.load_size)
            u, v = cell_centres(grid, 4, self.vit.spec.patch_size, resized, img.shape[:2])
            out.append(DenseDescriptors(desc=d, u=u, v=v, image_size=img.shape[:2], image=img))
        return out


# ----------------------------------------------------------------------------- one configuration
def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _load() -> str:
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "?"


def _matcher():
    """The registered ``argmax`` correspondence (through the registry: a plugin never imports another)."""
    return registry.build("correspondence", {"name": "argmax", "keep_heatmaps": False, "mutual": False})


def _build(cfg: dict[str, Any]) -> Any:
    vit = random_vit(cfg["model"])
    if cfg["impl"] == "baseline":
        return BaselineDescriptor(vit, cfg.get("load_size", 224))
    return DinoDescriptor.from_vit(vit, dtype=cfg["dtype"], device=cfg["device"], load_size=cfg.get("load_size", 224),
                                   attention_subsample=cfg.get("subsample", 1))


def _name(cfg: dict[str, Any]) -> str:
    sub = f" sub{cfg['subsample']}" if cfg.get("subsample", 1) > 1 else ""
    return f"{cfg['impl']} {cfg['dtype']}{sub} {cfg['device']}"


def _sync(cfg: dict[str, Any]) -> None:
    if cfg["device"] == "cuda":
        torch.cuda.synchronize()


def _time_one(cfg: dict[str, Any], desc: Any, goal: Any, image: np.ndarray, uv: np.ndarray, match: Any) -> tuple[float, float]:
    """Seconds to describe one current image and to match the keypoints."""
    _sync(cfg)
    t0 = time.perf_counter()
    cur = desc.describe([image])[0]
    _sync(cfg)
    t1 = time.perf_counter()
    match.match(goal, cur, uv)
    _sync(cfg)
    return t1 - t0, time.perf_counter() - t1


def memory_one(cfg: dict[str, Any]) -> dict[str, Any]:
    """Peak memory of one configuration in this (fresh) process: goal + one current image + match."""
    if cfg.get("threads"):
        torch.set_num_threads(cfg["threads"])
    h, w = cfg["size"]
    desc = _build(cfg)
    imgs = sensor_images(2, h, w)
    if cfg["device"] == "cuda":
        torch.cuda.reset_peak_memory_stats()
    rss0 = _rss_mb()
    goal = desc.describe([imgs[0]])[0]
    _time_one(cfg, desc, goal, imgs[1], keypoints(cfg["keypoints"], h, w), _matcher())
    return {
        "rss_before_mb": rss0,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_cuda_mb": torch.cuda.max_memory_allocated() / 2**20 if cfg["device"] == "cuda" else None,
        "channels": int(goal.desc.shape[0]),
        "grid": list(goal.grid_shape),
    }


def timing(cfgs: list[dict[str, Any]], rounds: int, probe: bool = True) -> list[dict[str, Any]]:
    """Per configuration: median seconds over ``rounds`` rounds; within a round the configurations
    run one after another on the same current image, so load changes on a shared machine hit
    them alike (the ratio is taken per round). With ``probe``, :func:`floor` is measured right
    before each timed image and ``vs_floor`` is the median of time / floor."""
    h, w = cfgs[0]["size"]
    imgs = sensor_images(2, h, w)
    uv = keypoints(cfgs[0]["keypoints"], h, w)
    match = _matcher()
    models = [_build(c) for c in cfgs]
    goals = [m.describe([imgs[0]])[0] for m in models]  # once per task; also the warm-up
    runs: list[list[tuple[float, float]]] = [[] for _ in cfgs]
    floors: list[list[float]] = [[] for _ in cfgs]
    for _ in range(rounds):
        for i, (c, m, g) in enumerate(zip(cfgs, models, goals)):
            if probe:  # the machine's speed right now (a shared VM's speed drifts)
                floors[i].append(floor(c["model"], (h, w), c["device"], repeats=4, load_size=c.get("load_size", 224))["floor_s"])
            runs[i].append(_time_one(c, m, g, imgs[1], uv, match))
    out = []
    for c, r, fl in zip(cfgs, runs, floors):
        tot = [a + b for a, b in r]
        out.append({**c, "describe_s": statistics.median(a for a, _ in r), "match_s": statistics.median(b for _, b in r),
                    "total_s": statistics.median(tot), "total_min_s": min(tot), "totals_s": tot,
                    "floor_s": statistics.median(fl) if fl else None,
                    "vs_floor": statistics.median(t / f for t, f in zip(tot, fl)) if fl else None})
    base = next((i for i, c in enumerate(cfgs) if c["impl"] == "baseline"), None)
    for o in out:
        o["speedup"] = statistics.median(b / t for b, t in zip(out[base]["totals_s"], o["totals_s"])) if base is not None else None
    return out


def _vit(model: str, weights: str | None) -> VisionTransformer:
    if weights is None:
        return random_vit(model)

    vit = VisionTransformer(SPECS[model])
    vit.load_state_dict(load_state_dict(weights, SPECS[model]), strict=True)
    return vit


def agreement(model: str, size: tuple[int, int], pairs: int, k: int, device: str, low: str,
              subsample: int = 1, weights: str | None = None, load_size: int = 224) -> dict[str, Any]:
    """``low`` precision (and ``subsample``) vs exact fp32 on ``pairs`` (goal, shifted current)
    pairs with ``k`` keypoints each; random weights unless ``weights`` is a checkpoint."""
    d32 = DinoDescriptor.from_vit(_vit(model, weights), device=device, load_size=load_size)
    dlo = DinoDescriptor.from_vit(_vit(model, weights), device=device, dtype=low, attention_subsample=subsample,
                                  load_size=load_size)
    match = _matcher()
    cos, moved, dist, hit = [], 0, [], 0
    imgs = sensor_images(2 * pairs, *size, seed=7)
    for p in range(pairs):
        g32, c32 = d32.describe(imgs[2 * p : 2 * p + 2])
        glo, clo = dlo.describe(imgs[2 * p : 2 * p + 2])
        cos.append(F.cosine_similarity(c32.desc.flatten(1), clo.desc.flatten(1), dim=0).cpu())
        uv = keypoints(k, *size, seed=100 + p)
        m32, mlo = match.match(g32, c32, uv), match.match(glo, clo, uv)
        delta = np.linalg.norm(m32.current_uv - mlo.current_uv, axis=1)
        truth = uv + np.array([-SHIFT_PX, SHIFT_PX])  # current = goal rolled down-left
        hit += int((np.abs(m32.current_uv - truth).max(axis=1) <= 4.5).sum())
        moved += int((delta > 1e-6).sum())
        dist.extend(delta[delta > 1e-6].tolist())
    allcos = torch.cat(cos)
    return {
        "dtype": low,
        "subsample": subsample,
        "name": f"{low}" + (f" sub{subsample}" if subsample > 1 else ""),
        "cos_mean": float(allcos.mean()),
        "cos_p01": float(allcos.quantile(0.01)),
        "cos_min": float(allcos.min()),
        "argmax_moved": moved,
        "argmax_total": pairs * k,
        "fp32_true_match": hit,
        "moved_px_mean": float(np.mean(dist)) if dist else 0.0,
    }


# ----------------------------------------------------------------------------- the floor
def forward_cost(model: str, size: tuple[int, int], layer: int = 9, stride: int = 4, load_size: int = 224) -> dict[str, float]:
    """Work of the exact forward up to ``layer``'s key facet: matmul FLOPs and softmax exponentials."""
    spec = SPECS[model]
    rh, rw = resized_size(*size, load_size)
    gh, gw = 1 + (rh - spec.patch_size) // stride, 1 + (rw - spec.patch_size) // stride
    t, d = gh * gw + 1, spec.embed_dim
    linear = layer * 2 * t * d * (3 * d + d + 2 * spec.mlp_ratio * d) + 2 * t * d * d  # + the facet's k
    attention = layer * 4 * t * t * d  # q k^T and (softmax) v, all heads
    return {"tokens": t, "linear_flop": float(linear), "attention_flop": float(attention),
            "exps": float(layer * spec.num_heads * t * t)}


#: a square GEMM probe that takes longer than this once is the last (larger ones add nothing but time)
GEMM_PROBE_S = 0.05


def _best_time(fn: Any, repeats: int = 7) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def floor(model: str, size: tuple[int, int], device: str = "cpu", repeats: int = 15, load_size: int = 224) -> dict[str, float]:
    """The least seconds an exact bf16 forward built from torch's kernels needs here: all matmul
    FLOPs at the best bf16 GEMM rate measured on this machine, plus the softmax exponentials at
    torch's exp rate (cache-resident, all threads); softmax's max/sum/normalise and all memory
    traffic are left out. Only a kernel with a cheaper exp could go below it, and never below
    the matmul time alone."""
    cost = forward_cost(model, size, load_size=load_size)
    dev = torch.device(device)
    t, d = int(cost["tokens"]), SPECS[model].embed_dim
    rates = []
    # the model's own GEMM shape, then square ones growing to 4096 while one product stays cheap:
    # a CPU without bf16 units (no AVX512-BF16 / AMX) multiplies 4096^3 in bf16 in about a minute
    shapes = [(t, d, 4 * d)] + [(n, n, n) for n in (512, 1024, 2048, 4096)]
    for m, k, n in shapes:
        a = torch.randn(m, k, device=dev).bfloat16()
        b = torch.randn(k, n, device=dev).bfloat16()

        def mm(a: torch.Tensor = a, b: torch.Tensor = b) -> None:
            a @ b
            if dev.type == "cuda":
                torch.cuda.synchronize()

        t0 = time.perf_counter()
        mm()
        once = time.perf_counter() - t0
        rates.append(2 * m * k * n / _best_time(mm, repeats))
        if m == k == n and once > GEMM_PROBE_S:  # the rate has saturated long before this size
            break
    x = torch.randn(1 << 19, device=dev)
    y = torch.empty_like(x)

    def ex() -> None:
        torch.exp(x, out=y)
        if dev.type == "cuda":
            torch.cuda.synchronize()

    exp_rate = x.numel() / _best_time(ex, 2 * repeats)
    gemm = max(rates)
    seconds = (cost["linear_flop"] + cost["attention_flop"]) / gemm + cost["exps"] / exp_rate
    return {**cost, "gemm_flops_per_s": gemm, "exp_per_s": exp_rate, "floor_s": seconds}


# ----------------------------------------------------------------------------- the command
def _spawn(cfg: dict[str, Any]) -> dict[str, Any]:
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, "-m", "tkc_dino.bench", "--worker", json.dumps(cfg)],
        capture_output=True, text=True, env=env, check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark worker failed for {cfg}:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def machine() -> str:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    gpu = f", GPU {torch.cuda.get_device_name()}" if torch.cuda.is_available() else ""
    return f"{os.cpu_count()} CPU cores ({cpu}), torch {torch.__version__} ({torch.get_num_threads()} threads){gpu}"


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="tkc bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="vits8", choices=sorted(SPECS))
    ap.add_argument("--size", default="240x320", help="sensor image HxW (px)")
    ap.add_argument("--repeats", type=positive_int, default=3, help="timed rounds (one current image per configuration each)")
    ap.add_argument("--load-size", type=positive_int, default=224, help="short side the ViT sees (224: 240x320 -> 224x298)")
    ap.add_argument("--keypoints", type=positive_int, default=2)
    ap.add_argument("--pairs", type=positive_int, default=8, help="image pairs for the agreement check")
    ap.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"))
    ap.add_argument("--threads", type=nonneg_int, default=0, help="torch threads (0 = torch's default)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the (slow) reference-style baseline")
    ap.add_argument("--subsample", type=positive_int, default=2,
                    help="attention_subsample of the approximate bf16 row (1 = no such row)")
    ap.add_argument("--weights", default=None,
                    help="checkpoint for the agreement check (timings always use random weights)")
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        print(json.dumps(memory_one(json.loads(a.worker))))
        return 0
    try:
        h, w = (int(s) for s in a.size.lower().split("x"))
        if h < 1 or w < 1:
            raise ValueError
    except ValueError:
        raise ConfigError(f"--size {a.size!r} must be HEIGHTxWIDTH in pixels, e.g. 240x320") from None
    if a.json:
        check_output_file(a.json, "--json file")  # before minutes of timing
    device = "cuda" if a.device == "cuda" or (a.device == "auto" and torch.cuda.is_available()) else "cpu"
    base = {"model": a.model, "size": [h, w], "repeats": a.repeats, "keypoints": a.keypoints, "threads": a.threads,
            "load_size": a.load_size}
    if a.threads:
        torch.set_num_threads(a.threads)
    cfgs = []
    if not a.no_baseline:
        cfgs.append({**base, "impl": "baseline", "dtype": "fp32", "device": "cpu"})
    lows = ["bf16"] + (["fp16"] if device == "cuda" else [])
    for dt in ["fp32", *lows]:
        cfgs.append({**base, "impl": "tkc", "dtype": dt, "device": device})
    reduced = [(lo, 1) for lo in lows]
    if a.subsample > 1:
        cfgs.append({**base, "impl": "tkc", "dtype": lows[-1], "device": device, "subsample": a.subsample})
        reduced.append((lows[-1], a.subsample))
    print(f"tkc bench: DINO {SPECS[a.model].title}, stride 4, load_size {a.load_size}, layer 9 key, log-binning on, "
          f"{h}x{w} images, random weights, {a.keypoints} keypoints, {a.repeats} rounds")
    print(f"machine: {machine()}; load average {_load()}")
    mem = [_spawn(c) for c in cfgs]
    rows = [{**r, **m} for r, m in zip(timing(cfgs, a.repeats), mem)]
    print(f"\n{'config':<24}{'describe s':>11}{'match s':>9}{'total s':>9}{'min s':>8}{'speed-up':>10}{'x floor':>9}"
          f"{'peak RSS MB':>13}{'peak GPU MB':>13}")
    for r in rows:
        ratio = f"{r['speedup']:.1f}x" if r["speedup"] else "-"
        gpu = f"{r['peak_cuda_mb']:.0f}" if r["peak_cuda_mb"] is not None else "-"
        print(f"{_name(r):<24}{r['describe_s']:>11.3f}{r['match_s']:>9.4f}{r['total_s']:>9.3f}{r['total_min_s']:>8.3f}{ratio:>10}"
              f"{r['vs_floor']:>9.2f}{r['peak_rss_mb']:>13.0f}{gpu:>13}")
    print(f"(total = describe + match of one current image; speed-up = median over rounds of baseline/this; "
          f"descriptors {rows[-1]['channels']}-d on a {rows[-1]['grid'][0]}x{rows[-1]['grid'][1]} grid; peak RSS "
          f"includes ~{rows[-1]['rss_before_mb']:.0f} MB of python+torch+model; load average {_load()})")
    fl = floor(a.model, (h, w), device, load_size=a.load_size)
    print(f"x floor = median over rounds of total / the floor measured just before it. Floor for an exact bf16 "
          f"forward here (median over the run {statistics.median(r['floor_s'] for r in rows):.3f} s; now) {fl['floor_s']:.3f} s = "
          f"{(fl['linear_flop'] + fl['attention_flop']) / 1e9:.0f} GFLOP ({fl['attention_flop'] / 1e9:.0f} in attention) "
          f"at {fl['gemm_flops_per_s'] / 1e12:.2f} TFLOP/s (best bf16 GEMM measured) + {fl['exps'] / 1e6:.0f} M softmax "
          f"exponentials at {fl['exp_per_s'] / 1e9:.1f} G/s (torch's exp); the matmuls alone "
          f"{(fl['linear_flop'] + fl['attention_flop']) / fl['gemm_flops_per_s']:.3f} s")
    src = f"weights {a.weights}" if a.weights else "random weights"
    agree = [agreement(a.model, (h, w), a.pairs, a.keypoints, device, lo, sub, a.weights, a.load_size) for lo, sub in reduced]
    for g in agree:
        print(f"{g['name']} vs exact fp32 on {a.pairs} image pairs ({src}): descriptor cosine mean {g['cos_mean']:.5f}, "
              f"1st percentile {g['cos_p01']:.5f}, min {g['cos_min']:.5f}; argmax moved for {g['argmax_moved']}/{g['argmax_total']} keypoints"
              + (f" (by {g['moved_px_mean']:.1f} px on average)" if g["argmax_moved"] else "")
              + f"; fp32 finds the true {SHIFT_PX} px shift (within one cell) for {g['fp32_true_match']}/{g['argmax_total']}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"machine": machine(), "rows": rows, "floor": fl, "agreement": agree}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
