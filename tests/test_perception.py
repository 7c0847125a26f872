"""Primitive fitting on synthetic point clouds (seeded RNG, ~2 mm Gaussian noise, outliers)."""
import time

import numpy as np
import pytest

pytest.importorskip("open3d")
pytest.importorskip("scipy")

from agm_services.perception.fitting import (
    Cylinder,
    Plane,
    Sphere,
    fit_cylinder,
    fit_plane,
    fit_sphere,
    segment_planes,
)

NOISE = 0.002  # 2 mm


def _rng(seed=0):
    return np.random.default_rng(seed)


def _with_outliers(rng, pts, fraction=0.05, pad=0.05):
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    out = rng.uniform(lo, hi, size=(int(len(pts) * fraction), 3))
    cloud = np.vstack([pts, out])
    return cloud[rng.permutation(len(cloud))]


def _angle_deg(a, b):
    c = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(min(1.0, c))))


def _plane_points(rng, normal, point, n, size=1.0):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    uv = rng.uniform(-size / 2, size / 2, size=(n, 2))
    pts = np.asarray(point) + uv[:, :1] * e1 + uv[:, 1:] * e2
    return pts + rng.normal(0, NOISE, size=pts.shape)


def _cylinder_points(rng, center, axis, radius, height, n):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    th = rng.uniform(0, 2 * np.pi, n)
    t = rng.uniform(-height / 2, height / 2, n)
    pts = (np.asarray(center) + np.outer(t, axis)
           + radius * (np.outer(np.cos(th), e1) + np.outer(np.sin(th), e2)))
    return pts + rng.normal(0, NOISE, size=pts.shape)


# --------------------------------------------------------------------------- planes

def test_fit_plane_tilted_with_outliers():
    rng = _rng(1)
    normal = np.array([0.2, -0.3, 1.0])
    normal /= np.linalg.norm(normal)
    point = np.array([0.1, 0.2, 0.8])
    pts = _with_outliers(rng, _plane_points(rng, normal, point, 5000), 0.2)
    plane = fit_plane(pts, distance=0.01)
    assert isinstance(plane, Plane)
    assert np.isclose(np.linalg.norm(plane.normal), 1.0)
    assert _angle_deg(plane.normal, normal) < 1.0
    assert plane.normal @ np.array([0, 0, 1.0]) > 0  # sign convention: points up
    assert abs(plane.distance(point[None])[0]) < 0.002
    assert len(plane.inliers) >= 4800
    assert plane.rms < 0.004


def test_fit_plane_sign_convention_flipped_input():
    rng = _rng(2)
    pts = _plane_points(rng, [0, 0, -1.0], [0, 0, 0.5], 2000)
    plane = fit_plane(pts)
    assert plane.normal[2] > 0.99
    assert abs(plane.d + 0.5) < 0.002


def test_fit_plane_is_deterministic_for_a_seed():
    rng = _rng(3)
    pts = _with_outliers(rng, _plane_points(rng, [0, 1.0, 1.0], [0, 0, 0], 3000), 0.3)
    a, b = fit_plane(pts, seed=7), fit_plane(pts, seed=7)
    assert np.array_equal(a.inliers, b.inliers)
    assert np.allclose(a.normal, b.normal)


def test_fit_plane_50k_points_is_fast():
    rng = _rng(4)
    pts = _with_outliers(rng, _plane_points(rng, [0, 0, 1.0], [0, 0, 0], 45000, 3.0), 0.1)
    fit_plane(pts)  # warm-up
    t0 = time.perf_counter()
    plane = fit_plane(pts)
    elapsed = time.perf_counter() - t0
    assert _angle_deg(plane.normal, [0, 0, 1]) < 1.0
    assert elapsed < 1.0  # ~20-60 ms expected; generous for loaded CI machines


def test_segment_planes_floor_and_walls():
    rng = _rng(5)
    floor = _plane_points(rng, [0, 0, 1], [0, 0, 0], 4000, 4.0)
    wall_x = _plane_points(rng, [1, 0, 0], [2.0, 0, 1.0], 3000, 2.0)
    wall_y = _plane_points(rng, [0, 1, 0], [0, 2.0, 1.0], 2500, 2.0)
    wall_mx = _plane_points(rng, [-1, 0, 0], [-2.0, 0, 1.0], 2000, 2.0)
    pts = _with_outliers(rng, np.vstack([floor, wall_x, wall_y, wall_mx]), 0.05)
    planes = segment_planes(pts, max_planes=6, distance=0.01, min_inliers=500)
    assert len(planes) == 4
    expected = {  # normal (with the sign convention), offset d
        "floor": (np.array([0, 0, 1.0]), 0.0),
        "wall_x": (np.array([1.0, 0, 0]), -2.0),
        "wall_y": (np.array([0, 1.0, 0]), -2.0),
        "wall_mx": (np.array([-1.0, 0, 0]), -2.0),
    }
    found = set()
    for plane in planes:
        for name, (n, d) in expected.items():
            if _angle_deg(plane.normal, n) < 1.0 and plane.normal @ n > 0:
                assert abs(plane.d - d) < 0.003, (name, plane.d)
                found.add(name)
    assert found == set(expected)
    # disjoint inlier sets over the original indices, largest plane first
    all_idx = np.concatenate([p.inliers for p in planes])
    assert len(all_idx) == len(np.unique(all_idx))
    assert len(planes[0].inliers) >= len(planes[1].inliers)


