"""Primitive fitting on point clouds: planes (Open3D RANSAC + SVD), spheres and cylinders
(algebraic / PCA start + ``scipy.optimize.least_squares`` refinement).

All functions take an ``(N, 3)`` array-like of points in metres and return frozen dataclasses.
Open3D is imported lazily (only the plane functions and cylinder axis estimation from normals
need it), so ``fit_sphere`` and ``fit_cylinder(axis_hint=...)`` work without it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Plane",
    "Sphere",
    "Cylinder",
    "fit_plane",
    "fit_sphere",
    "fit_cylinder",
    "segment_planes",
]

UP = (0.0, 0.0, 1.0)


# --------------------------------------------------------------------------- results

@dataclass(frozen=True)
class Plane:
    """Plane ``normal . x + d = 0`` with unit ``normal``; ``inliers`` index the input points."""

    normal: np.ndarray
    d: float
    inliers: np.ndarray = field(repr=False)
    rms: float = 0.0

    def distance(self, points) -> np.ndarray:
        """Signed distance of each point to the plane."""
        return np.asarray(points, dtype=float) @ self.normal + self.d


@dataclass(frozen=True)
class Sphere:
    center: np.ndarray
    radius: float
    rms: float
    inliers: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0, dtype=np.int64))


@dataclass(frozen=True)
class Cylinder:
    """Finite cylinder: ``axis_point`` is the middle of the inlier extent along ``axis_dir``."""

    axis_point: np.ndarray
    axis_dir: np.ndarray
    radius: float
    height: float
    rms: float
    inliers: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0, dtype=np.int64))

    @property
    def bottom(self) -> np.ndarray:
        return self.axis_point - 0.5 * self.height * self.axis_dir

    @property
    def top(self) -> np.ndarray:
        return self.axis_point + 0.5 * self.height * self.axis_dir


# --------------------------------------------------------------------------- helpers

def _as_points(points, minimum: int, what: str) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: points must be a numeric (N, 3) array") from exc
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{what}: points must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{what}: points contain NaN or infinite values")
    if len(pts) < minimum:
        raise ValueError(f"{what}: need at least {minimum} points, got {len(pts)}")
    return pts


def _unit(v, what: str = "vector") -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"{what} must be a non-zero 3-vector")
    return v / n


def _check_spread(pts: np.ndarray, rank: int, what: str, tol: float = 1e-9) -> np.ndarray:
    """Raise if the points span fewer than ``rank`` dimensions; return the singular values."""
    centred = pts - pts.mean(axis=0)
    # singular values of the centred points via the 3x3 scatter matrix (cheap for large N)
    s = np.sqrt(np.clip(np.linalg.eigvalsh(centred.T @ centred)[::-1], 0.0, None))
    scale = max(s[0], 1e-300)
    if s[0] < tol or (rank > 1 and s[rank - 1] / scale < 1e-6):
        names = {1: "all points coincide", 2: "points are collinear", 3: "points are coplanar"}
        raise ValueError(f"{what}: degenerate input ({names.get(rank, 'degenerate')})")
    return s


def _orthonormal_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2


def _orient(normal: np.ndarray, d: float, up: np.ndarray) -> tuple[np.ndarray, float]:
    """Sign convention: normal . up > 0 unless the plane is (near) vertical (|normal . up| < 0.1),
    in which case d <= 0 (the normal points from the origin towards the plane)."""
    c = float(normal @ up)
    if abs(c) >= 0.1:
        flip = c < 0
    else:
        flip = d > 0
    return (-normal, -d) if flip else (normal, d)


def _orient_axis(a: np.ndarray, up: np.ndarray) -> np.ndarray:
    c = float(a @ up)
    if abs(c) > 1e-6:
        return a if c > 0 else -a
    k = int(np.argmax(np.abs(a)))
    return a if a[k] > 0 else -a


def _robust_scale(res: np.ndarray, floor: float = 1e-4) -> float:
    mad = np.median(np.abs(res - np.median(res)))
    return max(1.4826 * float(mad), floor)


# --------------------------------------------------------------------------- planes

def _o3d():
    try:
        import open3d as o3d
    except ImportError as exc:  # pragma: no cover - exercised only where open3d is absent
        raise ImportError(
            "agm_services.perception.fitting needs open3d (pip install open3d-cpu; on Debian it also needs "
            "the libusb-1.0-0 package) for plane segmentation and normal estimation"
        ) from exc
    return o3d


def _ransac_plane(pts: np.ndarray, distance: float, iterations: int, seed: int):
    o3d = _o3d()
    o3d.utility.random.seed(int(seed))
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(pts, dtype=np.float64)))
    model, inliers = cloud.segment_plane(
        distance_threshold=float(distance), ransac_n=3, num_iterations=int(iterations)
    )
    return model.numpy().astype(float), inliers.numpy().astype(np.int64)


def svd_plane(pts: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares plane (smallest principal direction); None if the points are collinear."""
    c = pts.mean(axis=0)
    centred = pts - c
    w, v = np.linalg.eigh(centred.T @ centred)  # = SVD of the centred points, smallest first
    if w[1] <= 1e-12 * max(w[2], 1e-300):
        return None
    n = v[:, 0]
    return n, -float(n @ c)


