"""Homographies between the visible and the infrared image planes (spec §6, (55)–(56)).

In homogeneous pixel coordinates ``s·q_IR = H·q_vis``. Three ways to get H:

(a) :func:`homography_from_rotation` — co-centred cameras: ``H ≅ W_IR·R·W_vis⁻¹`` (56), with the
    intrinsic matrices W and the rotation R from the visible to the IR camera frame.
(b) :func:`fit_homography_dlt` — ≥ 4 point correspondences, the normalised direct linear
    transform (Hartley): each point set is translated to its centroid and scaled to mean distance
    √2, each pair gives two rows of ``A·h = 0``, h = the right singular vector of the smallest
    singular value, then de-normalised. :func:`fit_homography_ransac` — RANSAC over minimal
    4-point DLT fits for noisy or wrong picks, refit on the inliers.
(c) :func:`fit_homography_pattern` — a chessboard seen by both cameras
    (``cv2.findChessboardCorners``), then (b); the two images may label the board 180° apart,
    resolved by the camera mount, not by the error (:func:`fit_board_labelling`).

Degenerate input — fewer than 4 points, non-finite values, all points collinear (or coincident),
or a rank-deficient DLT system — raises :class:`~firesight.errors.InputError` naming the input.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

__all__ = [
    "HomographyFit",
    "homography_from_rotation",
    "fit_homography_dlt",
    "fit_homography_ransac",
    "fit_homography_pattern",
    "fit_board_labelling",
    "board_rotation_deg",
    "find_pattern",
    "apply_homography",
    "transfer_errors",
    "check_points",
]


@dataclass(frozen=True, eq=False)
class HomographyFit:
    """A fitted H (visible → IR, ``H[2, 2] = 1``), its inlier mask and per-point transfer errors
    in the target plane (px); ``src``/``dst`` the points used when the fit found them itself
    (pattern)."""

    H: np.ndarray
    inliers: np.ndarray
    errors: np.ndarray
    method: str
    src: np.ndarray | None = None
    dst: np.ndarray | None = None

    @property
    def rms(self) -> float:
        """RMS transfer error of the inliers (px)."""
        e = self.errors[self.inliers]
        return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")


def _normalise_h(h: np.ndarray) -> np.ndarray:
    if abs(h[2, 2]) > 1e-12:
        return h / h[2, 2]
    return h / np.linalg.norm(h)


def homography_from_rotation(w_vis: np.ndarray, w_ir: np.ndarray,
                             r: np.ndarray | None = None) -> np.ndarray:
    """(56): ``H = W_IR·R·W_vis⁻¹`` for co-centred cameras (R = identity when None)."""
    wv = np.asarray(w_vis, np.float64)
    wi = np.asarray(w_ir, np.float64)
    rot = np.eye(3) if r is None else np.asarray(r, np.float64)
    for name, m in (("W_vis", wv), ("W_IR", wi), ("R", rot)):
        if m.shape != (3, 3) or not np.isfinite(m).all():
            raise InputError(name, f"expected a finite 3×3 matrix, got shape {m.shape}")
    if abs(np.linalg.det(wv)) < 1e-12:
        raise InputError("W_vis", "intrinsic matrix is singular")
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) <= 0:
        raise InputError("R", "not a rotation matrix (R·Rᵀ ≠ I or det ≤ 0)")
    return _normalise_h(wi @ rot @ np.linalg.inv(wv))


def check_points(points: object, name: str) -> np.ndarray:
    """N×2 finite float64 points with N ≥ 4, not all collinear; else InputError."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(name, f"expected N×2 points, got shape {p.shape}")
    if p.shape[0] < 4:
        raise InputError(name, f"a homography needs at least 4 points, got {p.shape[0]}")
    if not np.isfinite(p).all():
        raise InputError(name, "contains NaN or infinite coordinates")
    c = p - p.mean(0)
    sv = np.linalg.svd(c, compute_uv=False)
    if sv[0] < 1e-9 or sv[1] / sv[0] < 1e-6:
        raise InputError(name, "points are degenerate: all collinear or coincident")
    return p


