"""The Taxim renderer with the shipped GelSight Mini calibration."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from tkc.errors import ConfigError
from tkc.types import Pose2D
from tkc_sim.optics import Renderer, load_calibration

TEXT = {"kind": "text"}

def test_shipped_calibration_is_the_real_mini():
    c = load_calibration()
    assert c.poly.shape == (3, 125, 125, 6)
    assert c.background.shape == (240, 320, 3) and c.background.dtype == np.uint8
    bg = c.background.astype(float)
    centre, corner = bg[100:140, 140:180].reshape(-1, 3).mean(0), bg[:20, :20].reshape(-1, 3).mean(0)
    # measured on real Minis: mauve centre (~130,111,144), dark teal corners (~36,77,74)
    assert centre[0] > 110 and centre[2] > 120 and corner[0] < 60 and corner[1] > corner[0]

def test_flat_gel_renders_as_background_and_contact_changes_colour():
    r = Renderer()
    assert torch.allclose(r.clean(torch.zeros(240, 320)), r.background)
    ind = torch.zeros(240, 320)
    ind[80:160, 100:220] = 0.5
    diff = r.contact_diff(ind)
    assert diff[118:122, 110:210].abs().max() < 1.0  # flat contact face: no colour change
    edge = diff[80:160, 95:105].abs().amax()
    assert edge > 30  # a slope lights up
    # each slope lights the channel facing it: left and right edges differ in colour
    left, right = diff[100:140, 96:104].mean((0, 1)), diff[100:140, 216:224].mean((0, 1))
    assert (left - right).abs().max() > 20

def test_the_gel_near_the_border_deforms_with_the_object_beyond_the_view_not_a_reflection():
    r = Renderer()
    m, big = r.margin_px, 120
    assert m >= 2.5 * 0.9 / 0.0634  # 2.5 x the widest deformation blur (0.9 mm)
    world = torch.zeros(240 + 2 * big, 320 + 2 * big)
    world[:, : big + 15] = 0.5  # a pressed face whose edge lies 15 px inside the view's left border
    reference = r.gel_surface(world)  # as if the gel and the object went on for 120 px
    with_margin = r.gel_surface(world[big - m: big + 240 + m, big - m: big + 320 + m])
    reflected = r.gel_surface(world[big: big + 240, big: big + 320])  # the view alone (taxim-mini-2)
    err, old = (with_margin - reference).abs().max(), (reflected - reference).abs().max()
    assert err < 1e-4 and old > 1e-3  # mm: the reflection moves the edge region by ~2 um, the margin not at all
    with pytest.raises(ConfigError, match="indentation of shape"):
        r.gel_surface(torch.zeros(240 + 2, 320 + 4))


def test_output_contract_and_noise_statistics():
    r = Renderer(noise_std=0.9, pattern_std=1.2, offset_std=1.2)
    rng = np.random.default_rng(0)
    z = torch.zeros(240, 320)
    r.new_capture(rng)
    a, b = r.render(z, rng), r.render(z, rng)
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    frame_std = (a.astype(float) - b).std() / np.sqrt(2)
    assert 0.7 <= frame_std <= 1.1
    r.new_capture(rng)
    c = r.render(z, rng)
    assert 1.6 <= (a.astype(float) - c).std() <= 3.0

def test_mjpg_round_trip_changes_little():
    rng = np.random.default_rng(0)
    plain = Renderer(noise_std=0, pattern_std=0, offset_std=0, gain_std=0)
    jpg = Renderer(noise_std=0, pattern_std=0, offset_std=0, gain_std=0, mjpg_quality=80)
    z = torch.zeros(240, 320)
    a, b = plain.render(z, rng).astype(float), jpg.render(z, rng).astype(float)
    assert 0 < np.abs(a - b).mean() < 3

def test_deterministic_per_seed(rig):
    def frames(seed):
        s, r = rig(TEXT, seed=seed)
        r.start_trial()
        return s.capture(), r.true_offset()

    (a, pa), (b, pb), (c, pc) = frames(3), frames(3), frames(4)
    assert np.array_equal(a, b) and pa == pb
    assert not np.array_equal(a, c) and pa != pc

def _phase_shift(a: np.ndarray, b: np.ndarray, bg: np.ndarray) -> tuple[float, float]:
    ga = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY).astype(np.float64) - cv2.cvtColor(bg, cv2.COLOR_RGB2GRAY)
    gb = cv2.cvtColor(b, cv2.COLOR_RGB2GRAY).astype(np.float64) - cv2.cvtColor(bg, cv2.COLOR_RGB2GRAY)
    win = cv2.createHanningWindow((320, 240), cv2.CV_64F)
    (du, dv), _ = cv2.phaseCorrelate(ga, gb, win)
    return du, dv

@pytest.mark.parametrize("obj, dx, dz, tol_px", [
    ({"kind": "gear"}, 1.0, 0.0, 0.2), ({"kind": "gear"}, 0.0, -0.8, 0.2), ({"kind": "gear"}, 0.33, 0.21, 0.2),
    (TEXT, 0.5, 0.7, 0.45),
])
def test_known_object_shift_gives_matching_image_shift(rig, obj, dx, dz, tol_px):
    s, r = rig(obj, sensor={"noise_std": 0.0, "pattern_std": 0.0, "offset_std": 0.0, "gain_std": 0.0},
               robot={"regrasp_noise": {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}, "press_depth_mm": [0.5, 0.5]})
    r.go_to_demonstration()
    a = s.capture()
    r.release()
    r.move_relative(Pose2D(dx, dz, 0.0))
    r.grasp(0.0)
    b = s.capture()
    bg = s.renderer.background.round().clamp(0, 255).to(torch.uint8).numpy()
    du, dv = _phase_shift(a, b, bg)
    # the gripper moved +x (image right) on the object: the object moves left in the image; +z is image up
    su, sv = s.world.calibration.mm_per_px
    assert du == pytest.approx(-dx / su, abs=tol_px)
    assert dv == pytest.approx(dz / sv, abs=tol_px)

def test_bad_options_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="noise_std"):
        Renderer(noise_std=-1)
    with pytest.raises(ConfigError, match="mjpg_quality"):
        Renderer(mjpg_quality=101)
    with pytest.raises(ConfigError, match="background"):
        Renderer(background=str(tmp_path / "nope.png"))
    with pytest.raises(ConfigError, match="calibration"):
        Renderer(calibration_file=str(tmp_path / "nope.npz"))

def test_own_background_frame(tmp_path):
    img = np.full((480, 640, 3), (10, 200, 30), np.uint8)  # BGR on disk
    cv2.imwrite(str(tmp_path / "bg.png"), img)
    r = Renderer(background=str(tmp_path / "bg.png"))
    assert r.background.shape == (240, 320, 3)
    assert r.background[120, 160].tolist() == pytest.approx([30, 200, 10], abs=1)

def test_render_cost_is_within_budget():
    """At most 50 ms of CPU per frame (single thread, so other jobs on the machine do not count)."""
    from tkc_sim.check import cpu_ms

    r = Renderer()
    ind = torch.zeros(240, 320)
    ind[60:200, 40:280] = 0.5
    rng = np.random.default_rng(0)
    assert cpu_ms(lambda: r.render(ind, rng), n=5) < 50.0


def test_sensor_restores_torch_threads_and_rejects_bad_options(rig):
    import torch as _torch

    before = _torch.get_num_threads()
    s, r = rig(sensor={"threads": 1})
    r.go_to_demonstration()
    s.capture()
    assert _torch.get_num_threads() == before
    with pytest.raises(ConfigError, match="threads"):
        rig(sensor={"threads": -1})
    with pytest.raises(ConfigError, match="supersample"):
        rig(sensor={"supersample": 0})
