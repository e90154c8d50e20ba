"""Rendered cameras (wbc.lab.render): the detector on images drawn here, its failure cases, and short
rendered runs on both plants against the true projection."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import wbc
from conftest import robot
from wbc.base.errors import InputError
from wbc.lab.log import summarize
from wbc.lab.render import PALETTE, RenderedCameras, detect
from wbc.lab.sim import run

SIZE = (96, 128)


def drawn(dots, size=SIZE, background=(255, 255, 255), covers=()):
    """An image with anti-aliased discs (centre u, v px; radius px; palette index), drawn by 8 x 8
    supersampling of each pixel, and grey rectangles (u0, v0, u1, v1) drawn over them."""
    h, w = size
    s = 8
    v, u = (np.mgrid[0:h * s, 0:w * s] + 0.5) / s
    img = np.ones((h * s, w * s, 3)) * np.array(background) / 255.0
    for (cu, cv, r, j) in dots:
        inside = (u - cu) ** 2 + (v - cv) ** 2 <= r * r
        img[inside] = PALETTE[j]
    for (u0, v0, u1, v1) in covers:
        img[(u >= u0) & (u < u1) & (v >= v0) & (v < v1)] = 0.5
    img = img.reshape(h, s, w, s, 3).mean(axis=(1, 3))
    return np.round(img * 255).astype(np.uint8)


@pytest.mark.parametrize("centre", [(40.3, 30.7), (71.55, 52.05), (20.0, 80.5)])
def test_a_disc_centre_is_found_to_a_twentieth_of_a_pixel(centre):
    got = detect(drawn([(*centre, 4.2, 0), (100.0, 20.0, 3.0, 2)]), 3)
    np.testing.assert_allclose(got[0], centre, atol=0.05)
    np.testing.assert_allclose(got[2], (100.0, 20.0), atol=0.05)
    assert np.isnan(got[1]).all()                                  # the green dot is not there


def test_a_dot_cut_by_the_border_half_hidden_or_split_is_not_measured():
    cut = detect(drawn([(2.0, 40.0, 4.0, 0)]), 1)
    half = detect(drawn([(60.0, 40.0, 5.0, 0)], covers=[(60.0, 30.0, 70.0, 50.0)]), 1)
    split = detect(drawn([(60.0, 40.0, 5.0, 0)], covers=[(59.0, 30.0, 61.0, 50.0)]), 1)
    merged = detect(drawn([(60.0, 40.0, 5.0, 0), (63.0, 40.0, 5.0, 1)]), 2)   # green drawn over red
    tiny = detect(drawn([(60.0, 40.0, 0.5, 0)]), 1)
    for case in (cut, half, split, tiny):
        assert np.isnan(case).all()
    assert np.isnan(merged[0]).all() and np.isfinite(merged[1]).all()


def test_no_opengl_is_refused_in_one_line_naming_the_package(monkeypatch):
    import mujoco

    def broken(*a, **k):
        raise RuntimeError("no OSMesa")

    monkeypatch.setattr(mujoco, "Renderer", broken)
    rob = robot("titan8")
    st = wbc.State.standing(rob).refit()
    with pytest.raises(InputError, match="libosmesa6") as info:
        RenderedCameras(rob, wbc.load_scenario().plant, st.q, 0.0, np.array([[1.0, 0.0, 0.2]]), np.eye(3))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
def test_rendered_features_are_the_true_projection_within_a_third_of_a_pixel(plant, osmesa):
    sc = wbc.load_scenario().with_plant(plant).with_camera("rendered").with_duration(1.0)
    res = run(robot("titan8"), sc)
    s = summarize(res)
    assert s["detection_error_rms_px"] <= 0.3
    assert np.isfinite(res.detection_error).all()                   # every dot seen throughout
    assert res.frames.shape[0] >= 2 and res.frames.shape[1:] == (2, 256, 256, 3)
    assert res.frames.dtype == np.uint8 and res.frames.std() > 10  # images, not blanks


def test_more_dots_than_colours_are_refused(osmesa):
    sc = wbc.load_scenario().with_camera("rendered")
    pts = np.array([[0.01 * i, 0.0] for i in range(len(PALETTE) + 1)])
    with pytest.raises(InputError, match="at most"):
        run(robot("titan8"), replace(sc, target_points=pts).with_duration(0.1))


def test_a_small_cover_is_measured_with_the_bias_the_module_states():
    """wbc.lab.render's doc: a tenth of the diameter covered biases the centroid by ~0.25 px, 15 % by
    ~0.64 px (radius 5 px), and both are still measured."""
    tenth = detect(drawn([(60.0, 40.0, 5.0, 0)], covers=[(64.0, 30.0, 70.0, 50.0)]), 1)[0]
    more = detect(drawn([(60.0, 40.0, 5.0, 0)], covers=[(63.5, 30.0, 70.0, 50.0)]), 1)[0]
    assert 0.2 <= 60.0 - tenth[0] <= 0.3 and 0.6 <= 60.0 - more[0] <= 0.7


def test_the_recording_carries_the_rendered_images_and_the_contact_forces(osmesa):
    import json
    import re

    from wbc.app.export import render_html

    sc = wbc.load_scenario().with_plant("mujoco").with_camera("rendered").with_duration(0.5)
    res = run(robot("titan8"), sc)
    page = render_html(res)
    rec = json.loads(re.search(r"window\.wbc_recording = (\{.*?\});</script>", page, re.S).group(1))
    meta, steps = rec["messages"][0], rec["messages"][1:]
    assert [f"/meshcat/forces/{i}" for i in range(4)] == [p for p in meta["moving"] if "forces" in p]
    with_images = [s for s in steps if "frames" in s]
    assert [s["k"] for s in with_images] == res.frame_steps.tolist()
    assert all(len(s["frames"]) == 2 and s["frames"][0].startswith("data:image/png;base64,") for s in with_images)
    # an arrow's matrix stretches the unit cylinder to 0.5 m per the robot's weight
    i = meta["moving"].index("/meshcat/forces/0")
    M = np.array(steps[-1]["m"][16 * i:16 * i + 16]).reshape(4, 4).T
    weight = float(res.contact_force[-1].sum(axis=0)[2])
    assert np.linalg.norm(M[:3, 1]) == pytest.approx(0.5 * np.linalg.norm(res.contact_force[-1, 0]) / weight, rel=0.05)