def fit_plane(points, distance: float = 0.01, iterations: int = 1000, seed: int = 0,
              up=UP) -> Plane:
    """Dominant plane by Open3D RANSAC, refined by SVD least squares on its inliers.

    ``distance`` is the inlier threshold in metres. The returned normal is a unit vector with
    ``normal . up > 0`` (for non-vertical planes) or ``d <= 0`` (vertical planes).
    ``inliers`` are the indices of input points within ``distance`` of the refined plane.
    """
    pts = _as_points(points, 3, "fit_plane")
    if distance <= 0:
        raise ValueError("fit_plane: distance must be positive")
    if iterations < 1:
        raise ValueError("fit_plane: iterations must be >= 1")
    _check_spread(pts, 2, "fit_plane")
    up = _unit(up, "up")
    model, inliers = _ransac_plane(pts, distance, iterations, seed)
    if len(inliers) < 3 or not np.all(np.isfinite(model)) or np.linalg.norm(model[:3]) < 1e-12:
        raise ValueError("fit_plane: RANSAC found no plane")
    normal = model[:3] / np.linalg.norm(model[:3])
    d = float(model[3] / np.linalg.norm(model[:3]))
    # Refine on the RANSAC inliers, then re-select inliers with the refined plane (twice).
    for _ in range(2):
        ref = svd_plane(pts[inliers]) if len(inliers) >= 3 else None
        if ref is None:
            break
        n_ref, d_ref = ref
        if n_ref @ normal < 0:
            n_ref, d_ref = -n_ref, -d_ref
        normal, d = n_ref, d_ref
        new = np.flatnonzero(np.abs(pts @ normal + d) <= distance)
        if len(new) < 3:
            break
        inliers = new
    normal, d = _orient(normal, d, up)
    res = pts[inliers] @ normal + d
    return Plane(normal=normal, d=float(d), inliers=inliers,
                 rms=float(np.sqrt(np.mean(res ** 2))))


def segment_planes(points, max_planes: int = 5, distance: float = 0.01, iterations: int = 1000,
                   min_inliers: int = 100, seed: int = 0, up=UP) -> list[Plane]:
    """Repeated RANSAC: find the dominant plane, remove its inliers, repeat.

    Stops after ``max_planes`` planes, or when fewer than ``min_inliers`` points remain or the
    best plane has fewer than ``min_inliers`` inliers. Each ``Plane.inliers`` indexes the
    *original* ``points`` array, and the sets are disjoint. Planes come largest first.
    """
    pts = _as_points(points, 3, "segment_planes")
    if max_planes < 1:
        raise ValueError("segment_planes: max_planes must be >= 1")
    min_inliers = max(int(min_inliers), 3)
    remaining = np.arange(len(pts))
    planes: list[Plane] = []
    for k in range(max_planes):
        if len(remaining) < min_inliers:
            break
        try:
            plane = fit_plane(pts[remaining], distance, iterations, seed + k, up)
        except ValueError:
            break
        if len(plane.inliers) < min_inliers:
            break
        planes.append(Plane(normal=plane.normal, d=plane.d, inliers=remaining[plane.inliers],
                            rms=plane.rms))
        remaining = np.delete(remaining, plane.inliers)
    return planes


