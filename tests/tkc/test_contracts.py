"""tkc.contracts: a plugin that breaks its contract at run time is named in one sentence that
suggests ``tkc plugins --check``; a solver of the old ``(pose, rms)`` contract is adapted once."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from tkc import contracts
from tkc.errors import PluginError
from tkc.testing import assert_says
from tkc.types import DenseDescriptors, Pose2D, SolverResult


class OldSolver:
    """A third-party solver written for tkc 0.1: a tuple, inliers as mutable state."""

    name = "old_fit"

    def __init__(self, inliers=None):
        if inliers is not None:
            self.last_inliers = inliers

    def solve(self, g, c, s):
        return Pose2D(1.0, 2.0, 3.0), 0.25


def test_a_solver_result_passes_unchanged():
    r = SolverResult(Pose2D(1, 2, 3), 0.1, np.array([True, False]))
    assert contracts.solver_result(OldSolver(), r) is r


def test_an_old_tuple_is_adapted_with_one_warning_per_class():
    contracts._warned.discard(OldSolver)
    said = []
    s = OldSolver(inliers=np.array([1, 0, 1]))
    r = contracts.solver_result(s, s.solve(None, None, None), warn=said.append)
    assert r.pose == Pose2D(1.0, 2.0, 3.0) and r.rms == 0.25 and r.inliers.tolist() == [True, False, True]
    contracts.solver_result(s, s.solve(None, None, None), warn=said.append)
    assert len(said) == 1
    assert "'old_fit'" in said[0] and "SolverResult(pose, rms, inliers)" in said[0] and "last_inliers" in said[0]


def test_anything_else_is_a_plugin_error_naming_the_solver():
    with pytest.raises(PluginError) as e:
        contracts.solver_result(OldSolver(), {"pose": Pose2D()})
    assert_says(e, key="solver", value="'old_fit'", says=["OldSolver", "returned dict", "tkc plugins --check"])


def _dense(c=4, h=6, w=8, size=(24, 32)):
    return DenseDescriptors(torch.zeros(c, h, w), torch.arange(w) * 4.0, torch.arange(h) * 4.0, size)


class Desc:
    name = "mine"


@pytest.mark.parametrize("change, expected", [
    (lambda d: dataclasses.replace(d, desc=d.desc.permute(1, 2, 0)), r"desc of shape \[6, 8, 4\].*channels last"),
    (lambda d: dataclasses.replace(d, desc=d.desc.numpy()), r"DenseDescriptors.desc as ndarray, not a torch.Tensor"),
    (lambda d: dataclasses.replace(d, u=d.u[:-1]), r"desc of shape \[4, 6, 8\] for a grid of 6 v x 7 u"),
    (lambda d: dataclasses.replace(d, image_size=(32, 24)), r"image_size \(32, 24\) for an image of \(24, 32\)"),
    (lambda d: d.desc, r"Tensor from describe_one\(\)"),
], ids=["channels-last", "numpy", "grid", "image-size", "not-dense"])
def test_a_descriptor_breaking_its_contract_is_named(change, expected):
    contracts.check_descriptors(Desc(), _dense(), (24, 32, 3))  # the correct one passes
    with pytest.raises(PluginError, match=r"descriptor 'mine' \(.*Desc\) returned " + expected + r".*tkc plugins --check"):
        contracts.check_descriptors(Desc(), change(_dense()), (24, 32, 3))


def _pipeline():
    from tkc_testing import gear_pipeline

    return gear_pipeline(["robot.fixed_offset={x_mm: 1.0, z_mm: -0.5, theta_deg: 0.0}"])


def test_the_pipeline_names_a_channels_last_descriptor():
    pipe, image = _pipeline()
    inner = pipe.descriptor

    class ChannelsLast:
        name = "sift"

        def describe_one(self, im):
            d = inner.describe_one(im)
            return dataclasses.replace(d, desc=d.desc.permute(1, 2, 0))

    pipe.descriptor = ChannelsLast()
    with pytest.raises(PluginError) as e:
        pipe.estimate(image)
    assert_says(e, key="descriptor", value="'sift'", says=["ChannelsLast from tkc-tactile", "returned desc of shape",
                                                           "channels last", "tkc plugins --check"])


def test_the_pipeline_adapts_an_old_solver_and_uses_its_inliers(capsys):
    pipe, image = _pipeline()
    want = pipe.estimate(image)
    inner = pipe.solver

    class Old:
        name, min_points, max_points = "ransac", 2, None

        def solve(self, g, c, s):
            r = inner.solve(g, c, s)
            self.last_inliers = r.inliers
            return r.pose, r.rms

    contracts._warned.discard(Old)
    pipe.solver = Old()
    got = pipe.estimate(image)
    assert got.displacement == want.displacement and got.inliers.tolist() == want.inliers.tolist()
    assert "returns a (pose, rms) tuple" in capsys.readouterr().err


def test_a_factorised_descriptor_is_checked_without_building_its_map():
    from tkc_dino.binning import LogBinnedDescriptors

    d = LogBinnedDescriptors(torch.zeros(4, 6, 8), torch.arange(8) * 4.0, torch.arange(6) * 4.0, (24, 32))
    contracts.check_descriptors(Desc(), d, (24, 32, 3))
    assert d._desc is None  # the 17*C-channel map was not built for the check
