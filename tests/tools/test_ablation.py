"""tools/ablation.py: descriptor x stage on the suite, one table (a small run)."""
from __future__ import annotations

import importlib.util

import pytest
from tkc_testing import REPO


def _tool():
    spec = importlib.util.spec_from_file_location("ablation", REPO / "tools" / "ablation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow  # four closed-loop runs
def test_an_ablation_ends_in_one_table_per_configuration(tmp_path, capsys):
    tool = _tool()
    assert tool.main(["--out", str(tmp_path), "--seeds", "1", "--tasks", "gear", "--descriptors", "contact", "ncc",
                      "--stages", "default", "keypoints", "--protocol", ""]) == 0
    md = (tmp_path / "table.md").read_text()
    rows = [l for l in md.splitlines() if (l.startswith("| contact |") or l.startswith("| ncc |"))]
    assert len(rows) == 4  # descriptor x stage
    assert "| contact | default | 1 | 1 | 100.0 |" in md  # the default converges on the gear
    assert "| contact / default | 1/1 |" in md  # the per-task table
    assert (tmp_path / "contact-default" / "gear" / "000" / "summary.json").is_file()


def test_a_stage_is_a_preset_or_a_registration_stage_plugin(capsys):
    tool = _tool()
    assert tool._stage("no_refine") == "no_refine" and tool._stage("refiner=mine") == "refiner=mine"
    with pytest.raises(SystemExit):
        tool.main(["--stages", "solver=rigid"])  # not a registration stage: argparse's one-line usage error
    assert "unknown stage 'solver=rigid'" in capsys.readouterr().err
