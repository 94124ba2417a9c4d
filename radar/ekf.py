"""The tracker's extended Kalman filter in procedural form, compiled with numba.

State (x, y, vx, vy) in the ego frame with a constant-velocity model; the
measurement is (range, range rate, azimuth). Everything here works on arrays
over all tracks at once (row i is track i) so that one compiled call predicts,
linearises and gates every track: filterpy's ``ExtendedKalmanFilter`` is the
reference the tests step beside it, and filterpy's ``Q_discrete_white_noise``
supplies the process noise (``white_accel_q``).

The measurement model and its Jacobian exist once, here (``measure``,
``measurement_jacobian``); the tests and ``benchmarks/tracker_cost.py`` import
them. Near the ego a car's face is wider than the radar's field of view:
the radar then sees only the part of the face inside it, and measures that
part (``face_view``, ``measure_face_into``, ``jacobian_face_into``). A
range-only track (no lateral state) carries ``lat = 0``: its lateral
covariance rows stay zero and it gets no lateral process noise.

The EKF cache is what the predict step leaves for the update, one row per
track: the predicted measurement h, H, P H^T, the innovation covariance S, and
D = H dQ H^T (what one step of the manoeuvre process noise adds to S).
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.common import Q_discrete_white_noise
from numba import njit

#: Range below which the measurement model is evaluated at this range instead (m^2).
MIN_RANGE2_M2 = 1e-6
#: The least share of a face's extent (its lateral spread of detections) a clipped face
#: keeps: a face seen through a sliver of the view still returns from its scatterers
#: (0.5 m apart) and their glint about it, and a track predicted just outside the view
#: must still gate the detections that show it inside.
MIN_SEEN_FRACTION = 0.25


def white_accel_q(dt: float, sigma_mps2: float) -> np.ndarray:
    """(q_pp, q_pv, q_vv) of filterpy's discrete white-noise-acceleration Q, per axis."""
    q = Q_discrete_white_noise(dim=2, dt=dt, var=sigma_mps2 * sigma_mps2)
    return np.array([q[0, 0], q[0, 1], q[1, 1]])


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi] (unchanged, bit for bit, when already inside)."""
    if -math.pi <= a <= math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def measure_into(state: np.ndarray, out: np.ndarray) -> np.ndarray:
    """h(state) = (range, range rate, azimuth) of a (x, y, vx, vy) state, into ``out``."""
    x, y, vx, vy = state[0], state[1], state[2], state[3]
    r2 = max(x * x + y * y, MIN_RANGE2_M2)
    r = math.sqrt(r2)
    out[0] = r
    out[1] = (x * vx + y * vy) / r
    out[2] = math.atan2(y, x)
    return out


@njit(cache=True)
def jacobian_into(state: np.ndarray, out: np.ndarray) -> np.ndarray:
    """H = dh/dstate (3 x 4) of ``measure_into`` at ``state``, into ``out``."""
    x, y, vx, vy = state[0], state[1], state[2], state[3]
    r2 = max(x * x + y * y, MIN_RANGE2_M2)
    r = math.sqrt(r2)
    ux, uy = x / r, y / r
    rr = ux * vx + uy * vy
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = ux, uy, 0.0, 0.0
    out[1, 0], out[1, 1] = (vx - rr * ux) / r, (vy - rr * uy) / r
    out[1, 2], out[1, 3] = ux, uy
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = -y / r2, x / r2, 0.0, 0.0
    return out


#: The face model's reach, in units of the range inside which a face is wider than the
#: view (face half-width / tan of the view's half angle: 5.1 m for a car and +-10 deg).
#: Inside that range it holds; out to this many times it blends into the point model,
#: and beyond, where most of an offset face is in view, the point model is kept.
FACE_MODEL_REACH = 1.25


@njit(cache=True)
def _clipped_face(x: float, y: float, face_half_m: float, tan_fov: float) -> tuple:
    """``face_view``'s clipping of the face [y -+ face_half_m] by the view [-+ x tan_fov]:
    (c, dc/dx, dc/dy, visible width, clipped)."""
    v = x * tan_fov
    lo, hi = y - face_half_m, y + face_half_m
    if lo >= -v and hi <= v:
        return y, 0.0, 1.0, hi - lo, False
    if lo >= v:  # the face beyond the view's left edge
        return lo, 0.0, 1.0, 0.0, True
    if hi <= -v:  # beyond its right edge
        return hi, 0.0, 1.0, 0.0, True
    dcdx, dcdy = 0.0, 0.0
    if lo < -v:
        lo = -v
        dcdx -= 0.5 * tan_fov
    else:
        dcdy += 0.5
    if hi > v:
        hi = v
        dcdx += 0.5 * tan_fov
    else:
        dcdy += 0.5
    return 0.5 * (lo + hi), dcdx, dcdy, hi - lo, True


@njit(cache=True)
def face_view(x: float, y: float, face_half_m: float, tan_fov: float) -> tuple:
    """The visible part of a face centred at (x, y): (c, dc/dx, dc/dy, visible width, clipped).

    A face spans [y - face_half_m, y + face_half_m] laterally at depth x; the
    field of view spans [-x tan_fov, x tan_fov] there. Near the ego, inside
    x_near = face_half_m / tan_fov (5.1 m for a car and +-10 deg), the face is
    wider than the view: the radar sees the overlap, and a detection's bearing
    is that of the overlap's centroid c, not of the face's centre. A car
    followed 2 m behind fills the view (+-0.35 m) whatever its offset within
    +-0.55 m, so the bearing says nothing about the offset (dc/dy = 0), and a
    50 % overlap car 2.5 m ahead shows only its inner 0.44 m (c = 0.22 m for a
    centre at 0.9 m, dc/dy = 1/2). A face wholly outside the view is represented
    by its nearest edge (c = y -+ face_half_m, continuous at the view's edge; a
    detection of it pulls the track back into view). From x_near out to
    ``FACE_MODEL_REACH`` x_near, c blends linearly into y; beyond, and wherever
    the view clips nothing, ``clipped`` is False and c = y exactly (the point
    model, whose extent term covers a face mostly in view).
    """
    if x <= 0.0 or face_half_m <= 0.0:
        return y, 0.0, 1.0, 2.0 * face_half_m, False
    x_near = face_half_m / tan_fov
    x_far = FACE_MODEL_REACH * x_near
    if x >= x_far:
        return y, 0.0, 1.0, 2.0 * face_half_m, False
    c, dcdx, dcdy, seen, clipped = _clipped_face(x, y, face_half_m, tan_fov)
    if not clipped:
        return y, 0.0, 1.0, 2.0 * face_half_m, False
    if x <= x_near:
        return c, dcdx, dcdy, seen, True
    w = (x_far - x) / (x_far - x_near)
    dwdx = -1.0 / (x_far - x_near)
    return (y + w * (c - y), w * dcdx + dwdx * (c - y), 1.0 + w * (dcdy - 1.0),
            2.0 * face_half_m + w * (seen - 2.0 * face_half_m), True)


@njit(cache=True)
def measure_face_into(state: np.ndarray, c: float, out: np.ndarray) -> np.ndarray:
    """h = (range, range rate, azimuth) of the visible face's centroid (x, c) moving with
    the target's velocity (``face_view``), into ``out``."""
    x, vx, vy = state[0], state[2], state[3]
    r = math.sqrt(max(x * x + c * c, MIN_RANGE2_M2))
    out[0] = r
    out[1] = (x * vx + c * vy) / r
    out[2] = math.atan2(c, x)
    return out


