import numpy as np
import pytest

from tkc.demo import read_image
from tkc.types import Matches
from tkc.viz import error_distribution_plot, heatmap_figure, match_figure, score_colour


def _matches(k=2, heat=True):
    rng = np.random.default_rng(0)
    return Matches(goal_uv=np.array([[40.0, 30.0], [120.0, 90.0]])[:k], current_uv=np.array([[60.0, 35.0], [130.0, 80.0]])[:k],
                   scores=np.array([0.95, 0.6])[:k], heatmaps=rng.uniform(0, 1, (k, 30, 40)) if heat else None)


def test_score_colours_run_red_to_green():
    assert score_colour(0.5) == (255, 0, 0) and score_colour(0.2) == (255, 0, 0)
    assert score_colour(1.0) == (0, 255, 0)
    assert score_colour(0.75) == (255, 255, 0)
    assert score_colour(float("nan")) == (255, 0, 0)


def test_match_figure_size_and_lines_coloured_by_score():
    goal = np.zeros((120, 160, 3), np.uint8)
    cur = np.zeros((120, 160, 3), np.uint8)
    m = _matches()
    fig = match_figure(goal, cur, m, scale=2)
    assert fig.shape == (2 * 120 + 22, 2 * 2 * 160, 3) and fig.dtype == np.uint8
    # the midpoint of the line of keypoint 0 (score 0.95) has that score's colour
    g, c = m.goal_uv[0], m.current_uv[0]
    mid = ((g[0] + 0.5 + c[0] + 0.5 + 160) / 2 * 2, (g[1] + 0.5 + c[1] + 0.5) / 2 * 2)
    patch = fig[int(mid[1]) - 1:int(mid[1]) + 2, int(mid[0]) - 1:int(mid[0]) + 2].reshape(-1, 3)
    want = np.array(score_colour(0.95))
    assert np.abs(patch.astype(int) - want).sum(1).min() < 60


def test_heatmap_figure_one_panel_per_keypoint():
    cur = np.full((120, 160, 3), 128, np.uint8)
    fig = heatmap_figure(cur, _matches())
    assert fig.shape == (120, 2 * 160, 3)
    assert heatmap_figure(cur, _matches(heat=False)) is None


def test_error_distribution_plot_writes_a_png(tmp_path):
    p = error_distribution_plot({"a": [0.1, 0.2, 3.0], "b": [0.5], "empty": []}, tmp_path / "e.png", threshold=2.0)
    img = read_image(p)
    assert img.shape[1] == 800 and img.shape[0] == pytest.approx(100 * (0.5 * 3 + 1.6), abs=2)


def test_rejected_matches_are_drawn_grey_and_dashed():
    import numpy as np

    from tkc.types import Matches
    from tkc.viz import match_figure

    g = np.full((240, 320, 3), 100, np.uint8)
    m = Matches(np.array([[50.0, 50.0], [200.0, 100.0]]), np.array([[60.0, 60.0], [20.0, 200.0]]),
                np.array([0.95, 0.95]), valid=np.array([True, False]))
    im = match_figure(g, g, m)
    ok = im[2 * 60 + 1 - 5: 2 * 60 + 1 + 6, 2 * (60 + 320) + 1 - 5: 2 * (60 + 320) + 1 + 6].reshape(-1, 3)
    bad = im[2 * 200 + 1 - 5: 2 * 200 + 1 + 6, 2 * (20 + 320) + 1 - 5: 2 * (20 + 320) + 1 + 6].reshape(-1, 3)
    assert (ok[:, 1] > 200).any() and not (bad[:, 1] > 200).any()  # a green ring only where the match is kept
    assert ((bad == 150).all(axis=1)).any()  # the grey cross of the rejected one
