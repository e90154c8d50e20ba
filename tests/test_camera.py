"""Pinhole projection and the point interaction matrix (ViSP / Corke convention, pixels)."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from oracles import point_interaction_matrix, project
from wbc.core.camera import Intrinsics
from wbc.base.errors import CameraError


def test_default_intrinsics_are_the_papers_estimate():
    K = Intrinsics()
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (256, 256, 280.0, 280.0, 128.0, 128.0)
    assert np.degrees(K.horizontal_fov()) == pytest.approx(49.1, abs=0.05)


def test_projection_axes_right_and_down():
    K = Intrinsics()
    uv = project(np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 1.0]]), K)
    np.testing.assert_allclose(uv, [[128, 128], [156, 128], [128, 156]])


@pytest.mark.parametrize("Z", [0.0, -0.5, np.nan])
def test_point_behind_camera_is_refused(Z):
    with pytest.raises(CameraError, match="Z = "):
        point_interaction_matrix(100.0, 120.0, Z, 280.0, 280.0, 128.0, 128.0)
    with pytest.raises(CameraError, match="behind the camera"):
        project(np.array([[0.1, 0.2, Z]]), Intrinsics())


@settings(max_examples=200, deadline=None)
@given(
    X=st.floats(-0.5, 0.5), Y=st.floats(-0.5, 0.5), Z=st.floats(0.3, 3.0),
    fx=st.floats(100, 900), fy=st.floats(100, 900), cx=st.floats(0, 300), cy=st.floats(0, 300),
)
def test_interaction_matrix_matches_finite_difference_projection(X, Y, Z, fx, fy, cx, cy):
    """d(u, v)/dt for a static point under a camera twist [v; w] in the camera frame."""
    K = Intrinsics(640, 480, fx, fy, cx, cy)
    P = np.array([X, Y, Z])
    u, v = project(P[None], K)[0]
    L = point_interaction_matrix(u, v, Z, fx, fy, cx, cy)
    h = 1e-6
    fd = np.empty((2, 6))
    for k in range(6):
        tw = np.zeros(6)
        tw[k] = h
        # the camera moves by exp(tw) (twist in its own frame): the point, seen from the moved camera
        plus = pin.exp6(pin.Motion(tw)).actInv(P)
        minus = pin.exp6(pin.Motion(-tw)).actInv(P)
        fd[:, k] = (project(plus[None], K)[0] - project(minus[None], K)[0]) / (2 * h)
    np.testing.assert_allclose(L, fd, rtol=1e-6, atol=1e-6 * np.abs(L).max())
