"""`tkc run descriptor=dino_vits8 task=gear`: the paper's pipeline end to end, and the offline error."""
from __future__ import annotations

import json


def test_dino_vits8_runs_from_the_command_line(tmp_path, tkc_cli, vits8_checkpoint):
    """One closed-loop iteration with the full-size model (approximate attention keeps it within a
    CI budget; the exact attention is checked against the reference in test_equivalence.py)."""
    p = tkc_cli(
        ["run", "descriptor=dino_vits8", f"descriptor.weights={vits8_checkpoint}", "descriptor.dtype=bf16",
         "descriptor.attention_subsample=2", "task=gear", "loop.max_iters=1", "hydra.run.dir=out"],
        cwd=tmp_path, env={"TKC_OFFLINE": "1"}, timeout=900,
    )
    assert p.returncode == 0, p.stderr
    assert "iter 0: dP = (" in p.stdout
    assert "attention_subsample: 2" in (tmp_path / "out" / "config.yaml").read_text()
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["choices"]["descriptor"] == "dino_vits8"
    rec = json.loads((tmp_path / "out" / "iterations.jsonl").read_text().splitlines()[0])
    assert "timings_s" in json.dumps(rec)


def test_missing_weights_is_one_clear_sentence(tmp_path, tkc_cli):
    p = tkc_cli(["run", "descriptor=dino_vits8", "task=gear", "hydra.run.dir=out"], cwd=tmp_path,
                env={"TKC_OFFLINE": "1", "TORCH_HOME": str(tmp_path / "th")})
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert err[-1].startswith("tkc: error: the dino_vits8 weights dino_deitsmall8_pretrain.pth are not available")
    assert "descriptor=sift" in err[-1] and "Traceback" not in p.stderr


def test_bad_attention_subsample_is_one_sentence(tmp_path, tkc_cli):
    p = tkc_cli(["run", "descriptor=dino_vits8", "descriptor.attention_subsample=0", "task=gear", "hydra.run.dir=out"],
                cwd=tmp_path, env={"TKC_OFFLINE": "1"})
    assert p.returncode == 2
    assert p.stderr.strip().splitlines()[-1] == ("tkc: error: descriptor.attention_subsample must be >= 1, got 0 "
                                                 "(from the override descriptor.attention_subsample=0)")
    assert "Traceback" not in p.stderr
