"""tkc.testing, the plugin conformance kit: the built-in plugins pass it, and each way a plugin
author gets the contract wrong fails it with a sentence that says what to fix."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch

from tkc import testing
from tkc.interfaces import DescriptorModel, Robot, Sensor
from tkc.testing import ConformanceError
from tkc.types import DenseDescriptors, Matches, Pose2D, SolverResult

QUICK = [p for p in testing.registered() if p.kind != "descriptor" or p.name in ("sift", "ncc")]


@pytest.mark.parametrize("plugin", QUICK, ids=str)
def test_builtin_plugins_conform(plugin):
    r = testing.check(plugin)
    assert r.status in ("ok", "skipped"), str(r)
    if plugin.name in ("sift", "ncc", "argmax", "ecc", "ransac", "rigid", "two_point", "sim"):
        assert r.status == "ok", str(r)  # these need nothing that is missing here


class Grad(DescriptorModel):
    """A correct small descriptor (image gradients and colour, stride 4)."""

    def __init__(self, grid_indices=False, numpy=False):
        self.grid_indices, self.numpy = grid_indices, numpy

    def describe(self, images):
        out = []
        for im in images:
            x = torch.from_numpy(np.asarray(im)).float().permute(2, 0, 1) / 255.0
            d = torch.nn.functional.avg_pool2d(x[None], 8, stride=4, padding=2)[0]
            h, w = d.shape[1:]
            u = torch.arange(w, dtype=torch.float32) * (1 if self.grid_indices else 4)
            v = torch.arange(h, dtype=torch.float32) * (1 if self.grid_indices else 4)
            d = d - d.mean(0, keepdim=True)
            if self.numpy:
                out.append(DenseDescriptors(d.numpy(), u.numpy(), v.numpy(), im.shape[:2]))
            else:
                out.append(DenseDescriptors(d, u, v, im.shape[:2]))
        return out


def test_a_correct_descriptor_passes():
    testing.check_descriptor(Grad())


def test_grid_indices_instead_of_pixels_fail():
    with pytest.raises(ConformanceError, match="pixel coordinate .* not its grid index"):
        testing.check_descriptor(Grad(grid_indices=True))


def test_numpy_instead_of_torch_fails():
    with pytest.raises(ConformanceError, match="not a torch.Tensor"):
        testing.check_descriptor(Grad(numpy=True))


def test_missing_describe_one_fails():
    class Bare:  # not a DescriptorModel subclass: no describe_one
        def describe(self, images):
            return Grad().describe(images)

    with pytest.raises(ConformanceError, match="no describe_one"):
        testing.check_descriptor(Bare())


def test_descriptor_whose_cells_are_not_where_u_v_say_fails():
    class Transposed(Grad):
        def describe(self, images):
            return [DenseDescriptors(d.desc.flip(2), d.u, d.v, d.image_size) for d in super().describe(images)]

    with pytest.raises(ConformanceError, match="recovered as"):
        testing.check_descriptor(Transposed())


def test_batch_dependent_descriptors_fail():
    class BatchNormed(Grad):  # normalises over the whole batch: an image's descriptors depend on the others
        def describe(self, images):
            out = super().describe(images)
            stack = torch.stack([d.desc for d in out])
            stack = (stack - stack.mean(0)) / (stack.std(0) + 1e-6) if len(out) > 1 else stack
            return [DenseDescriptors(x, d.u, d.v, d.image_size) for x, d in zip(stack, out)]

    with pytest.raises(ConformanceError, match="alone and in a batch"):
        testing.check_descriptor(BatchNormed())


def test_correspondence_returning_grid_cells_fails():
    from tkc_classic.argmax import ArgmaxCorrespondence

    class GridCells(ArgmaxCorrespondence):
        def match(self, goal, current, goal_uv):
            m = super().match(goal, current, goal_uv)
            return Matches(m.goal_uv, m.current_uv / 2.0, m.scores)  # the reference grid has stride 2

    testing.check_correspondence(ArgmaxCorrespondence())
    with pytest.raises(ConformanceError, match="keypoints found within"):
        testing.check_correspondence(GridCells())


def test_solver_returning_the_inverse_fails():
    from tkc_classic.solvers import RigidSolver

    class Inverse(RigidSolver):
        def solve(self, g, c, s):
            r = super().solve(g, c, s)
            return SolverResult(r.pose.inverse(), r.rms, r.inliers)

    with pytest.raises(ConformanceError, match="inverse"):
        testing.check_solver(Inverse())


def test_solver_claiming_a_tight_fit_for_a_wrong_motion_fails():
    from tkc_classic.solvers import RigidSolver

    class Overconfident(RigidSolver):
        def solve(self, g, c, s):
            return SolverResult(super().solve(g, c, s).pose, 0.0)  # hides the residual of the outliers

    testing.check_solver(RigidSolver())  # a large rms with outliers is honest
    with pytest.raises(ConformanceError, match="a wrong motion must come with a large rms"):
        testing.check_solver(Overconfident())


# ---- non-finite values: a stage returning NaN or inf fails the kit ---------------------------------

@pytest.mark.parametrize("pose,rms,expected", [
    ((math.nan, math.nan, math.nan), 0.0, "non-finite pose (nan, nan, nan) with rms 0.0 mm"),  # was "ok"
    ((math.nan, 0.0, 0.0), 0.0, "non-finite pose (nan, 0.0, 0.0) with rms 0.0 mm"),
    ((0.0, math.inf, 0.0), 0.0, "non-finite pose (0.0, inf, 0.0)"),
    ((0.0, 0.0, -math.inf), 0.0, "non-finite pose (0.0, 0.0, -inf)"),
    ((1.2, -0.7, 4.0), math.nan, "with rms nan mm"),
], ids=["all-nan", "x-nan", "z-inf", "theta-neg-inf", "rms-nan"])
def test_solver_returning_non_finite_values_fails(pose, rms, expected):
    class Bad:
        min_points = 2

        def solve(self, g, c, s):
            return SolverResult(Pose2D(*pose), rms)

    with pytest.raises(ConformanceError) as e:
        testing.check_solver(Bad())
    testing.assert_says(e, says=[expected, "a pose must be finite"])


def test_solver_with_nan_only_for_outliers_fails():
    """NaN where the outliers are is caught too (the first, clean check passes)."""
    from tkc_classic.solvers import RigidSolver

    class NanOnOutliers(RigidSolver):
        def solve(self, g, c, s):
            r = super().solve(g, c, s)
            return SolverResult(Pose2D(math.nan, math.nan, math.nan), 0.0) if len(g) > 8 else r

    with pytest.raises(ConformanceError) as e:
        testing.check_solver(NanOnOutliers())
    testing.assert_says(e, says=["12 pairs with 3 outliers", "non-finite pose"])


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_correspondence_returning_non_finite_locations_fails(value):
    from tkc_classic.argmax import ArgmaxCorrespondence

    class Bad(ArgmaxCorrespondence):
        def __init__(self, invalid):
            super().__init__()
            self.invalid = invalid

        def match(self, goal, current, goal_uv):
            m = super().match(goal, current, goal_uv)
            uv = np.asarray(m.current_uv, float).copy()
            uv[0] = value
            valid = np.r_[False, m.valid_mask[1:]] if self.invalid else m.valid
            return Matches(m.goal_uv, uv, m.scores, None, valid)

    with pytest.raises(ConformanceError) as e:
        testing.check_correspondence(Bad(invalid=False))
    text = testing.assert_says(e, key="current_uv", says="non-finite")
    assert re.search(r"\b1 of \d+ valid matches", text), text
    testing.check_correspondence(Bad(invalid=True))  # a match marked invalid may hold NaN


@pytest.mark.parametrize("field", ["desc", "u"])
def test_descriptor_returning_non_finite_values_fails(field):
    class Bad(Grad):
        def describe(self, images):
            out = super().describe(images)
            for d in out:
                t = getattr(d, field).clone()
                t.view(-1)[0] = math.nan
                setattr(d, field, t)
            return out

    with pytest.raises(ConformanceError) as e:
        testing.check_descriptor(Bad())
    testing.assert_says(e, key=f"DenseDescriptors.{field}", says="non-finite values")


def test_plugins_check_fails_non_finite_plugins(tmp_path, tkc_cli):
    """``tkc plugins --check`` on installed plugins returning NaN: each FAILED with the reason
    (before: the NaN solver was reported ok)."""
    from fault_helpers import nonfinite_site

    site = nonfinite_site(tmp_path / "site")
    c = tkc_cli(["plugins", "--check"], cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert c.returncode == 1 and "Traceback" not in c.stderr, c.stderr
    line = {l.split()[0]: l for l in c.stdout.splitlines() if l.startswith("  ")}
    assert "FAILED (solver): 8 exact pairs give the non-finite pose (nan, 0.0, 0.0)" in line["bad_solver"]
    assert "FAILED (correspondence): 16 of 16 valid matches have a non-finite current_uv" in line["bad_corr"]
    assert "FAILED (descriptor): describe: DenseDescriptors.desc holds non-finite values" in line["bad_desc"]
    for ok in ("sift", "argmax", "ransac", "rigid", "two_point"):
        assert line[ok].rstrip().endswith("ok"), line[ok]

class Cam(Sensor):
    def __init__(self, track=True, leak=False):
        self.track, self.leak, self.open = track, leak, False

    def connect(self):
        self.open = True
        if self.track:
            super().connect()

    def disconnect(self):
        if not self.leak:
            self.open = False
            super().disconnect()

    def capture(self):
        return np.zeros((24, 32, 3), np.uint8)


def test_device_lifecycle():
    testing.check_device(Cam())
    with pytest.raises(ConformanceError, match="is_connected is False after connect"):
        testing.check_device(Cam(track=False))
    with pytest.raises(ConformanceError, match="after disconnect"):
        testing.check_device(Cam(leak=True))

    class FloatCam(Cam):
        def capture(self):
            return np.zeros((24, 32, 3), np.float32)

    with pytest.raises(ConformanceError, match="uint8"):
        testing.check_device(FloatCam())


def test_robot_lifecycle_and_capabilities_are_protocols():
    from tkc.interfaces import Demonstrable, GroundTruth, KinematicOffset

    class Arm(Robot):  # declares no capability, has one: the methods make it KinematicOffset
        def grasp(self, width_mm): ...
        def release(self): ...
        def move_relative(self, command): ...
        def set_reference(self): ...
        def plane_offset(self): return Pose2D()

    a = Arm()
    testing.check_device(a)
    assert isinstance(a, KinematicOffset) and not isinstance(a, (Demonstrable, GroundTruth))


def test_the_field_check_passes_real_fields_and_catches_one_in_another_frame():
    import numpy as np

    from tkc import registry, testing

    good = registry.build("descriptor", {"name": "contact"})
    testing.check_field(good)
    testing.check_field(registry.build("descriptor", {"name": "ncc"}))  # projected descriptors

    class Mirrored:
        name = "mirrored"

        def describe(self, images):
            return good.describe(images)

        def describe_one(self, image):
            return good.describe_one(image)

        def field(self, image, background):  # the field of the image turned by 180 degrees
            return np.ascontiguousarray(good.field(image, background)[::-1, ::-1])

    with pytest.raises(testing.ConformanceError, match="does not move with the image"):
        testing.check_field(Mirrored())

    class NotFinite(Mirrored):
        def field(self, image, background):
            f = good.field(image, background).copy()
            f[0, 0, 0] = np.nan
            return f

    with pytest.raises(testing.ConformanceError, match="NaN or inf"):
        testing.check_field(NotFinite())


# ---- registered plugins: options, and a plugin's own errors are failures ---------------------------

@pytest.fixture
def site(tmp_path, monkeypatch):
    """A test-local site with the template plugin and ``plugins``' dist; configs registered anew."""
    from tkc import config, registry

    site = tmp_path / "site"
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(config, "_registered", False)
    monkeypatch.delenv(registry.PREFER_ENV, raising=False)
    return site