@njit(cache=True)
def jacobian_face_into(state: np.ndarray, c: float, dcdx: float, dcdy: float,
                       out: np.ndarray) -> np.ndarray:
    """H (3 x 4) of ``measure_face_into`` at ``state``: the point model's derivatives at
    (x, c), chained through dc/dx and dc/dy."""
    x, vx, vy = state[0], state[2], state[3]
    r2 = max(x * x + c * c, MIN_RANGE2_M2)
    r = math.sqrt(r2)
    ux, uc = x / r, c / r
    rr = ux * vx + uc * vy
    # d/dx and d/dc of the point model at (x, c), then dc = dcdx dx + dcdy dy.
    r_x, r_c = ux, uc
    rr_x, rr_c = (vx - rr * ux) / r, (vy - rr * uc) / r
    az_x, az_c = -c / r2, x / r2
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = r_x + r_c * dcdx, r_c * dcdy, 0.0, 0.0
    out[1, 0], out[1, 1] = rr_x + rr_c * dcdx, rr_c * dcdy
    out[1, 2], out[1, 3] = ux, uc
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = az_x + az_c * dcdx, az_c * dcdy, 0.0, 0.0
    return out


def measure(state: np.ndarray) -> np.ndarray:
    """h(state) = (range, range rate, azimuth) of a (x, y, vx, vy) state (shape (4,) or
    filterpy's (4, 1)); the result has the input's trailing shape, (3,) or (3, 1)."""
    s = np.asarray(state, dtype=float)
    out = measure_into(np.ascontiguousarray(s.reshape(4)), np.empty(3))
    return out.reshape(3, *s.shape[1:])


