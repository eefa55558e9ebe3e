"""tkc dataset OUT --bag BAG --offsets CSV --demo DEMO, then tkc eval on it (record.bag too)."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tkc.cli import main
from tkc.eval.dataset import read_dataset

from .conftest import TOPIC, write_bag, frames

MM_PER_PX = 0.0634  # the default calibration


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from tkc import loop
    from tkc_testing import compose

    root = tmp_path_factory.mktemp("demo")
    loop.run(compose(["task=gear", "loop.max_iters=1"]), root / "sim")
    return root / "sim" / "demo"


def shifted_goal_bag(tmp_path, demo, shifts):
    goal = cv2.cvtColor(cv2.imread(str(demo / "goal.png")), cv2.COLOR_BGR2RGB)
    return write_bag(tmp_path / "bag", [np.roll(goal, s, axis=1) for s in shifts])


@pytest.mark.slow  # a demonstration, an eval job
def test_a_bag_and_its_offsets_make_a_dataset_tkc_eval_scores(tmp_path, demo, capsys):
    pytest.importorskip("rosbags", reason="pip install '.[ros]'")
    shifts = [4, -6, 0, 8]
    bag = shifted_goal_bag(tmp_path, demo, shifts)
    # the object seen k px to the right (+x): the gripper sits k px to the left of the demonstration
    csv = tmp_path / "offsets.csv"
    csv.write_text("index,x_mm,z_mm,theta_deg\n" + "".join(f"{i},{-s * MM_PER_PX:.6f},0,0\n"
                                                           for i, s in enumerate(shifts) if i != 2))
    out = tmp_path / "ds"
    assert main(["dataset", str(out), "--bag", str(bag), "--topic", TOPIC, "--offsets", str(csv),
                 "--demo", str(demo)]) == 0
    assert f"tkc dataset: 3 trials from {bag} -> {out}" in capsys.readouterr().out
    ds = read_dataset(out)
    assert len(ds) == 3 and ds.meta["source"] == "robot" and ds.meta["topic"] == TOPIC
    np.testing.assert_allclose(ds.truth()[:, 0], [-4 * MM_PER_PX, 6 * MM_PER_PX, -8 * MM_PER_PX], atol=1e-6)
    goal = cv2.cvtColor(cv2.imread(str(demo / "goal.png")), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(ds.image(2), np.roll(goal, 8, axis=1))  # index 3 of the topic
    rec = tmp_path / "eval.mcap"
    assert main(["eval", f"dataset={out}", "task=gear", "eval.figures=0", "eval.cache_dir=null",
                 f"record.bag={rec}", f"hydra.run.dir={tmp_path / 'ev'}"]) == 0
    s = json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert s["n"] == 3 and s["d_error_mm"] < 0.05, s
    from .test_bag_out import planar, read_bag

    msgs, _ = read_bag(rec)  # the eval's trials as a bag: image, estimate and truth per trial
    assert len(msgs["/tkc/image"]) == len(msgs["/tkc/estimate"]) == len(msgs["/tkc/true_offset"]) == 3
    assert [planar(m)[0] for _, m in msgs["/tkc/true_offset"]] == pytest.approx(list(ds.truth()[:, 0]), abs=1e-6)


@pytest.mark.slow  # the demonstration fixture runs a closed loop
def test_offsets_that_do_not_fit_the_bag_are_one_sentence(tmp_path, demo, capsys):
    pytest.importorskip("rosbags", reason="pip install '.[ros]'")
    bag = write_bag(tmp_path / "bag", frames(3))
    csv = tmp_path / "o.csv"
    cases = {
        "x_mm,z_mm,theta_deg\n0,0,0\n": f"offsets CSV {str(csv)!r} has 1 rows but topic '{TOPIC}' of bag {str(bag)!r} "
                                        f"holds 3 images; give one row per image in recording order, or an index column",
        "index,x_mm,z_mm,theta_deg\n7,0,0,0\n": f"offsets CSV {str(csv)!r} names image index 7 but topic '{TOPIC}' of bag "
                                                f"{str(bag)!r} holds 3 images (indices 0..2)",
        "x_mm,z_mm\n0,0\n": f"offsets CSV {str(csv)!r} lacks column(s) theta_deg; its columns must be x_mm,z_mm,theta_deg "
                            f"(and optionally index)",
        "x_mm,z_mm,theta_deg\n0,abc,0\n0,0,0\n0,0,0\n": f"offsets CSV {str(csv)!r} line 2: column 'z_mm' holds 'abc'; "
                                                        f"expected a finite number",
    }
    for i, (text, want) in enumerate(cases.items()):
        csv.write_text(text)
        assert main(["dataset", str(tmp_path / f"ds{i}"), "--bag", str(bag), "--offsets", str(csv),
                     "--demo", str(demo)]) == 2
        assert capsys.readouterr().err.strip().splitlines()[-1] == f"tkc: error: {want}"
    assert main(["dataset", str(tmp_path / "dsx"), "--bag", str(bag)]) == 2
    assert "needs --bag BAG --offsets CSV --demo DEMO" in capsys.readouterr().err