FAULTY = '''
from tkc.errors import HardwareError
from tkc.interfaces import Sensor
from tkc_classic_like import RigidLike

class Flaky(Sensor):
    """Not real hardware, yet its connect() raises HardwareError: a bug the kit must report."""
    profile = "gelsight_mini"  # the sensor's geometry
    def connect(self):
        raise HardwareError("the simulated camera is not responding")
    def capture(self):
        raise AssertionError

class Solver(RigidLike):
    def __init__(self, inlier_mm: float = 0.4):
        self.inlier_mm = inlier_mm
'''
RIGID_LIKE = '''
from tkc.geometry import fit_rigid
from tkc.interfaces import DisplacementSolver
from tkc.types import SolverResult

class RigidLike(DisplacementSolver):
    def solve(self, g, c, s):
        return SolverResult(*fit_rigid(g, c))
'''


def _faulty(site):
    from tkc_testing import fake_dist

    fake_dist(site, "faulty-plugins", {"tkc.sensor": {"flaky": "faulty.m:Flaky"},
                                       "tkc.solver": {"typo_solver": "faulty.m:Solver"},
                                       "tkc.conf": {"faulty": "faulty.conf"}},
              {"faulty/__init__.py": "", "faulty/m.py": FAULTY, "tkc_classic_like.py": RIGID_LIKE,
               "faulty/conf/__init__.py": "",
               "faulty/conf/solver/typo_solver.yaml": "name: typo_solver\ninlier_mmm: 0.3\n"})