def measurement_jacobian(state: np.ndarray) -> np.ndarray:
    """H = dh/dstate, (3, 4), at a (x, y, vx, vy) state (shape (4,) or (4, 1))."""
    s = np.ascontiguousarray(np.asarray(state, dtype=float).reshape(4))
    return jacobian_into(s, np.empty((3, 4)))


@njit(cache=True)
def measurement_variance(r_model: np.ndarray, r2: float, k: int) -> float:
    """Variance of measurement ``k`` (range, range rate, azimuth) at squared range ``r2``:
    floor + growth * (R / 100 m)^4 with ``r_model`` = [floor, growth] (2, 3)."""
    u = r2 * 1e-4
    return r_model[0, k] + r_model[1, k] * u * u


@njit(cache=True)
def _add_q(p: np.ndarray, q: np.ndarray, lat: float, sign: float) -> None:
    """P += sign * Q for per-axis white-acceleration entries ``q`` (lateral axis times ``lat``)."""
    qpp, qpv, qvv = sign * q[0], sign * q[1], sign * q[2]
    p[0, 0] += qpp
    p[0, 2] += qpv
    p[2, 0] += qpv
    p[2, 2] += qvv
    p[1, 1] += lat * qpp
    p[1, 3] += lat * qpv
    p[3, 1] += lat * qpv
    p[3, 3] += lat * qvv


@njit(cache=True)
def _q_matrix(q: np.ndarray, lat: float, out: np.ndarray) -> np.ndarray:
    for a in range(4):
        for b in range(4):
            out[a, b] = 0.0
    _add_q(out, q, lat, 1.0)
    return out


@njit(cache=True)
def _matmul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out = a @ b, by loops (BLAS costs more than the product for 4 x 3 matrices)."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc
    return out