def _hartley(p: np.ndarray) -> np.ndarray:
    c = p.mean(0)
    d = np.sqrt(((p - c) ** 2).sum(1)).mean()
    s = np.sqrt(2.0) / d
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _dlt(src: np.ndarray, dst: np.ndarray, check_rank: bool = True) -> np.ndarray | None:
    ts, td = _hartley(src), _hartley(dst)
    s = src @ ts[:2, :2].T + ts[:2, 2]
    d = dst @ td[:2, :2].T + td[:2, 2]
    n = len(s)
    a = np.zeros((2 * n, 9))
    x, y = s[:, 0], s[:, 1]
    u, v = d[:, 0], d[:, 1]
    a[0::2, 0], a[0::2, 1], a[0::2, 2] = -x, -y, -1
    a[0::2, 6], a[0::2, 7], a[0::2, 8] = u * x, u * y, u
    a[1::2, 3], a[1::2, 4], a[1::2, 5] = -x, -y, -1
    a[1::2, 6], a[1::2, 7], a[1::2, 8] = v * x, v * y, v
    _, sv, vt = np.linalg.svd(a)
    if check_rank and (sv.size < 8 or sv[7] / sv[0] < 1e-8):
        return None
    hn = vt[-1].reshape(3, 3)
    h = np.linalg.inv(td) @ hn @ ts
    if not np.isfinite(h).all() or abs(np.linalg.det(h)) < 1e-15 * np.abs(h).max() ** 3:
        return None
    return _normalise_h(h)


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map N×2 points through H (inhomogeneous result; inf where the point maps to infinity)."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    q = p @ h[:, :2].T + h[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[:, :2] / q[:, 2:3]


