"""Time-consistent bivariate design envelopes from directional peaks (support functions).

A pair of lateral loads v(t) = (pitch(t), yaw(t)) at one interface is summarised, per
direction theta (from the pitch axis toward yaw, unit vector u(theta) = (cos, sin)), by
the per-case **directional peak** ``max_t u(theta) . v(t)``: one scalar per case, formed
at each instant of the case's own history, so it is time-consistent (Kabe's
time-consistent load combination: the two components are taken at the same instant of
the same case, never one case's pitch peak with another instant's yaw peak). A 1-D design
rule applied to the directional peaks of each direction gives support values h_k, and

    P = {v : u(theta_k) . v <= h_k for all k}

is the **design envelope**: the convex polygon whose support function in the directions
theta_k is (at most) h_k (the half-plane description of a convex polygon; Schneider 2014,
*Convex Bodies: the Brunn-Minkowski Theory*, 2nd ed., Sec. 1.7). Its vertices are where
the support lines of neighbouring active directions cross (a 2x2 solve). The design point
of direction k is the vertex of P that maximises u(theta_k) . v: a pair of loads that
lies on the envelope, not the ellipse tangent point of separate per-case peaks
(``bivariate.py``, S66 Sec 3.3.3.2, T96 App. A), which pairs values from different
instants.

Realisability. If h_k >= the observed support o_k = max over cases (and time) of the
directional peak, every history point c satisfies u_k . c <= o_k <= h_k, so P contains
the whole case cloud and ``max_{v in P} u_k . v >= o_k``: each design point lies on or
outside the cloud in its own direction (u_k . point_k >= o_k), whether or not constraint k
is active. The same construction with h = o gives the observed envelope.

Everything here is pure numpy; angles are in degrees, loads in the caller's unit.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

DIRECTION_RE = re.compile(r"^(.*):dir(\d{3})$")
"""Directional peak item names ``BASE:dirDDD`` (DDD = theta in whole degrees)."""
PARALLEL_TOL = 1e-12
"""|sin(theta_j - theta_k)| below this: support lines treated as parallel."""
REL_TOL = 1e-9
"""Feasibility / tie tolerance, relative to max |h| of the family."""


def unit_vectors(theta_deg) -> np.ndarray:
    """u(theta) = (cos theta, sin theta), shape (K, 2), theta in degrees (pitch toward yaw).

    Exact (0, +-1) at multiples of 90 deg, as the runner's directional peaks use, so the 0, 90,
    180, 270 deg directions are exactly the pitch / yaw axes.
    """
    d = np.asarray(theta_deg, float)
    t = np.radians(d)
    c, s = np.cos(t), np.sin(t)
    quad = np.mod(d, 90.0) == 0.0
    k = np.round(np.where(quad, d, 0.0) / 90.0).astype(int) % 4
    c = np.where(quad, np.array([1.0, 0.0, -1.0, 0.0])[k], c)
    s = np.where(quad, np.array([0.0, 1.0, 0.0, -1.0])[k], s)
    return np.stack([c, s], axis=-1)


def directional_peaks(x, y, theta_deg) -> np.ndarray:
    """Per-case directional peaks ``max_t (x(t) cos theta + y(t) sin theta)``.

    Parameters
    ----------
    x, y : ndarray, shape (n_cases, n_t) or (n_t,)
        Pitch and yaw histories of one interface quantity [load unit]; NaN samples ignored.
    theta_deg : ndarray, shape (K,)
        Directions [deg].

    Returns
    -------
    ndarray, shape (n_cases, K) or (K,)
        The peaks [load unit]; NaN for a case with no finite sample.
    """
    a, b = np.asarray(x, float), np.asarray(y, float)
    u = unit_vectors(theta_deg)
    proj = a[..., None, :] * u[:, 0, None] + b[..., None, :] * u[:, 1, None]  # (..., K, n_t)
    ok = np.isfinite(proj)
    out = np.max(np.where(ok, proj, -np.inf), axis=-1)
    return np.where(ok.any(axis=-1), out, np.nan)


def support_vertices(theta_deg, h) -> tuple[np.ndarray, list[str]]:
    """Intersections v_k of the support lines k and k+1 (cyclic): ``u_k.v = h_k, u_{k+1}.v = h_{k+1}``.

    For a consistent support function (every line touches the polygon) these are the
    polygon's vertices in counter-clockwise order; :func:`envelope` also handles lines
    that do not touch it.

    Parameters
    ----------
    theta_deg : ndarray, shape (K,)
        Directions sorted increasing over one turn [deg].
    h : ndarray, shape (K,)
        Support values [load unit]; NaN allowed.

    Returns
    -------
    vertices : ndarray, shape (K, 2)
        NaN where h_k or h_{k+1} is NaN or the two lines are parallel.
    warnings : list of str
        ``"direction k: ..."`` messages.
    """
    th = np.asarray(theta_deg, float)
    hh = np.asarray(h, float)
    K = th.size
    out = np.full((K, 2), np.nan)
    warnings: list[str] = []
    if K < 2:
        return out, ([f"{K} direction(s): no vertices"] if K else [])
    u = unit_vectors(th)
    nxt = np.roll(np.arange(K), -1)
    det = u[:, 0] * u[nxt, 1] - u[:, 1] * u[nxt, 0]  # sin(theta_{k+1} - theta_k)
    for k in range(K):
        j = nxt[k]
        if not (np.isfinite(hh[k]) and np.isfinite(hh[j])):
            warnings.append(f"direction {k}: support value NaN at {th[k]:g} or {th[j]:g} deg; vertex NaN")
        elif abs(det[k]) < PARALLEL_TOL:
            warnings.append(f"direction {k}: support lines at {th[k]:g} and {th[j]:g} deg are parallel; "
                            "vertex NaN")
        else:
            out[k] = np.linalg.solve(np.stack([u[k], u[j]]), np.array([hh[k], hh[j]]))
    return out, warnings


@dataclass
class Envelope:
    """A directional design envelope (one family, one set of support values).

    Attributes
    ----------
    points : ndarray, shape (K, 2)
        Design point of each direction: the polygon vertex maximising u_k . v [load unit];
        NaN where h_k is NaN or the envelope could not be built.
    projection : ndarray, shape (K,)
        u_k . points_k [load unit]; equals h_k where line k touches the polygon.
    active : ndarray of bool, shape (K,)
        Line k touches the polygon (False: redundant, its neighbours bound it more tightly).
    polygon : ndarray, shape (M, 2)
        The polygon's vertices, counter-clockwise [load unit] (empty if not built).
    max_norm : float
        max |v| over the polygon (the design resultant) [load unit].
    max_norm_point : ndarray, shape (2,)
        The vertex that attains it.
    warnings : list of str
        ``"direction k: ..."`` (per direction) and general messages.
    """

    points: np.ndarray
    projection: np.ndarray
    active: np.ndarray
    polygon: np.ndarray
    max_norm: float
    max_norm_point: np.ndarray
    warnings: list[str] = field(default_factory=list)


def _max_gap_deg(theta_deg: np.ndarray) -> float:
    """Largest counter-clockwise gap between consecutive directions [deg] (360 for one)."""
    t = np.sort(np.mod(theta_deg, 360.0))
    if t.size < 2:
        return 360.0
    return float(np.max(np.diff(np.append(t, t[0] + 360.0))))


def _edges(u: np.ndarray, h: np.ndarray, tol: float):
    """Clip every support line to the other half-planes (O(K^2), vectorised).

    Line k is ``v = h_k u_k + s t_k`` with t_k = (-sin, cos) (counter-clockwise tangent);
    half-plane j bounds s from above where sin(theta_j - theta_k) > 0, from below where < 0.
    A parallel line j with the same direction and a smaller h (or equal h and lower index)
    makes line k redundant; an opposite one with h_j + h_k < 0 empties the polygon.

    Returns s_lo, s_hi (shape (K,)), active (bool, (K,)), empty (bool) and the tangents t (K, 2).
    """
    K = h.size
    t = np.stack([-u[:, 1], u[:, 0]], axis=-1)
    sin = t @ u.T  # [k, j] = t_k . u_j = sin(theta_j - theta_k)
    cos = u @ u.T  # [k, j] = cos(theta_j - theta_k)
    rhs = h[None, :] - h[:, None] * cos  # h_j - h_k cos
    par = np.abs(sin) < PARALLEL_TOL
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = rhs / np.where(par, 1.0, sin)
    upper = np.where(~par & (sin > 0), bound, np.inf)
    lower = np.where(~par & (sin < 0), bound, -np.inf)
    s_hi, s_lo = upper.min(axis=1), lower.max(axis=1)
    idx = np.arange(K)
    same = par & (cos > 0) & (idx[None, :] != idx[:, None])
    beaten = same & ((h[None, :] < h[:, None] - tol) |
                     ((np.abs(h[None, :] - h[:, None]) <= tol) & (idx[None, :] < idx[:, None])))
    opposite = par & (cos < 0)
    empty = bool(np.any(opposite & (h[None, :] + h[:, None] < -tol)))
    active = (s_lo <= s_hi + tol) & ~beaten.any(axis=1)
    return s_lo, s_hi, active, empty, t


def envelope(theta_deg, h) -> Envelope:
    """Design envelope ``{v : u_k . v <= h_k}`` and the design point of every direction.

    Parameters
    ----------
    theta_deg : ndarray, shape (K,)
        Directions [deg], any order (results are in this order); the directions with a
        finite h must leave no gap of 180 deg or more, else the polygon is unbounded.
    h : ndarray, shape (K,)
        Support values (1-D design values of the directional peaks, or their observed
        maxima) [load unit]. NaN: that direction is left out of the polygon and its design
        point is NaN (with a warning).

    Returns
    -------
    Envelope
        Design point of direction k: the polygon vertex maximising u_k . v. Where line k
        touches the polygon both ends of its edge tie; the one farther from the origin is
        taken (the larger resultant), and on a further tie the counter-clockwise end, i.e.
        the crossing of line k with the next active line (v_k of :func:`support_vertices`).
        Never raises for bad data: NaN entries and warnings instead.
    """
    th = np.asarray(theta_deg, float).ravel()
    hh = np.asarray(h, float).ravel()
    K = th.size
    nan_pts = np.full((K, 2), np.nan)
    res = Envelope(nan_pts.copy(), np.full(K, np.nan), np.zeros(K, bool), np.empty((0, 2)), math.nan,
                   np.full(2, np.nan))
    if hh.size != K:
        res.warnings.append(f"{K} directions but {hh.size} support values; no envelope")
        return res
    fin = np.isfinite(hh) & np.isfinite(th)
    for k in np.flatnonzero(~fin):
        res.warnings.append(f"direction {k}: support value NaN at {th[k]:g} deg; design point NaN")
    if fin.sum() < 3:
        res.warnings.append(f"{int(fin.sum())} direction(s) with finite support values (< 3); no envelope")
        return res
    gap = _max_gap_deg(th[fin])
    if gap >= 180.0 - 1e-9:
        res.warnings.append(f"directions leave a {gap:g} deg gap (>= 180 deg): envelope unbounded; "
                            "no design points")
        return res
    ik = np.flatnonzero(fin)
    order = ik[np.argsort(np.mod(th[ik], 360.0), kind="stable")]  # counter-clockwise from 0 deg
    u, hf = unit_vectors(th[order]), hh[order]
    tol = REL_TOL * max(float(np.max(np.abs(hf))), np.finfo(float).tiny)
    s_lo, s_hi, active, empty, t = _edges(u, hf, tol)
    if empty or not active.any():
        res.warnings.append("support values are inconsistent (h(theta) + h(theta + 180) < 0): "
                            "empty envelope; no design points")
        return res
    # vertices: the counter-clockwise end of every active edge, in counter-clockwise order
    a = np.flatnonzero(active)
    ccw_end = hf[a, None] * u[a] + s_hi[a, None] * t[a]
    cw_end = hf[a, None] * u[a] + s_lo[a, None] * t[a]
    keep = np.hypot(*(ccw_end - np.roll(ccw_end, 1, axis=0)).T) > tol
    poly = ccw_end[keep] if keep.any() else ccw_end[:1]  # repeated vertices (lines through one point) once
    norms = np.hypot(poly[:, 0], poly[:, 1])
    jmax = int(np.argmax(norms))
    res.polygon, res.max_norm, res.max_norm_point = poly, float(norms[jmax]), poly[jmax].copy()
    res.active[order] = active
    # design point of every finite direction: vertex maximising u . v (ties: farther, then CCW)
    score = u @ poly.T  # (K_fin, M)
    best = score.max(axis=1)
    for r, k in enumerate(order):
        if active[r]:
            pos = int(np.flatnonzero(a == r)[0])
            cand = [ccw_end[pos], cw_end[pos]]
            nc = [math.hypot(*c) for c in cand]
            pt = cand[1] if nc[1] > nc[0] * (1.0 + REL_TOL) + tol else cand[0]
        else:
            ties = np.flatnonzero(score[r] >= best[r] - tol)
            pt = poly[ties[np.argmax(norms[ties])]]
        res.points[k] = pt
        res.projection[k] = float(u[r] @ pt)
    return res


@dataclass
class DirectionalFamily:
    """The directional items of one base (one interface quantity)."""

    base: str
    theta_deg: np.ndarray
    items: list[str]


def directional_families(names, direction_deg=None) -> list[DirectionalFamily]:
    """Group directional peak items into families, in first-appearance order.

    Parameters
    ----------
    names : sequence of str
        Item names.
    direction_deg : sequence of float, optional
        The items.parquet ``direction_deg`` column (NaN: not directional). Where given and
        finite it is theta and the base is the name without its ``:dirDDD`` (or last
        ``:...``) suffix; otherwise the name pattern ``BASE:dirDDD`` decides.

    Returns
    -------
    list of DirectionalFamily
        Each with its items sorted by theta mod 360.
    """
    groups: dict[str, list[tuple[float, str]]] = {}
    dd = None if direction_deg is None else np.asarray(direction_deg, float)
    for i, name in enumerate(names):
        name = str(name)
        hit = DIRECTION_RE.match(name)
        theta = float(dd[i]) if dd is not None and np.isfinite(dd[i]) else None
        if theta is None and hit is None:
            continue
        base = hit.group(1) if hit else name.rsplit(":", 1)[0]
        theta = theta if theta is not None else float(hit.group(2))
        groups.setdefault(base, []).append((theta, name))
    out = []
    for base, members in groups.items():
        members.sort(key=lambda m: (m[0] % 360.0, m[1]))
        out.append(DirectionalFamily(base, np.array([m[0] for m in members]), [m[1] for m in members]))
    return out