# --------------------------------------------------------------------------- spheres

def _algebraic_ball(pts: np.ndarray, what: str, shape: str) -> tuple[np.ndarray, float]:
    """Linear least-squares circle (2-D) or sphere (3-D): |p|^2 = 2 c.p + (r^2 - |c|^2)."""
    dim = pts.shape[1]
    a = np.column_stack([2.0 * pts, np.ones(len(pts))])
    b = np.sum(pts ** 2, axis=1)
    sol, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
    if rank < dim + 1:
        why = "points are coplanar" if dim == 3 else "cross-section is collinear"
        raise ValueError(f"{what}: degenerate input ({why})")
    c = sol[:dim]
    r2 = sol[dim] + c @ c
    if not np.isfinite(r2) or r2 <= 0:
        raise ValueError(f"{what}: degenerate input (no real {shape})")
    return c, float(np.sqrt(r2))


def _algebraic_sphere(pts: np.ndarray) -> tuple[np.ndarray, float]:
    return _algebraic_ball(pts, "fit_sphere", "sphere")


def fit_sphere(points, loss: str = "soft_l1") -> Sphere:
    """Sphere by algebraic (Kasa) fit, then geometric ``least_squares`` refinement.

    The refinement uses a robust loss (``soft_l1`` by default) scaled from the residual MAD, then
    a plain least-squares pass on the inliers (|residual| < 3 sigma). ``rms`` is over inliers.
    """
    from scipy.optimize import least_squares

    pts = _as_points(points, 4, "fit_sphere")
    _check_spread(pts, 3, "fit_sphere")
    c0, r0 = _algebraic_sphere(pts)

    def residuals(p, x):
        return np.linalg.norm(x - p[:3], axis=1) - p[3]

    p = np.append(c0, r0)
    scale = _robust_scale(residuals(p, pts))
    p = least_squares(residuals, p, args=(pts,), loss=loss, f_scale=scale).x
    res = residuals(p, pts)
    sigma = _robust_scale(res, floor=1e-6)
    inliers = np.flatnonzero(np.abs(res) <= 3.0 * sigma)
    if len(inliers) >= 4:
        p = least_squares(residuals, p, args=(pts[inliers],)).x
        res = residuals(p, pts)
        inliers = np.flatnonzero(np.abs(res) <= 3.0 * sigma)
    sel = res[inliers] if len(inliers) else res
    return Sphere(center=p[:3].copy(), radius=float(abs(p[3])),
                  rms=float(np.sqrt(np.mean(sel ** 2))), inliers=inliers)


# --------------------------------------------------------------------------- cylinders

def _axis_from_normals(pts: np.ndarray, knn: int = 20) -> np.ndarray:
    """Cylinder axis ~ the direction most perpendicular to all surface normals."""
    o3d = _o3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=min(knn, len(pts) - 1)))
    n = np.asarray(cloud.normals)
    w, v = np.linalg.eigh(n.T @ n)
    return v[:, 0]


def _circle_2d(uv: np.ndarray) -> tuple[np.ndarray, float]:
    return _algebraic_ball(uv, "fit_cylinder", "circle")


