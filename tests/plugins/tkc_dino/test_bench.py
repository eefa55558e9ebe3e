"""The benchmark's baseline computes the same descriptors as tkc (so its speed-up compares like with like)."""
from __future__ import annotations

import pytest
import torch

from tkc_dino import bench
from tkc_dino.binning import log_bin
from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.specs import ViTSpec
from tkc_dino.vit import VisionTransformer

TINY = ViTSpec("tiny8", "ViT-tiny/8", 8, 48, 4, 3, "tiny8.pth", "", img_size=64)


def test_baseline_equals_tkc(ref, image):
    vit = VisionTransformer(TINY)
    vit.load_state_dict(ref["state_dict"](8, 48, 4, 8, seed=2), strict=True)
    img = image(48, 64, seed=9)
    with torch.no_grad():
        base, grid, resized = bench.baseline_descriptors(vit, img, layer=2, load_size=40)
    ours = DinoDescriptor.from_vit(vit, layer=2, load_size=40).describe_one(img)
    assert grid == ours.grid_shape == (9, 12) and resized == (40, 53)
    torch.testing.assert_close(ours.desc, base, rtol=1e-5, atol=1e-5)


def test_loop_binning_equals_vectorised():
    x = torch.randn(5, 7, 9)
    assert torch.equal(bench.loop_log_bin(x), log_bin(x[None])[0])


def test_sensor_images_pairs_are_shifted():
    imgs = bench.sensor_images(4, 60, 80, shift_px=6)
    assert len(imgs) == 4 and imgs[0].shape == (60, 80, 3)
    assert (imgs[1] == __import__("numpy").roll(imgs[0], (6, -6), axis=(0, 1))).all()
    assert not (imgs[2] == imgs[0]).all()


@pytest.mark.slow  # subprocesses: one per configuration
def test_bench_command_prints_rows_floor_and_agreement(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--size", "48x64", "--load-size", "48", "--repeats", "1", "--pairs", "1", "--no-baseline", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for row in ("tkc fp32 cpu", "tkc bf16 cpu", "tkc bf16 sub2 cpu"):
        assert row in text
    assert "Floor for an exact bf16 forward" in text and "bf16 sub2 vs exact fp32" in text
    res = __import__("json").loads(out.read_text())
    assert [r["vs_floor"] > 0 for r in res["rows"]] == [True] * 3
    fl = res["floor"]
    assert fl["floor_s"] > (fl["linear_flop"] + fl["attention_flop"]) / fl["gemm_flops_per_s"] > 0
    assert {g["name"] for g in res["agreement"]} == {"bf16", "bf16 sub2"}