def transfer_errors(h: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``‖H·src − dst‖`` per point, in the target plane (px)."""
    return np.linalg.norm(apply_homography(h, src) - np.asarray(dst, np.float64), axis=1)


def fit_homography_dlt(src: object, dst: object) -> np.ndarray:
    """H with ``dst ≅ H·src`` from ≥ 4 correspondences by normalised DLT (least squares for
    more than 4). Raises InputError on degenerate input."""
    s = check_points(src, "source points")
    d = check_points(dst, "target points")
    if len(s) != len(d):
        raise InputError("correspondences", f"{len(s)} source points but {len(d)} target points")
    h = _dlt(s, d)
    if h is None:
        raise InputError("correspondences", "degenerate configuration (e.g. 3 of 4 points "
                         "collinear): the homography is not determined")
    return h


def fit_homography_ransac(
    src: object, dst: object, threshold: float = 3.0, confidence: float = 0.999,
    max_iterations: int = 2000, seed: int | None = 0,
) -> HomographyFit:
    """RANSAC over minimal 4-point DLT fits, inliers = transfer error ≤ ``threshold`` px in the
    target plane; the best consensus set is refit by DLT. The iteration count adapts to the
    inlier ratio for the given ``confidence``."""
    s = check_points(src, "source points")
    d = check_points(dst, "target points")
    if len(s) != len(d):
        raise InputError("correspondences", f"{len(s)} source points but {len(d)} target points")
    if not threshold > 0:
        raise InputError("threshold", f"must be positive, got {threshold}")
    n = len(s)
    rng = np.random.default_rng(seed)
    best_inl = np.zeros(n, bool)
    best_err = np.inf
    needed = max_iterations
    it = 0
    while it < min(needed, max_iterations):
        it += 1
        idx = rng.choice(n, 4, replace=False)
        h = _dlt(s[idx], d[idx])
        if h is None:
            continue
        err = transfer_errors(h, s, d)
        inl = err <= threshold
        score = float(np.minimum(err, threshold).sum())
        if inl.sum() > best_inl.sum() or (inl.sum() == best_inl.sum() and score < best_err):
            best_inl, best_err = inl, score
            w = inl.mean()
            if w >= 1.0:
                needed = it
            elif w > 0:
                needed = int(np.ceil(np.log(1 - confidence) / np.log(1 - w**4)))
    if best_inl.sum() < 4:
        raise InputError("correspondences", f"RANSAC found no consensus of ≥ 4 points within "
                         f"{threshold} px")
    h = _dlt(s[best_inl], d[best_inl])
    if h is None:
        raise InputError("correspondences", "RANSAC inliers are degenerate")
    err = transfer_errors(h, s, d)
    return HomographyFit(h, err <= threshold, err, "ransac")


def find_pattern(image: np.ndarray, pattern: tuple[int, int], name: str = "image") -> np.ndarray:
    """Inner chessboard corners (N×2, OpenCV's row order) of a pattern of ``pattern = (cols,
    rows)`` inner corners: ``cv2.findChessboardCorners`` (+ sub-pixel refinement), then
    ``cv2.findChessboardCornersSB``, on the image and its inverse (heated boards look inverted in
    IR); images under 480 px are upsampled ×2 until they are not.
    Raises InputError when the pattern is not found."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    if gray.dtype != np.uint8:
        gray = cv2.normalize(gray, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    sb_flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
    for img in (gray, 255 - gray):
        scale = 1
        work = img
        while min(work.shape) < 480:  # small thermal images: the detector needs some pixels
            work = cv2.resize(work, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
            scale *= 2
        ok, corners = cv2.findChessboardCorners(work, pattern, flags=flags)
        if ok:
            corners = cv2.cornerSubPix(work, corners, (5, 5), (-1, -1), crit)
        else:
            ok, corners = cv2.findChessboardCornersSB(work, pattern, flags=sb_flags)
        if ok:
            return (corners.reshape(-1, 2).astype(np.float64) + 0.5) / scale - 0.5
    raise InputError(name, f"chessboard of {pattern[0]}×{pattern[1]} inner corners not found")


def board_rotation_deg(h: np.ndarray, at: np.ndarray) -> float:
    """Rotation (degrees, −180…180) of the local linear part of H at the point ``at``: the
    direction into which H maps the image x axis there."""
    p = np.asarray(at, np.float64)
    e = 1.0
    q0, qx = apply_homography(h, np.array([p, p + [e, 0]]))
    v = qx - q0
    return float(np.degrees(np.arctan2(v[1], v[0])))


def fit_board_labelling(src: np.ndarray, dst: np.ndarray, method: str,
                        mount_rotation_deg: float = 0.0) -> HomographyFit:
    """H (``dst ≅ H·src``) from the inner corners of one chessboard found in two images, with
    the target corners in the labelling that matches the camera mount.

    A chessboard's corner grid is symmetric under a 180° turn, so a detector may label the same
    board from either end in the two images: ``dst`` as found, or reversed (row-major corners
    reversed = the board turned 180°). *The transfer error cannot decide which is right*: the
    turned labelling is the true H composed with the board's 180° point reflection (an affine
    map of the board plane), so both are exact homographies of a planar grid and their errors
    differ only by detection noise and lens distortion — the smaller one is a coin toss. What
    does decide it is the rig: the visible and thermal cameras of one head are mounted upright
    to each other, so the true H turns the image by little and the wrong one by ≈ 180°. Of the
    two labellings, the one whose H turns the image (:func:`board_rotation_deg` at the centre
    of ``src``) by the angle nearest ``mount_rotation_deg`` is kept.

    ``mount_rotation_deg``: the thermal image's roll relative to the visible one as mounted —
    0 (default) for an upright head, 180 if one camera is mounted upside down; it only has to be
    within 90° of the truth. ``method`` names the fit (``HomographyFit.method``).
    Raises InputError when ``mount_rotation_deg`` is not finite or both fits are degenerate."""
    if not np.isfinite(mount_rotation_deg):
        raise InputError("mount_rotation_deg", f"must be a finite angle, got {mount_rotation_deg}")
    s = np.asarray(src, np.float64)
    centre = s.mean(0)
    best = None
    for cand in (np.asarray(dst, np.float64), np.asarray(dst, np.float64)[::-1]):
        h = _dlt(s, cand)
        if h is None:
            continue
        off = abs((board_rotation_deg(h, centre) - mount_rotation_deg + 180.0) % 360.0 - 180.0)
        if best is None or off < best[0]:
            best = (off, h, cand)
    if best is None:
        raise InputError("pattern images", "board corners are degenerate")
    _, h, cand = best
    err = transfer_errors(h, s, cand)
    return HomographyFit(h, np.ones(len(s), bool), err, method, s, cand)


def fit_homography_pattern(visible: np.ndarray, thermal: np.ndarray,
                           pattern: tuple[int, int] = (9, 6),
                           mount_rotation_deg: float = 0.0) -> HomographyFit:
    """(c): H from a chessboard seen in both images. OpenCV may order the corners of the two
    views from opposite ends; of the two orders, the one whose H turns the image by the angle
    nearest ``mount_rotation_deg`` (0 = cameras upright to each other) is kept — not the one
    with the smaller error, which cannot tell them apart (:func:`fit_board_labelling`)."""
    pv = find_pattern(visible, pattern, "visible pattern image")
    pt = find_pattern(thermal, pattern, "thermal pattern image")
    return fit_board_labelling(pv, pt, "pattern", mount_rotation_deg)
