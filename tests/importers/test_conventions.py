"""Makers' angles to the project's frames, checked against directions worked out by hand (not just inverses)."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.flight import Camera
from aeromap_fg.importers import conventions as cv


def _dir(heading_deg, elevation_deg=0.0):
    """ENU unit vector at a compass heading (clockwise from north) and an elevation above the horizon."""
    h, el = np.radians(heading_deg), np.radians(elevation_deg)
    return np.array([np.sin(h) * np.cos(el), np.cos(h) * np.cos(el), np.sin(el)])


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0])
def test_body_heading_points_the_nose(heading):
    R = cv.R_world_body_from_body_attitude(heading, 0.0, 0.0)
    np.testing.assert_allclose(R[:, 0], _dir(heading), atol=1e-12)  # body x = nose
    np.testing.assert_allclose(R[:, 1], _dir(heading - 90.0), atol=1e-12)  # body y = left wing
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(cv.body_attitude_from_R_world_body(R), [heading % 360, 0, 0], atol=1e-9)


def test_body_pitch_up_and_roll_right():
    R = cv.R_world_body_from_body_attitude(0.0, 10.0, 0.0)
    assert R[2, 0] > 0.17  # nose up
    R = cv.R_world_body_from_body_attitude(0.0, 0.0, 10.0)
    assert R[2, 1] > 0.17  # right wing down = left wing (body y) up


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0])
@pytest.mark.parametrize("pitch", [-90.0, -60.0])
def test_camera_attitude_axes(heading, pitch):
    R = cv.R_world_camera_from_camera_attitude(heading, pitch, 0.0)
    np.testing.assert_allclose(R[:, 2], _dir(heading, pitch), atol=1e-12)  # optical axis
    np.testing.assert_allclose(R[:, 0], _dir(heading + 90.0), atol=1e-12)  # image right: to the right of the heading
    np.testing.assert_allclose(-R[:, 1], _dir(heading, 90.0 + pitch), atol=1e-12)  # image top: ahead when nadir
    assert cv.camera_heading(R) == pytest.approx(heading % 360, abs=1e-9)
    back = cv.camera_attitude_from_R_world_camera(R)
    np.testing.assert_allclose(cv.R_world_camera_from_camera_attitude(*back), R, atol=1e-12)
    if pitch == -60.0:
        np.testing.assert_allclose(back, [heading % 360, pitch, 0.0], atol=1e-9)


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0])
@pytest.mark.parametrize("pitch", [-90.0, -60.0])
def test_project_gimbal_angles(heading, pitch):
    """Level body along the heading: the project's gimbal pitch is 0 at nadir, -30 at DJI -60 (tilted forward)."""
    cam = Camera(64, 48, np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]))
    R_wb = cv.level_body_rotation(heading)
    R_wc = cv.R_world_camera_from_camera_attitude(heading, pitch, 0.0)
    rpy = cv.gimbal_rpy_from_rotations(R_wb, R_wc, cam)
    np.testing.assert_allclose(rpy, [0.0, -90.0 - pitch, 0.0], atol=1e-9)
    np.testing.assert_allclose(R_wb @ cam.T_body_camera(rpy)[:3, :3], R_wc, atol=1e-12)


def test_random_round_trips():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(200, random_state=1).as_matrix()
    np.testing.assert_allclose(cv.R_world_body_from_body_attitude(*cv.body_attitude_from_R_world_body(R).T), R, atol=1e-10)
    np.testing.assert_allclose(cv.R_world_camera_from_camera_attitude(*cv.camera_attitude_from_R_world_camera(R).T), R, atol=1e-10)
    ypr = cv.camera_attitude_from_R_world_camera(R)
    assert np.all(np.abs(ypr[:, 2]) <= 90.0 + 1e-9) and np.all((ypr[:, 0] >= 0) & (ypr[:, 0] < 360))


def test_course_over_ground():
    e = np.array([0.0, 10.0, 20.0])
    np.testing.assert_allclose(cv.heading_from_track(e, np.zeros(3)), 90.0)
    np.testing.assert_allclose(cv.heading_from_track(np.zeros(3), -e), 180.0)