def test_a_plugins_own_hardware_error_and_a_yaml_typo_fail_not_skip(site):
    _faulty(site)
    r = testing.check("sensor", "flaky")
    assert (r.status, r.check) == ("failed", "device") and re.search(r"HardwareError at .*faulty/m.py:\d+: the simulated camera", r.message), str(r)
    r = testing.check("solver", "typo_solver")
    assert (r.status, r.check) == ("failed", "build") and "has no option 'inlier_mmm'" in r.message, str(r)
    with pytest.raises(ConformanceError, match="inlier_mmm"):
        testing.assert_conforms("solver", "typo_solver")


def test_a_plugin_with_a_required_option_is_checked_with_options(site, tmp_path):
    from tkc_testing import install_template

    from tkc.demo import write_image

    install_template(site)
    r = testing.check("sensor", "template_folder")
    assert r.status == "skipped" and "needs the option(s) folder" in r.message and "options={'folder': ...}" in r.message
    frames = tmp_path / "frames"
    frames.mkdir()
    write_image(frames / "000.png", testing.textured_image())
    assert testing.check("sensor", "template_folder", options={"folder": str(frames)}).status == "ok"
    r = testing.check("sensor", "template_folder", options={"folder": str(tmp_path / "none")})
    assert r.status == "skipped" and "holds no PNG images" in r.message  # an input that is not here (InputError)
    testing.assert_conforms("solver", "template_trimmed")


