"""Uncoupled modal transient response, exact for piecewise-linear or piecewise-constant force.

Solves, for each mode n (unit modal mass),

    q_n'' + 2 zeta_n omega_n q_n' + omega_n^2 q_n = p_n(t)

on a uniform time grid with the exact one-step recurrence of the digest's M8(d)
(Nigam-Jennings; Chopra, *Dynamics of Structures*, Sec. 5.2)::

    x_{k+1} = F x_k + G0 p_k + G1 p_{k+1},    x = (q, q')

The coefficients come from the matrix exponential of the augmented first-order system
(digest M8(d), last bullet), in dimensionless time ``tau = t/dt`` so that every entry is
computed to a few ulps for all damping regimes (rigid, under-, critically and over-damped)
and for small ``omega*dt``: no closed form, no ``1/(omega dt)`` cancellation, no special
case at ``zeta == 1``.

Two kernels run the recurrence on the state form (not the direct-form IIR of
``scipy.signal.lfilter``, whose ``a1 = -2 + (omega dt)^2`` coefficient loses about
``eps/(omega dt)^2`` of relative accuracy on low modes): a compiled numba kernel, the
default (numba is a core dependency: a sequential chain per mode cannot be vectorised over
time by numpy), and a pure-numpy reference kernel kept for checking. Both perform the same floating-point
operations in the same order, so they agree bitwise, and every (case, mode) row is computed
by the same operations whatever the batch, so a batch of cases equals the cases solved one
by one exactly.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

import numba

HOLDS = ("foh", "zoh")
BACKENDS = ("auto", "numba", "numpy")


class Recurrence(NamedTuple):
    """Exact one-step coefficients per mode, each shape (n_modes,).

    ``d1 = f11 d0 + f12 v0 + (g0d p0 + g1d p1)`` and
    ``v1 = f21 d0 + f22 v0 + (g0v p0 + g1v p1)``; ``c = 2 zeta omega`` [1/s] and
    ``k = omega^2`` [1/s^2] give ``a = p - (c v + k d)``.
    Units: f11, f22 [-]; f12 [s]; f21 [1/s^2]; g0d, g1d [s^2]; g0v, g1v [s].
    """

    f11: np.ndarray
    f12: np.ndarray
    f21: np.ndarray
    f22: np.ndarray
    g0d: np.ndarray
    g1d: np.ndarray
    g0v: np.ndarray
    g1v: np.ndarray
    c: np.ndarray
    k: np.ndarray


class Response(NamedTuple):
    """Modal response, each shape (..., n_modes, n_steps): d [q], v [q/s], a [q/s^2]."""

    d: np.ndarray
    v: np.ndarray
    a: np.ndarray


def recurrence_coefficients(omega, zeta, dt, hold="foh"):
    """Exact recurrence coefficients of ``q'' + 2 zeta omega q' + omega^2 q = p``.

    Parameters
    ----------
    omega : array_like, shape (n_modes,)
        Circular frequencies [rad/s], ``>= 0`` (0 for rigid-body modes).
    zeta : array_like, shape (n_modes,)
        Damping ratios [-], ``>= 0`` (any value; ignored where omega is 0).
    dt : float
        Time step [s], finite and ``> 0``.
    hold : {"foh", "zoh"}
        Force linear between samples, or constant at the value of the step's start.

    Returns
    -------
    Recurrence
        Read-only coefficient arrays (cached on the inputs' values).

    Notes
    -----
    With ``tau = t/dt``, ``y = (q, dt q')`` and ``u = dt^2 p``, the augmented system
    ``z = (y, u_k, u_{k+1} - u_k)`` has ``dz/dtau = M z`` with
    ``M = [[0, 1, 0, 0], [-h^2, -2 zeta h, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]]``,
    ``h = omega dt``. ``E = expm(M)`` gives ``F = E[:2, :2]``,
    ``G0 = E[:2, 2] - E[:2, 3]`` and ``G1 = E[:2, 3]`` (zoh: ``G0 = E[:2, 2]``, ``G1 = 0``),
    which are then rescaled to physical units by powers of dt (exact up to one rounding).
    Digest M8(d); the dimensionless form keeps each entry accurate to a few ulps.
    """
    omega, zeta = _check_modal(omega, zeta)
    dt = _check_dt(dt)
    if hold not in HOLDS:
        raise ValueError(f"hold: expected one of {HOLDS}, found {hold!r}")
    return _cached_coefficients(omega.tobytes(), zeta.tobytes(), dt, hold)


@functools.lru_cache(maxsize=32)
def _cached_coefficients(omega_bytes, zeta_bytes, dt, hold):
    omega = np.frombuffer(omega_bytes, dtype=np.float64)
    zeta = np.frombuffer(zeta_bytes, dtype=np.float64)
    h = omega * dt
    m = np.zeros((omega.size, 4, 4))
    m[:, 0, 1] = 1.0
    m[:, 1, 0] = -(h * h)
    m[:, 1, 1] = -2.0 * zeta * h
    m[:, 1, 2] = 1.0
    m[:, 2, 3] = 1.0
    e = expm(m) if omega.size else m
    if hold == "foh":
        g0, g1 = e[:, :2, 2] - e[:, :2, 3], e[:, :2, 3]
    else:
        g0, g1 = e[:, :2, 2], np.zeros((omega.size, 2))
    coef = Recurrence(
        f11=e[:, 0, 0], f12=e[:, 0, 1] * dt, f21=e[:, 1, 0] / dt, f22=e[:, 1, 1],
        g0d=g0[:, 0] * (dt * dt), g1d=g1[:, 0] * (dt * dt),
        g0v=g0[:, 1] * dt, g1v=g1[:, 1] * dt,
        c=2.0 * zeta * omega, k=omega * omega,
    )
    out = []
    for x in coef:
        x = np.ascontiguousarray(x, dtype=np.float64)
        x.flags.writeable = False
        out.append(x)
    return Recurrence(*out)


def solve_uncoupled(omega, zeta, force, dt, d0=None, v0=None, *, hold="foh", backend="auto",
                    out=None):
    """Modal transient of uncoupled unit-mass modes, exact for the held force.

    Parameters
    ----------
    omega : array_like, shape (n_modes,)
        Circular frequencies [rad/s], ``>= 0``; 0 marks a rigid-body mode.
    zeta : array_like, shape (n_modes,)
        Damping ratios [-], ``>= 0``; any regime (under-, critically, over-damped).
    force : array_like, shape (..., n_modes, n_steps)
        Modal force per unit modal mass [q/s^2] at ``t_k = k dt``. Leading dimensions are
        independent cases solved together.
    dt : float
        Time step [s].
    d0, v0 : array_like, shape (..., n_modes), optional
        Initial modal displacement [q] and velocity [q/s]; broadcast to
        ``force.shape[:-1]``; zero if None.
    hold : {"foh", "zoh"}
        ``"foh"``: force linear between samples; ``"zoh"``: constant over each step at the
        value of its start.
    backend : {"auto", "numba", "numpy"}
        Kernel; ``"auto"`` is the compiled numba kernel, ``"numpy"`` the reference kernel.
        Results are bitwise identical.
    out : tuple of 3 ndarrays, optional
        Buffers for ``(d, v, a)``: float64, C-contiguous, writeable, shape
        ``force.shape``, not overlapping ``force``. Reusing them across calls saves the
        page faults of fresh output memory (about a third of the solve time for large
        batches).

    Returns
    -------
    Response
        ``(d, v, a)``, each shape ``force.shape``; ``d[..., 0] = d0``, ``v[..., 0] = v0``,
        ``a = p - 2 zeta omega v - omega^2 d`` [q, q/s, q/s^2].

    Raises
    ------
    ValueError
        Naming the argument (and the first bad index) for non-finite values, negative
        omega or zeta, shape mismatches, ``dt <= 0`` or non-finite, unknown hold/backend.

    Notes
    -----
    Digest M8(d) (exact piecewise-linear recurrence), coefficients from
    :func:`recurrence_coefficients`.
    """
    coef = recurrence_coefficients(omega, zeta, dt, hold)
    p, x0 = _check_force_and_ic(force, d0, v0, coef.k.size)
    kernel = _select_kernel(backend)
    shape = p.shape
    n_modes, n_steps = shape[-2], shape[-1]
    p2 = p.reshape(-1, n_steps)
    d, v, a = (np.empty_like(p2) for _ in range(3)) if out is None else _check_out(out, p)
    d[:, 0] = x0[0].reshape(-1)
    v[:, 0] = x0[1].reshape(-1)
    if p2.shape[0]:
        kernel(*coef, n_modes, p2, d, v, a)
    if out is not None:
        return Response(*out)
    return Response(d.reshape(shape), v.reshape(shape), a.reshape(shape))


def run_recurrence(coef, p, d, v, a, n_modes):
    """The compiled recurrence on validated 2-D row views, no checks (internal fast path).

    ``p``, ``d``, ``v``, ``a``: float64 arrays of shape (rows, n) (views of larger arrays
    allowed), row ``r`` being mode ``r % n_modes`` of :class:`Recurrence` ``coef``;
    ``d[:, 0]`` and ``v[:, 0]`` hold the initial state. Fills ``a[:, 0]`` and columns 1..
    of ``d``, ``v``, ``a`` exactly as :func:`solve_uncoupled` does. Because step ``k + 1``
    depends only on step ``k``, a record solved in consecutive column ranges that overlap
    by one column (the last state of one is the first of the next) has the bits of one
    call over the whole record.
    """
    if p.shape[0]:
        _kernel_numba(*coef, n_modes, p, d, v, a)


# --- validation -------------------------------------------------------------------------

def _first_bad(mask):
    idx = np.argwhere(mask)[0]
    return tuple(int(i) for i in idx) if idx.size > 1 else int(idx[0])


def _check_finite(name, x):
    # A sum is finite unless some element is non-finite (or the sum overflows): one cheap
    # pass with no temporary; the element-wise mask only when it is not.
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.sum(x)):
            return
    bad = ~np.isfinite(x)
    if bad.any():
        i = _first_bad(bad)
        raise ValueError(f"{name}: expected finite values, found {x[i]!r} at index {i}")


def _check_modal(omega, zeta):
    omega = np.asarray(omega, dtype=np.float64)
    zeta = np.asarray(zeta, dtype=np.float64)
    for name, x in (("omega", omega), ("zeta", zeta)):
        if x.ndim != 1:
            raise ValueError(f"{name}: expected shape (n_modes,), found shape {x.shape}")
        _check_finite(name, x)
        if (x < 0).any():
            i = _first_bad(x < 0)
            raise ValueError(f"{name}: expected values >= 0, found {x[i]!r} at index {i}")
    if zeta.shape != omega.shape:
        raise ValueError(f"zeta: expected shape {omega.shape} (as omega), found {zeta.shape}")
    return np.ascontiguousarray(omega), np.ascontiguousarray(zeta)


def _check_dt(dt):
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt: expected a finite number > 0 (seconds), found {dt!r}") from None
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a finite number > 0 (seconds), found {dt!r}")
    return dt


def _check_force_and_ic(force, d0, v0, n_modes):
    p = np.asarray(force, dtype=np.float64)
    if p.ndim < 2 or p.shape[-2] != n_modes or p.shape[-1] < 1:
        raise ValueError(
            f"force: expected shape (..., n_modes={n_modes}, n_steps>=1), found {p.shape}"
        )
    _check_finite("force", p)
    p = np.ascontiguousarray(p)
    x0 = []
    for name, x in (("d0", d0), ("v0", v0)):
        if x is None:
            x0.append(np.zeros(p.shape[:-1]))
            continue
        x = np.asarray(x, dtype=np.float64)
        try:
            x = np.broadcast_to(x, p.shape[:-1])
        except ValueError:
            raise ValueError(
                f"{name}: expected shape {p.shape[:-1]} (force.shape[:-1]), found {x.shape}"
            ) from None
        _check_finite(name, x)
        x0.append(x)
    return p, x0


def _check_out(out, p):
    if not (isinstance(out, (tuple, list)) and len(out) == 3):
        raise ValueError("out: expected a tuple of 3 arrays (d, v, a)")
    bufs = []
    for name, x in zip("dva", out):
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == p.shape
                and x.flags.c_contiguous and x.flags.writeable):
            raise ValueError(f"out: expected {name} as a writeable C-contiguous float64 array "
                             f"of shape {p.shape}")
        if np.may_share_memory(x, p) or any(np.may_share_memory(x, y) for y in bufs):
            raise ValueError(f"out: {name} overlaps force or another output")
        bufs.append(x.reshape(-1, p.shape[-1]))
    return bufs


# --- kernels ----------------------------------------------------------------------------

def _select_kernel(backend):
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, found {backend!r}")
    return _kernel_numpy if backend == "numpy" else _kernel_numba


def _row_numpy(coef, rows):
    """Per-row copies of the per-mode coefficients (row r is mode r % n_modes)."""
    n_modes = coef[0].size
    return [np.tile(x, rows // n_modes) for x in coef]


def _kernel_numpy(f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k, n_modes, p, d, v, a,
                  chunk=256):
    """Time-major state recurrence vectorised over rows; same operation order as numba."""
    rows, n_steps = p.shape
    f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k = _row_numpy(
        (f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k), rows)
    dk, vk = d[:, 0].copy(), v[:, 0].copy()
    t1, t2 = np.empty(rows), np.empty(rows)
    for k0 in range(0, n_steps - 1, chunk):
        k1 = min(n_steps - 1, k0 + chunk)
        pt = p[:, k0:k1 + 1].T.copy()
        fd = g0d * pt[:-1] + g1d * pt[1:]  # forcing terms (k1-k0, rows)
        fv = g0v * pt[:-1] + g1v * pt[1:]
        dt_, vt_ = np.empty_like(fd), np.empty_like(fv)
        for j in range(k1 - k0):
            np.multiply(f11, dk, out=t1)
            np.multiply(f12, vk, out=t2)
            t1 += t2
            np.add(t1, fd[j], out=dt_[j])
            np.multiply(f21, dk, out=t1)
            np.multiply(f22, vk, out=t2)
            t1 += t2
            np.add(t1, fv[j], out=vt_[j])
            dk, vk = dt_[j], vt_[j]
        d[:, k0 + 1:k1 + 1] = dt_.T
        v[:, k0 + 1:k1 + 1] = vt_.T
    np.multiply(c[:, None], v, out=a)
    a += k[:, None] * d
    np.subtract(p, a, out=a)


def _kernel_row(f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k, n_modes, p, d, v, a, r):
    m = r % n_modes
    a11, a12, a21, a22 = f11[m], f12[m], f21[m], f22[m]
    b0d, b1d, b0v, b1v, cm, km = g0d[m], g1d[m], g0v[m], g1v[m], c[m], k[m]
    dk, vk, pk = d[r, 0], v[r, 0], p[r, 0]
    a[r, 0] = pk - (cm * vk + km * dk)
    for i in range(1, p.shape[1]):
        pn = p[r, i]
        dn = (a11 * dk + a12 * vk) + (b0d * pk + b1d * pn)
        vn = (a21 * dk + a22 * vk) + (b0v * pk + b1v * pn)
        d[r, i], v[r, i], a[r, i] = dn, vn, pn - (cm * vn + km * dn)
        dk, vk, pk = dn, vn, pn


def _kernel_pairs(f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k, n_modes, p, d, v, a):
    """Rows two at a time (two independent dependency chains hide FP latency).

    Each row still sees exactly the operations of ``_kernel_row``, so pairing never
    changes a result bit.
    """
    rows, n_steps = p.shape
    for r in range(0, rows - 1, 2):
        m, n = r % n_modes, (r + 1) % n_modes
        a11, a12, a21, a22 = f11[m], f12[m], f21[m], f22[m]
        b0d, b1d, b0v, b1v, cm, km = g0d[m], g1d[m], g0v[m], g1v[m], c[m], k[m]
        e11, e12, e21, e22 = f11[n], f12[n], f21[n], f22[n]
        h0d, h1d, h0v, h1v, cn, kn = g0d[n], g1d[n], g0v[n], g1v[n], c[n], k[n]
        dk, vk, pk = d[r, 0], v[r, 0], p[r, 0]
        ek, uk, qk = d[r + 1, 0], v[r + 1, 0], p[r + 1, 0]
        a[r, 0] = pk - (cm * vk + km * dk)
        a[r + 1, 0] = qk - (cn * uk + kn * ek)
        for i in range(1, n_steps):
            pn, qn = p[r, i], p[r + 1, i]
            dn = (a11 * dk + a12 * vk) + (b0d * pk + b1d * pn)
            vn = (a21 * dk + a22 * vk) + (b0v * pk + b1v * pn)
            en = (e11 * ek + e12 * uk) + (h0d * qk + h1d * qn)
            un = (e21 * ek + e22 * uk) + (h0v * qk + h1v * qn)
            d[r, i], v[r, i], a[r, i] = dn, vn, pn - (cm * vn + km * dn)
            d[r + 1, i], v[r + 1, i], a[r + 1, i] = en, un, qn - (cn * un + kn * en)
            dk, vk, pk, ek, uk, qk = dn, vn, pn, en, un, qn
    if rows % 2:
        _kernel_row(f11, f12, f21, f22, g0d, g1d, g0v, g1v, c, k, n_modes, p, d, v, a,
                    rows - 1)


# No fastmath: no reassociation or FMA contraction, so the bits match numpy's.
_kernel_row = numba.njit(cache=True, nogil=True)(_kernel_row)
_kernel_numba = numba.njit(cache=True, nogil=True)(_kernel_pairs)