def fit_cylinder(points, axis_hint=None, refine_axis: bool = True, loss: str = "soft_l1",
                 up=UP) -> Cylinder:
    """Cylinder by initial axis + circle fit, then ``least_squares`` on distance-to-axis minus r.

    The initial axis is ``axis_hint`` (e.g. ``(0, 0, 1)`` for mugs and table edges) if given,
    otherwise estimated from surface normals (Open3D), falling back to PCA. With
    ``refine_axis=False`` the axis stays exactly the hint. ``axis_dir`` is oriented with
    ``axis_dir . up > 0``; ``axis_point`` is the middle of the inlier extent along the axis and
    ``height`` that extent (from the 1 %..99 % quantiles of the inliers' axial coordinates,
    rescaled assuming even sampling along the axis, so noise at the rims does not inflate it).
    """
    from scipy.optimize import least_squares

    pts = _as_points(points, 6, "fit_cylinder")
    _check_spread(pts, 2, "fit_cylinder")
    up = _unit(up, "up")
    if axis_hint is not None:
        a0 = _unit(axis_hint, "axis_hint")
    else:
        try:
            a0 = _axis_from_normals(pts)
        except ImportError:
            _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
            a0 = vt[0]
    a0 = _orient_axis(a0 / np.linalg.norm(a0), up)
    e1, e2 = _orthonormal_basis(a0)
    centroid = pts.mean(axis=0)
    rel = pts - centroid
    uv = np.column_stack([rel @ e1, rel @ e2])
    c_uv, r0 = _circle_2d(uv)
    origin = centroid + c_uv[0] * e1 + c_uv[1] * e2

    def unpack(p):
        if refine_axis:
            a = a0 + p[3] * e1 + p[4] * e2
            a = a / np.linalg.norm(a)
        else:
            a = a0
        q = origin + p[0] * e1 + p[1] * e2
        return q, a, p[2]

    def residuals(p, x):
        q, a, r = unpack(p)
        rel = x - q
        along = rel @ a
        radial = rel - np.outer(along, a)
        return np.linalg.norm(radial, axis=1) - r

    p = np.array([0.0, 0.0, r0, 0.0, 0.0]) if refine_axis else np.array([0.0, 0.0, r0])
    scale = _robust_scale(residuals(p, pts))
    p = least_squares(residuals, p, args=(pts,), loss=loss, f_scale=scale).x
    res = residuals(p, pts)
    sigma = _robust_scale(res, floor=1e-6)
    inliers = np.flatnonzero(np.abs(res) <= 3.0 * sigma)
    # Radial inliers can still lie beyond the ends of the cylinder: keep the densest run of
    # projections along the axis, then refine once more on that set.
    if len(inliers) >= 6:
        q, a, _ = unpack(p)
        inliers = inliers[_main_run((pts[inliers] - q) @ a)]
    if len(inliers) >= 6:
        p = least_squares(residuals, p, args=(pts[inliers],)).x
        res = residuals(p, pts)
        q, a, _ = unpack(p)
        radial = np.flatnonzero(np.abs(res) <= 3.0 * sigma)
        inliers = radial[_main_run((pts[radial] - q) @ a)] if len(radial) >= 6 else radial
    q, a, r = unpack(p)
    a = _orient_axis(a, up)
    sel = inliers if len(inliers) else np.arange(len(pts))
    t = (pts[sel] - q) @ a
    if len(t) >= 50:
        # Noise widens min/max; assume roughly uniform sampling along the axis and rescale the
        # 1 %..99 % range to the full extent instead.
        lo, hi = np.percentile(t, [1.0, 99.0])
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) / 0.98
        t_min, t_max = float(mid - half), float(mid + half)
    else:
        t_min, t_max = float(t.min()), float(t.max())
    center = q + 0.5 * (t_min + t_max) * a
    return Cylinder(axis_point=center, axis_dir=a, radius=float(abs(r)), height=t_max - t_min,
                    rms=float(np.sqrt(np.mean(res[sel] ** 2))), inliers=inliers)


def _main_run(t: np.ndarray, factor: float = 50.0) -> np.ndarray:
    """Boolean mask of the largest run of values with no gap above ``factor`` x the median gap."""
    order = np.argsort(t)
    gaps = np.diff(t[order])
    if len(gaps) == 0:
        return np.ones(len(t), dtype=bool)
    thr = max(factor * float(np.median(gaps)), 1e-9)
    breaks = np.flatnonzero(gaps > thr)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [len(t)]])
    k = int(np.argmax(ends - starts))
    mask = np.zeros(len(t), dtype=bool)
    mask[order[starts[k]:ends[k]]] = True
    return mask