def test_a_solver_returning_the_old_tuple_fails_naming_the_contract():
    from tkc_classic.solvers import RigidSolver

    class Old(RigidSolver):
        def solve(self, g, c, s):
            r = super().solve(g, c, s)
            return r.pose, r.rms

    with pytest.raises(ConformanceError) as e:
        testing.check_solver(Old())
    testing.assert_says(e, says=["returned a tuple", "return tkc.types.SolverResult(pose, rms, inliers)"])


def _inverse_warp(w: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.vstack([w, [0.0, 0.0, 1.0]]))[:2]


def test_moved_fields_are_the_goal_moved_by_the_known_warp():
    from tkc import alignment as al

    goal, cur, w = testing.moved_fields()
    s = al.score(goal, cur, w, 1)
    assert s.ncc > 0.99 and s.coverage > 0.8
    assert al.score(goal, cur, _inverse_warp(w), 1).ncc < 0.3


def test_assert_says_checks_the_facts_of_a_sentence_and_fails_without_them():
    from tkc.testing import assert_says

    msg = "loop.tau_mm must be > 0, got -1 (from the override loop.tau_mm=-1)"
    assert assert_says(msg, key="loop.tau_mm", value=-1, allowed="> 0", source="the override loop.tau_mm=-1") == msg
    assert_says(ValueError("descriptor 'sift' has no option 'strid'"), key="descriptor 'sift'", value="strid")
    for wrong in ({"key": "loop.tau"}, {"key": "tau_mm"}, {"value": 1}, {"value": -1.5}, {"allowed": ">= 0"},
                  {"source": "conf/x.yaml"}, {"says": "max_iters"}):
        with pytest.raises(AssertionError):
            assert_says(msg, **wrong)
    with pytest.raises(AssertionError, match="not one sentence"):
        assert_says("Traceback (most recent call last):\n  ValueError")
    with pytest.raises(AssertionError, match="the value 0.5"):
        assert_says("must be > 0, got 10.5", value=0.5)  # a value inside a longer number is not it