def test_segment_planes_stops_on_min_inliers():
    rng = _rng(6)
    pts = _with_outliers(rng, _plane_points(rng, [0, 0, 1], [0, 0, 0], 2000), 0.05)
    planes = segment_planes(pts, max_planes=5, min_inliers=500)
    assert len(planes) == 1


# --------------------------------------------------------------------------- spheres

def test_fit_sphere_with_noise_and_outliers():
    rng = _rng(7)
    center, radius = np.array([0.3, -0.2, 0.9]), 0.05
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 0] < 0.3]  # partial view, as from one camera
    pts = center + radius * d + rng.normal(0, NOISE, size=d.shape)
    pts = _with_outliers(rng, pts, 0.05)
    sphere = fit_sphere(pts)
    assert isinstance(sphere, Sphere)
    assert np.linalg.norm(sphere.center - center) < 0.003
    assert abs(sphere.radius - radius) < 0.002
    assert sphere.rms < 0.004


# --------------------------------------------------------------------------- cylinders

def test_fit_cylinder_mug_vertical_hint():
    rng = _rng(8)
    center, radius, height = np.array([0.5, 0.1, 0.80]), 0.04, 0.10
    pts = _with_outliers(rng, _cylinder_points(rng, center, [0, 0, 1], radius, height, 3000), 0.05)
    cyl = fit_cylinder(pts, axis_hint=(0, 0, 1))
    assert isinstance(cyl, Cylinder)
    assert np.linalg.norm(cyl.axis_point - center) < 0.003
    assert abs(cyl.radius - radius) < 0.002
    assert _angle_deg(cyl.axis_dir, [0, 0, 1]) < 2.0
    assert cyl.axis_dir[2] > 0
    assert abs(cyl.height - height) < 0.005
    assert cyl.rms < 0.004


def test_fit_cylinder_tilted_without_hint():
    rng = _rng(9)
    axis = np.array([0.3, 0.2, 1.0])
    axis /= np.linalg.norm(axis)
    center, radius, height = np.array([-0.2, 0.4, 0.5]), 0.04, 0.15
    pts = _with_outliers(rng, _cylinder_points(rng, center, axis, radius, height, 3000), 0.03)
    cyl = fit_cylinder(pts)
    assert _angle_deg(cyl.axis_dir, axis) < 1.0
    assert np.linalg.norm(cyl.axis_point - center) < 0.003
    assert abs(cyl.radius - radius) < 0.002


def test_table_top_plane_and_cylinder_edge():
    """Round table: a disk top (r = 0.5 m at z = 0.75 m) plus a 3 cm cylindrical rim below it."""
    rng = _rng(10)
    z_top, r_table, center_xy = 0.75, 0.5, np.array([1.0, -0.5])
    rad = r_table * np.sqrt(rng.uniform(0, 1, 6000))
    th = rng.uniform(0, 2 * np.pi, 6000)
    disk = np.column_stack([center_xy[0] + rad * np.cos(th), center_xy[1] + rad * np.sin(th),
                            np.full(6000, z_top)])
    disk += rng.normal(0, NOISE, size=disk.shape)
    rim = _cylinder_points(rng, [center_xy[0], center_xy[1], z_top - 0.025], [0, 0, 1],
                           r_table, 0.03, 3000)
    pts = _with_outliers(rng, np.vstack([disk, rim]), 0.03)

    top = fit_plane(pts, distance=0.008)
    assert _angle_deg(top.normal, [0, 0, 1]) < 1.0
    assert abs(-top.d - z_top) < 0.002

    rest = np.delete(pts, top.inliers, axis=0)
    rest = rest[rest[:, 2] < z_top]  # below the top: the rim (and a few outliers)
    edge = fit_cylinder(rest, axis_hint=(0, 0, 1), refine_axis=False)
    assert np.linalg.norm(edge.axis_point[:2] - center_xy) < 0.003
    assert abs(edge.radius - r_table) < 0.002
    assert np.allclose(edge.axis_dir, [0, 0, 1])


# --------------------------------------------------------------------------- errors

@pytest.mark.parametrize("fit", [fit_plane, fit_sphere, fit_cylinder, segment_planes])
def test_two_points_raise(fit):
    with pytest.raises(ValueError, match="at least"):
        fit(np.array([[0, 0, 0], [1.0, 0, 0]]))


@pytest.mark.parametrize("bad", [np.zeros((10, 2)), np.zeros(9), [[0, 0, np.nan]] * 10])
def test_bad_shapes_raise(bad):
    with pytest.raises(ValueError):
        fit_plane(bad)


def test_degenerate_inputs_raise():
    line = np.outer(np.linspace(0, 1, 50), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="degenerate"):
        fit_plane(line)
    with pytest.raises(ValueError, match="degenerate"):
        fit_cylinder(line)
    flat = np.column_stack([np.random.default_rng(0).uniform(size=(50, 2)), np.zeros(50)])
    with pytest.raises(ValueError, match="degenerate"):
        fit_sphere(flat)
    with pytest.raises(ValueError, match="degenerate"):
        fit_plane(np.zeros((20, 3)))