@njit(cache=True)
def _matmul_bt(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out = a @ b.T, by loops."""
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[j, k]
            out[i, j] = acc
    return out


@njit(cache=True)
def inverse_sym(s: np.ndarray, m: int, out: np.ndarray) -> float:
    """Inverse of the leading m x m block (m = 2 or 3) of symmetric ``s`` into ``out``;
    returns its determinant."""
    if m == 2:
        det = s[0, 0] * s[1, 1] - s[0, 1] * s[0, 1]
        r = 1.0 / det
        out[0, 0] = s[1, 1] * r
        out[1, 1] = s[0, 0] * r
        out[0, 1] = out[1, 0] = -s[0, 1] * r
        return det
    c00 = s[1, 1] * s[2, 2] - s[1, 2] * s[1, 2]
    c01 = s[0, 2] * s[1, 2] - s[0, 1] * s[2, 2]
    c02 = s[0, 1] * s[1, 2] - s[0, 2] * s[1, 1]
    det = s[0, 0] * c00 + s[0, 1] * c01 + s[0, 2] * c02
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[0, 1] = out[1, 0] = c01 * r
    out[0, 2] = out[2, 0] = c02 * r
    out[1, 1] = (s[0, 0] * s[2, 2] - s[0, 2] * s[0, 2]) * r
    out[1, 2] = out[2, 1] = (s[0, 1] * s[0, 2] - s[0, 0] * s[1, 2]) * r
    out[2, 2] = (s[0, 0] * s[1, 1] - s[0, 1] * s[0, 1]) * r
    return det


@njit(cache=True)
def _matvec(a: np.ndarray, v: np.ndarray, out: np.ndarray) -> np.ndarray:
    for i in range(a.shape[0]):
        acc = 0.0
        for k in range(a.shape[1]):
            acc += a[i, k] * v[k]
        out[i] = acc
    return out


@njit(cache=True)
def predict_all(
    n: int, dt: float, x: np.ndarray, p: np.ndarray, lat: np.ndarray,
    q: np.ndarray, dq: np.ndarray, r_model: np.ndarray, extent2: float,
    face_half_m: float, tan_fov: float,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
) -> None:
    """Predict tracks 0..n-1 one step (x = F x, P = F P F^T + Q) and linearise them.

    ``r_model`` (2, 3) is the measurement variance model (``measurement_variance``:
    floor and growth of range, range rate, azimuth); the azimuth variance
    also grows by ``extent2 / R^2`` (a target's extent seen from its
    predicted range R). A track with a lateral state whose face (half-width
    ``face_half_m``) the field of view (``tan_fov``: tangent of its half
    angle) clips is measured at the visible part's centroid (``face_view``),
    and its extent term shrinks with the visible width. Fills the
    EKF cache: ``h`` (n, 3), ``jac`` (n, 3, 4) H, ``pht`` (n, 4, 3) P H^T, ``s`` (n, 3, 3)
    H P H^T + R, ``dman`` (n, 3, 3) H dQ H^T.
    """
    for i in range(n):
        xi, pi = x[i], p[i]
        xi[0] += dt * xi[2]
        xi[1] += dt * xi[3]
        # F P F^T with F = [[I, dt I], [0, I]], written out over the unique entries.
        p00 = pi[0, 0] + dt * (2.0 * pi[0, 2] + dt * pi[2, 2])
        p01 = pi[0, 1] + dt * (pi[0, 3] + pi[1, 2] + dt * pi[2, 3])
        p02 = pi[0, 2] + dt * pi[2, 2]
        p03 = pi[0, 3] + dt * pi[2, 3]
        p11 = pi[1, 1] + dt * (2.0 * pi[1, 3] + dt * pi[3, 3])
        p12 = pi[1, 2] + dt * pi[2, 3]
        p13 = pi[1, 3] + dt * pi[3, 3]
        pi[0, 0], pi[0, 1], pi[1, 0], pi[0, 2], pi[2, 0] = p00, p01, p01, p02, p02
        pi[0, 3], pi[3, 0], pi[1, 1], pi[1, 2], pi[2, 1] = p03, p03, p11, p12, p12
        pi[1, 3], pi[3, 1] = p13, p13
        _add_q(pi, q, lat[i], 1.0)
        c, dcdx, dcdy, seen, clipped = face_view(xi[0], xi[1], face_half_m, tan_fov)
        ext2 = extent2
        if clipped and lat[i] > 0.0:
            measure_face_into(xi, c, h[i])
            hi = jacobian_face_into(xi, c, dcdx, dcdy, jac[i])
            r2 = max(xi[0] * xi[0] + c * c, MIN_RANGE2_M2)
            ext2 = extent2 * max(seen / (2.0 * face_half_m), MIN_SEEN_FRACTION) ** 2
        else:
            measure_into(xi, h[i])
            hi = jacobian_into(xi, jac[i])
            r2 = max(xi[0] * xi[0] + xi[1] * xi[1], MIN_RANGE2_M2)
        # P H^T, using H's zeros: H = [[ux, uy, 0, 0], [a, b, vx_, vy_], [c, d, 0, 0]]
        # (vx_, vy_ = ux, uy but where the face is clipped, ``jacobian_face_into``).
        ux, uy, ha, hb, hc, hd = hi[0, 0], hi[0, 1], hi[1, 0], hi[1, 1], hi[2, 0], hi[2, 1]
        wx, wy = hi[1, 2], hi[1, 3]
        k = pht[i]
        for r in range(4):
            k[r, 0] = pi[r, 0] * ux + pi[r, 1] * uy
            k[r, 1] = pi[r, 0] * ha + pi[r, 1] * hb + pi[r, 2] * wx + pi[r, 3] * wy
            k[r, 2] = pi[r, 0] * hc + pi[r, 1] * hd
        si = s[i]
        si[0, 0] = ux * k[0, 0] + uy * k[1, 0] + measurement_variance(r_model, r2, 0)
        si[0, 1] = si[1, 0] = ux * k[0, 1] + uy * k[1, 1]
        si[0, 2] = si[2, 0] = ux * k[0, 2] + uy * k[1, 2]
        si[1, 1] = (ha * k[0, 1] + hb * k[1, 1] + wx * k[2, 1] + wy * k[3, 1]
                    + measurement_variance(r_model, r2, 1))
        si[1, 2] = si[2, 1] = ha * k[0, 2] + hb * k[1, 2] + wx * k[2, 2] + wy * k[3, 2]
        si[2, 2] = (hc * k[0, 2] + hd * k[1, 2] + measurement_variance(r_model, r2, 2)
                    + ext2 / r2)
        # D = H dQ H^T (dQ per axis: dpp, dpv, dvv; the lateral axis times lat).
        dpp, dpv, dvv, lt = dq[0], dq[1], dq[2], lat[i]
        e0 = dpp * ha + dpv * wx
        e1 = lt * (dpp * hb + dpv * wy)
        di = dman[i]
        di[0, 0] = dpp * (ux * ux + lt * uy * uy)
        di[0, 1] = di[1, 0] = ux * e0 + uy * e1
        di[0, 2] = di[2, 0] = dpp * (ux * hc + lt * uy * hd)
        di[1, 1] = (ha * e0 + hb * e1 + wx * (dpv * ha + dvv * wx)
                    + lt * wy * (dpv * hb + dvv * wy))
        di[1, 2] = di[2, 1] = dpp * (ha * hc + lt * hb * hd) + dpv * (wx * hc + lt * wy * hd)
        di[2, 2] = dpp * (hc * hc + lt * hd * hd)


@njit(cache=True)
def _add_manoeuvre_noise(
    i: int, dq: np.ndarray, lat: np.ndarray, jac: np.ndarray, dman: np.ndarray,
    p: np.ndarray, k: np.ndarray, si: np.ndarray, dqm: np.ndarray, k_sinv: np.ndarray,
) -> None:
    """Track ``i``'s manoeuvre process noise dQ added in place to P, to the gain
    numerator K = P H^T (+ dQ H^T) and to the innovation covariance S (+ D)."""
    _q_matrix(dq, lat[i], dqm)
    _matmul_bt(dqm, jac[i], k_sinv)
    for a in range(4):
        for b in range(4):
            p[i, a, b] += dqm[a, b]
        for b in range(3):
            k[a, b] += k_sinv[a, b]
    for a in range(3):
        for b in range(3):
            si[a, b] += dman[i, a, b]


@njit(cache=True)
def _lateral_blind(hi: np.ndarray) -> bool:
    """True when the measurement with Jacobian ``hi`` (3 x 4) does not depend on the
    lateral state (y, vy) at all."""
    return (hi[0, 1] == 0.0 and hi[1, 1] == 0.0 and hi[2, 1] == 0.0 and hi[1, 3] == 0.0)


@njit(cache=True)
def _relax_lateral_speed(xi: np.ndarray, pi: np.ndarray, var: float) -> None:
    """The scalar update of state ``xi`` (4) and covariance ``pi`` (4 x 4) with the
    pseudo-measurement vy = 0 of variance ``var``."""
    g = 1.0 / (pi[3, 3] + var)
    e = -xi[3]
    col = np.empty(4)
    for a in range(4):
        col[a] = pi[a, 3]
    for a in range(4):
        xi[a] += col[a] * g * e
        for b in range(4):
            pi[a, b] -= col[a] * col[b] * g


@njit(cache=True)
def update_one(
    i: int, z: np.ndarray, use3: bool, x: np.ndarray, p: np.ndarray, lat: np.ndarray,
    nis: np.ndarray, dq: np.ndarray, nis_smoothing: float, nis_threshold: float,
    blind_speed_var: float,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
    scratch: tuple,
) -> None:
    """EKF update of track ``i`` with measurement ``z`` (3 entries; 2-dof when not ``use3``).

    The track's exponentially averaged NIS per measurement dimension decides
    whether this cycle's prediction gets the manoeuvre process noise (P + dQ,
    S + D) before the gain is formed (adjustable process noise). ``scratch``
    (``new_update_scratch()``) holds the temporaries. A 2-dof update (no angle)
    leaves the lateral state alone: through d(range)/dy = y / R a precise range
    innovation (the ego braking) would otherwise move a laterally uncertain
    track by metres in one cycle. So does an update whose measurement does not
    depend on the lateral state at all (H's y and vy columns zero: a face that
    fills the field of view, ``face_view``), for the same reason: only the
    cross covariances built earlier would move it. Such a blind update then
    adds the pseudo-measurement vy = 0 of variance ``blind_speed_var``: the
    lateral speed nothing observes relaxes to zero instead of carrying the
    track sideways (``_relax_lateral_speed``).
    """
    e, w, si, sinv, k, k_sinv, dqm, kskt = scratch
    m = 3 if use3 else 2
    e[0] = z[0] - h[i, 0]
    e[1] = z[1] - h[i, 1]
    e[2] = wrap_angle(z[2] - h[i, 2]) if use3 else 0.0
    for a in range(3):
        for b in range(3):
            si[a, b] = s[i, a, b]
            sinv[a, b] = 0.0
    inverse_sym(si, m, sinv)
    _matvec(sinv, e, w)
    level = (1.0 - nis_smoothing) * nis[i] + nis_smoothing * (
        e[0] * w[0] + e[1] * w[1] + e[2] * w[2]) / m
    nis[i] = level
    for a in range(4):
        for b in range(3):
            k[a, b] = pht[i, a, b]
    if level > nis_threshold:
        _add_manoeuvre_noise(i, dq, lat, jac, dman, p, k, si, dqm, k_sinv)
        inverse_sym(si, m, sinv)
        _matvec(sinv, e, w)
    if not use3:
        for a in range(4):
            k[a, 2] = 0.0
    lateral = use3 and not _lateral_blind(jac[i])
    for r in range(4):
        if lateral or r in (0, 2):
            x[i, r] += k[r, 0] * w[0] + k[r, 1] * w[1] + k[r, 2] * w[2]
    # P -= K S^-1 K^T with K = P H^T (the gain is P H^T S^-1). Without an angle, or
    # blind to them, the lateral states (y, vy) are considered, not estimated
    # (Schmidt-Kalman): their gain is zero, so their block of P keeps its value and only
    # their cross terms shrink.
    _matmul_bt(_matmul(k, sinv, k_sinv), k, kskt)
    for a in range(4):
        for b in range(4):
            if lateral or a in (0, 2) or b in (0, 2):
                p[i, a, b] -= kskt[a, b]
    if use3 and not lateral:
        _relax_lateral_speed(x[i], p[i], blind_speed_var)


@njit(cache=True)
def new_update_scratch() -> tuple:
    """Temporaries for ``update_one``: e, w (3), S, S^-1 (3 x 3), K, K S^-1 (4 x 3),
    dQ, K S^-1 K^T (4 x 4)."""
    return (np.zeros(3), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((4, 3)),
            np.zeros((4, 3)), np.zeros((4, 4)), np.zeros((4, 4)))
