"""Liftoff: switching between the pad (launcher-fixed) and free-free mode sets.

S66 Sec. 4.3.2 (Eqs 4.6-4.8; methods digest M14, M15, M17). The vehicle sits on a
compression-only launcher spring. While the spring carries compression the response runs
on the *pad* mode set (vehicle + launcher spring, fixed to ground). When the contact force
would go tensile the state is transferred to the *free* mode set (free-free vehicle,
rigid-body modes included) and the solution continues there; when the gap closes again
(chatter, recontact) it is transferred back to the pad set, and so on.

Both mode sets are defined on the SAME physical DOF set, with one shared lumped mass
matrix. The launcher here is springs to ground, so the launcher-alone fixed mode set
``Phi_L`` of S66 Eq 4.7 is empty and the free set is just the vehicle's free-free modes.
The door stays open: a launcher with its own mass DOFs is handled by passing, as ``free``,
the block-diagonal set ``blockdiag(Phi_V, Phi_L)`` assembled on the same DOFs, and a
:class:`Contact` with ``ref_dof`` set to the launcher DOF (relative deflection of S66's
masses 2 and 5).

Conventions
-----------
* Axis: the contact DOF's displacement ``x_c`` is positive up/forward (along the thrust),
  measured from the position where the launcher spring is unstressed. Under gravity on the
  pad ``x_c = -W/k < 0``.
* Contact force on the vehicle (compression only): ``F_c = -k x_c`` while ``x_c < 0``
  (pushes up), zero otherwise. The pad mode set already contains the spring ``k``; the
  free set does not. The switching criterion is displacement based, as in the seed
  ("relative deflection >= 0"): pad -> free at the first time ``x_c >= 0``, free -> pad at
  the first time ``x_c < 0``. Modal damping is not part of the contact force.
* Forces are physical, dense ``(..., n_dof, n_steps)`` [force unit] on the common time
  grid ``t_i = i dt``, linearly interpolated between samples (first-order hold); gravity
  is an applied force ``-m_i g`` on each mass. Leading dimensions are independent cases.
* Initial state ``d0``, ``v0`` is physical ``(..., n_dof)`` and is projected on the pad
  set (``q = phi' M x``); every case starts on the pad.

Switch location and transfer (per event)
----------------------------------------
1. The active set is solved with the exact recurrence (the compiled kernel of
   ``transient.solve_uncoupled``) from the segment start, for all cases on that set at
   once, over a prefix of the record extended until every case's switch is inside it.
2. The first step ``k`` whose end satisfies the switch condition is found; the crossing
   inside ``(t_{k-1}, t_k]`` is located on the contact displacement of an exact sub-step
   of length ``h`` from the state at ``k-1`` with the linearly interpolated force
   (``solve_uncoupled`` with ``dt = h`` on a 2-sample force), by a bracketed Newton
   iteration (exact slope: the contact velocity; bisection safeguard; 1e-12 dt).
3. The physical state at ``t_s = t_{k-1} + h`` is transferred to the other set (Eq 4.8
   under truncation, residual corrected; exact for full sets), see below.
4. The other set is integrated for the remaining ``dt - h`` so that it lands back on the
   grid at step ``k``; the next segment starts there.

Transfer with truncated sets (issue 15). Each set recovers its physical deflection by mode
acceleration, ``x = phi q + R f`` with ``R = flex - phi_e omega_e^-2 phi_e'`` its residual
flexibility (:attr:`ModeSet.flex`): the same state the contact deflection (``Contact
.residual``) and the campaign's loads use. The transfer projects that state, not the
mode-displacement part alone: ``q' = phi'^T M (x - R' f')``, ``f'`` the new set's applied
force, so ``phi' q' + R' f'`` reproduces ``x`` in the mass metric. Why this rather than
the plain projection: the quasi-static part that neither truncated set carries in its
modes is exactly ``R f``; the plain projection drops it, which moved the recovered contact
deflection by ~1e-3 in at every campaign liftoff (spurious recontacts one dwell later) and
stepped loads and accelerations at the switch. What the projection still loses at the
contact DOF, ``delta = x_c(old) - x_c(new)`` at ``t_s``, is carried as a constant gap
offset of the new set's contact deflection until the next switch (``Event.gap_offset``,
``Segment.offset``): the contact deflection is continuous, and ``delta = 0`` in the
all-modes limit. A constant is the static limit of the lost high-mode content and needs
no assumed decay rate; measured offsets are 1e-5 of the static launcher deflection.

Reverse switches must be physical: at least ``min_dwell`` (default ``3 dt``) after the
switch, and a recontact needs the gap to have opened (``x_c > 0`` on an earlier step of
the segment) before it closes; a re-liftoff needs the spring to have been compressed
first. Otherwise the reverse condition must hold on every step of the last ``min_dwell``.
Events shorter than a step are not resolved.

Held-down launches (``hold_until``, ``hold_release``)
-----------------------------------------------------
Until ``hold_until`` the launcher connection is bilateral (the holddown clamps the vehicle
on the pad set). At that instant the contact deflection is evaluated on an exact sub-step;
if the spring is in tension the case switches to the free set there, and the holddown's
force at that instant, ``F_r = -k x_c(t_hold)`` (tension, <= 0), is kept as an applied
force ``F_r * hold_release(t)`` at the contact DOF (S66 Fig. 4.13: the holddown force
bleeds off from the clamp force it had), so the launcher force is continuous at the
release. Without ``hold_release`` the clamp force vanishes as a step (instantaneous
release). If the spring is in compression at ``hold_until`` the holddown carries nothing
(``F_r = 0``) and liftoff is the first later crossing.

Performance: the recurrence is time-invariant, so in each round all cases on one set are
solved in one batched call, each case's forcing shifted to a common start index. One round
per switch of the case with the most switches; the sub-step root finds and transfers are a
per-event Python loop (about 3-4 two-sample solves each, ~1-2 ms per event).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from .errors import InputError
from .recovery import add_outer, add_row_offsets
from .static import static_modal_ic
from .transient import recurrence_coefficients, run_recurrence, solve_uncoupled

SET_NAMES = ("pad", "free")
NORM_TOL = 1e-6  # mass-normalisation check, relative to 1
ROOT_TOL = 1e-12  # switch-time tolerance, fraction of dt
DWELL_STEPS = 3  # default min_dwell in steps: a phase shorter than 3 samples is not resolved


def _frozen(a, dtype=float):
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ModeSet:
    """One mode set of the physical DOF set.

    Parameters
    ----------
    phi : ndarray, shape (n_dof, n_modes)
        Mass-normalised mode shapes (``phi' M phi = I``) [1/sqrt(mass)].
    omega : ndarray, shape (n_modes,)
        Circular frequencies [rad/s]; ignored (taken as 0) for rigid modes.
    zeta : ndarray, shape (n_modes,)
        Fraction of critical damping [-].
    rigid : ndarray of bool, shape (n_modes,), optional
        Rigid-body modes; default ``omega == 0``.
    name : str
        Label used in messages.
    flex : ndarray, shape (n_dof, n_dof), optional
        Exact static flexibility of the model the set was cut from [length/force]
        (``K^-1`` fixed, the inertia-relief flexibility free; ``ModalModel.flex_f``). With
        it on both sets the state transfer at a switch carries the residual static
        deflection ``R f`` (``R = flex - phi_e omega_e^-2 phi_e'``) that each truncated set
        recovers by mode acceleration (see :func:`solve_liftoff`). None: mode displacement
        transfer (exact for full sets).
    """

    phi: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    rigid: np.ndarray | None = None
    name: str = "modes"
    flex: np.ndarray | None = None

    def __post_init__(self):
        phi = _frozen(self.phi)
        if phi.ndim != 2:
            raise InputError(f"{self.name}.phi", "a 2-D array (n_dof, n_modes)", phi.shape)
        n = phi.shape[1]
        rigid = np.asarray(self.omega) == 0 if self.rigid is None else self.rigid
        for key, val, dtype in (("omega", self.omega, float), ("zeta", self.zeta, float),
                                ("rigid", rigid, bool)):
            arr = _frozen(np.broadcast_to(val, (n,)) if np.ndim(val) == 0 else val, dtype)
            if arr.shape != (n,):
                raise InputError(f"{self.name}.{key}", f"shape ({n},) (one per mode)", arr.shape)
            object.__setattr__(self, key, arr)
        object.__setattr__(self, "phi", phi)
        if not (np.all(np.isfinite(self.omega)) and np.all(self.omega >= 0)):
            raise InputError(f"{self.name}.omega", "finite values >= 0 [rad/s]")
        if not (np.all(np.isfinite(self.zeta)) and np.all(self.zeta >= 0)):
            raise InputError(f"{self.name}.zeta", "finite values >= 0")
        if self.flex is not None:
            flex = _frozen(self.flex)
            if flex.shape != (phi.shape[0],) * 2 or not np.all(np.isfinite(flex)):
                raise InputError(f"{self.name}.flex",
                                 f"finite values of shape {(phi.shape[0],) * 2}", flex.shape)
            object.__setattr__(self, "flex", flex)

    @classmethod
    def from_model(cls, model, name=None) -> "ModeSet":
        """From any object with ``phi``, ``omega`` [rad/s], ``damping``, ``rigid`` (ModalModel);
        its exact flexibility ``flex_f`` (if any) becomes :attr:`flex`."""
        return cls(model.phi, model.omega, model.damping, model.rigid,
                   name or getattr(model, "condition", "modes"), getattr(model, "flex_f", None))

    @property
    def n_modes(self) -> int:
        return self.phi.shape[1]

    @property
    def omega_solve(self) -> np.ndarray:
        """Frequencies passed to the recurrence: exactly 0 on rigid modes [rad/s]."""
        return np.where(self.rigid, 0.0, self.omega)

    def residual_flexibility(self) -> np.ndarray | None:
        """``flex - phi_e diag(omega_e^-2) phi_e'`` [length/force] (None without ``flex``):
        the static deflection per unit force that the retained elastic modes miss."""
        if self.flex is None:
            return None
        e = ~np.asarray(self.rigid)
        phi_e = self.phi[:, e]
        return self.flex - (phi_e / self.omega[e] ** 2) @ phi_e.T


@dataclass(frozen=True)
class Contact:
    """Unilateral (compression-only) launcher spring at one DOF.

    Parameters
    ----------
    dof : int
        Index of the contact DOF (e.g. the axial DOF of the vehicle's support node).
    k : float
        Launcher spring stiffness [force/length], > 0. Used for the contact force
        ``F_c = -k x_c`` on the pad; the pad mode set must already contain it.
    ref_dof : int or None
        Launcher-side DOF for a relative contact deflection ``x_c = x[dof] - x[ref_dof]``
        (launcher with its own mass DOFs); None: the spring goes to ground.
    residual : (ndarray, ndarray), optional
        Residual static flexibility rows at the contact, ``(r_pad, r_free)``, each shape
        (n_dof,) [length/force]: the exact static flexibility row minus its retained-mode
        part (``flex[c] - (phi_e omega_e^-2 phi_e')[c]``). With them the contact deflection
        is recovered by mode acceleration, ``x_c = row q + r f(t)``, so truncated mode sets
        still find liftoff where the launcher force really reaches zero. None: mode
        displacement only (exact for full mode sets).
    """

    dof: int
    k: float
    ref_dof: int | None = None
    residual: tuple | None = None

    def __post_init__(self):
        if not (np.isscalar(self.k) and np.isfinite(self.k) and self.k > 0):
            raise InputError("contact.k", "a finite stiffness > 0 [force/length]", self.k)
        for key in ("dof", "ref_dof"):
            v = getattr(self, key)
            if v is not None and not isinstance(v, (int, np.integer)):
                raise InputError(f"contact.{key}", "an integer DOF index", v)

    def row(self, phi: np.ndarray) -> np.ndarray:
        """Contact displacement per unit modal coordinate, shape (n_modes,) [length]."""
        r = phi[self.dof]
        return r - phi[self.ref_dof] if self.ref_dof is not None else r


def residual_flexibility_row(flex, mset: "ModeSet", dof: int) -> np.ndarray:
    """Residual static flexibility row of a truncated mode set at one DOF [length/force].

    ``flex[dof] - sum_e phi_e[dof] phi_e / omega_e^2`` over the set's elastic modes: the
    static deflection of ``dof`` per unit force that the retained modes miss (``flex`` is
    the exact flexibility: ``K^-1`` for a fixed model, the inertia-relief flexibility for a
    free one). Used as :attr:`Contact.residual`.
    """
    flex = np.asarray(flex, float)
    e = ~np.asarray(mset.rigid)
    phi_e = mset.phi[:, e]
    return flex[dof] - (phi_e[dof] / mset.omega[e] ** 2) @ phi_e.T


@dataclass(frozen=True, eq=False)
class SparseForce:
    """Physical forces on a few DOFs plus a constant force on all of them.

    Equivalent to the dense ``f[..., dofs, :] += values; f += constant[:, None]``, without
    ever forming the dense ``(..., n_dof, n_steps)`` array: the modal force of each set is
    ``phi[dofs]' values + phi' constant``.

    Parameters
    ----------
    dofs : ndarray of int, shape (n_f,)
        DOF indices that carry a force history (distinct).
    values : ndarray, shape (..., n_f, n_steps)
        Their histories [force unit].
    constant : ndarray, shape (n_dof,), optional
        A constant force on every DOF (gravity ``-m g``) [force unit].
    """

    dofs: np.ndarray
    values: np.ndarray
    constant: np.ndarray | None = None

    def dense(self, n_dof: int) -> np.ndarray:
        """The equivalent dense force (for tests and small problems)."""
        v = np.asarray(self.values, float)
        f = np.zeros(v.shape[:-2] + (n_dof, v.shape[-1]))
        f[..., np.asarray(self.dofs), :] = v
        if self.constant is not None:
            f += np.asarray(self.constant, float)[:, None]
        return f


class Segment(NamedTuple):
    """Modal response of one case on one mode set over steps ``start:stop`` (stop exclusive).

    ``d``, ``v``, ``a`` have shape (n_modes of that set, stop - start) [modal units].
    ``case`` is the flat (C-order) index into the batch shape. A *streamed* segment
    (:func:`solve_liftoff` ``stream_above``) has ``d = v = a = None`` and computes its
    columns on demand (``stream``, a :class:`SegmentStream`); :meth:`columns` serves both.
    """

    case: int
    set_name: str
    start: int
    stop: int
    d: np.ndarray | None
    v: np.ndarray | None
    a: np.ndarray | None
    offset: float = 0.0  # contact gap offset of the segment [length] (see Event.gap_offset)
    stream: "SegmentStream | None" = None

    def columns(self, k0: int, k1: int) -> tuple:
        """``(d, v, a)`` of the segment's columns ``k0:k1`` (views; a streamed segment's
        are valid until its next call, which must start at or before ``k1``, not before
        ``k0``, or restart at 0)."""
        if self.stream is not None:
            return self.stream.columns(k0, k1)
        return self.d[:, k0:k1], self.v[:, k0:k1], self.a[:, k0:k1]

    def response(self, which: str) -> np.ndarray:
        """``d``, ``v`` or ``a`` over the whole segment (computed whole if streamed)."""
        if self.stream is None:
            return getattr(self, which)
        return self.stream.whole()["dva".index(which)]


class SegmentStream:
    """A segment's modal response computed on demand in windows of ``WINDOW`` columns: the
    recurrence continued exactly from the last state held (overlap one column), so every
    column has the bits of one solve over the whole segment.

    Reads go forward: a call starts inside or at the end of the columns the previous one
    held, or restarts at column 0 (the solve is then run again). The modal forces ``p``
    (n_modes, n) are read in place.
    """

    WINDOW = 4096

    def __init__(self, coef, n_modes: int, q0: np.ndarray, qd0: np.ndarray, p: np.ndarray):
        self.coef, self.n_modes, self.p = coef, n_modes, p
        self.q0, self.qd0 = q0, qd0
        self.n_steps = p.shape[1]
        self._buf = None
        self._lo = self._hi = 0  # columns held: [lo, hi)

    def columns(self, k0: int, k1: int) -> tuple:
        if not 0 <= k0 < k1 <= self.n_steps:
            raise ValueError(f"columns {k0}:{k1} of a {self.n_steps}-step segment")
        if not (self._lo <= k0 and k1 <= self._hi):
            if k0 == 0:
                self._run(0, k1)
            elif self._hi and self._lo <= k0 <= self._hi:  # from the state held at k0 (or hi - 1)
                self._run(min(k0, self._hi - 1), k1)
            else:
                raise ValueError(f"streamed segment: columns {k0}:{k1} after "
                                 f"{self._lo}:{self._hi} (read forward, or from 0)")
        o = k0 - self._lo
        return tuple(b[:, o:o + k1 - k0] for b in self._buf)

    def _run(self, c0: int, k1: int) -> None:
        """Solve columns ``c0:`` (at least to ``k1``) into the window; the state at ``c0``
        is the initial one (c0 = 0) or the window's last column (c0 = hi - 1)."""
        width = min(self.n_steps - c0, max(self.WINDOW, k1 - c0))
        if c0 == 0:
            q, qd = self.q0, self.qd0
        else:  # copied: a wider window is new memory
            j = c0 - self._lo
            q, qd = self._buf[0][:, j].copy(), self._buf[1][:, j].copy()
        if self._buf is None or self._buf[0].shape[1] < width:
            self._buf = tuple(np.empty((self.n_modes, max(width, self.WINDOW)))
                              for _ in range(3))
        d, v, a = self._buf
        d[:, 0], v[:, 0] = q, qd
        run_recurrence(self.coef, self.p[:, c0:c0 + width], d[:, :width], v[:, :width],
                       a[:, :width], self.n_modes)
        self._lo, self._hi = c0, c0 + width

    def whole(self) -> tuple:
        """``(d, v, a)`` over the whole segment, new arrays."""
        d, v, a = (np.empty((self.n_modes, self.n_steps)) for _ in range(3))
        d[:, 0], v[:, 0] = self.q0, self.qd0
        run_recurrence(self.coef, self.p, d, v, a, self.n_modes)
        return d, v, a


class Event(NamedTuple):
    """One switch: ``kind`` in {"liftoff", "recontact", "reliftoff"} at ``time`` [s].

    ``step`` is the first grid step on the new set. ``residual`` is the relative transfer
    residual ``max|x - x'| / max|x|`` over displacement and velocity, ``x`` the physical
    state on the old set and ``x'`` its reconstruction on the new one (both with the
    residual static part ``R f`` when the sets carry ``flex``): 0 to round-off for full
    mode sets, the relative size of what the projection loses otherwise. ``velocity``:
    contact velocity ``dx_c/dt`` at the switch on the old set [length/s] (< 0 closing; at a
    recontact ``-velocity`` is the impact velocity); NaN without a contact.
    ``gap_offset``: contact deflection the new set could not carry at the switch, kept
    as a constant offset of its contact deflection until the next switch [length] (0 for
    full sets; see :func:`solve_liftoff`).
    """

    case: int
    kind: str
    time: float
    step: int
    residual: float
    velocity: float = np.nan
    gap_offset: float = 0.0


class ContactPhase(NamedTuple):
    """One contact phase after a recontact (a pad segment that starts with a recontact).

    ``time`` [s] of the recontact; ``impact_velocity`` [length/s], the closing speed of
    the contact DOF there (``-dx_c/dt > 0``); ``peak_force`` [force], the largest launcher
    spring force on the vehicle (compression ``-k x_c``, > 0 pushing up) on the grid steps
    of the phase, and ``peak_time`` [s] its step. A kept holddown force
    (:attr:`LiftoffResult.hold_force`) is a separate mechanism force, not included.
    """

    case: int
    time: float
    impact_velocity: float
    peak_force: float
    peak_time: float


@dataclass(frozen=True, eq=False)
class LiftoffResult:
    """Response of :func:`solve_liftoff`.

    Attributes
    ----------
    dt : float
        Time step [s]; the grid is ``t_i = i dt``, ``i < n_steps``.
    n_steps : int
    batch_shape : tuple
        Leading (case) dimensions of the force.
    sets : dict
        ``{"pad": ModeSet, "free": ModeSet}``.
    segments : list of Segment
        Per case, consecutive segments covering all steps; sorted by case then start.
    active : ndarray of int8, shape (*batch_shape, n_steps)
        Index into ``SET_NAMES`` of the set active at each step (0 pad, 1 free).
    contact_force : ndarray, shape (*batch_shape, n_steps) or None
        Launcher force on the vehicle ``-k x_c`` on the pad, 0 when free [force unit].
    events : list of Event
        All switches, sorted by case then time.
    hold_force : ndarray, shape (*batch_shape, n_steps) or None
        Held-down launches with ``hold_release``: the holddown force kept after the release,
        ``F_r * hold_release`` on the grid steps after the release, 0 before [force unit]
        (the launcher force on the vehicle is ``contact_force + hold_force`` plus any
        mechanism force in the applied forcing). None without ``hold_release``.
    release_force : ndarray, shape batch_shape or None
        Holddown (clamp) force on the vehicle at ``hold_until``, ``F_r = -k x_c`` if the
        spring is in tension there, else 0 [force unit]; NaN where the hold does not end
        inside the record (or the case has none, ``-inf``). None without ``hold_until``.
    contacts : list of ContactPhase
        Contact history: one entry per recontact (sorted by case then time).
    liftoff_time : ndarray, shape batch_shape
        First pad -> free switch time [s]; NaN if the case never left the pad.
    transfer_residual : ndarray, shape batch_shape
        Largest :attr:`Event.residual` of the case's switches [-]; NaN without a switch.
    """

    dt: float
    n_steps: int
    batch_shape: tuple
    sets: dict
    segments: list
    active: np.ndarray
    contact_force: np.ndarray | None
    events: list
    hold_force: np.ndarray | None = None
    release_force: np.ndarray | None = None
    contacts: list = field(default_factory=list)
    liftoff_time: np.ndarray = field(init=False)
    transfer_residual: np.ndarray = field(init=False)

    def __post_init__(self):
        n = int(np.prod(self.batch_shape, dtype=int))
        lt, res = np.full(n, np.nan), np.full(n, np.nan)
        for ev in self.events:
            if ev.kind == "liftoff":
                lt[ev.case] = ev.time
            res[ev.case] = np.fmax(res[ev.case], ev.residual)
        object.__setattr__(self, "liftoff_time", lt.reshape(self.batch_shape))
        object.__setattr__(self, "transfer_residual", res.reshape(self.batch_shape))

    def impact_velocities(self, case: int = 0) -> np.ndarray:
        """Closing speed of the contact DOF at each recontact of one case [length/s]."""
        return np.array([p.impact_velocity for p in self.contacts if p.case == case])

    def launcher_force_peaks(self, case: int = 0) -> np.ndarray:
        """Peak launcher force of each contact phase after a recontact of one case [force]."""
        return np.array([p.peak_force for p in self.contacts if p.case == case])

    def event_times(self, kind: str, case: int = 0) -> np.ndarray:
        """Times [s] of events of ``kind`` for flat case index ``case``."""
        return np.array([e.time for e in self.events if e.case == case and e.kind == kind])

    def recontact_times(self, case: int = 0) -> np.ndarray:
        """Free -> pad switch times [s] of one case."""
        return self.event_times("recontact", case)

    def reliftoff_times(self, case: int = 0) -> np.ndarray:
        """Pad -> free switch times after the first liftoff [s] of one case."""
        return self.event_times("reliftoff", case)


def physical(result: LiftoffResult, which: str = "d") -> np.ndarray:
    """Physical response ``x = phi q`` of the active set on the grid.

    Parameters
    ----------
    result : LiftoffResult
    which : {"d", "v", "a"}
        Displacement [length], velocity [length/s] or acceleration [length/s^2].

    Returns
    -------
    ndarray, shape (*batch_shape, n_dof, n_steps)
    """
    if which not in ("d", "v", "a"):
        raise InputError("which", '"d", "v" or "a"', which)
    n_dof = result.sets["pad"].phi.shape[0]
    out = np.empty((int(np.prod(result.batch_shape, dtype=int)), n_dof, result.n_steps))
    for seg in result.segments:
        out[seg.case, :, seg.start:seg.stop] = result.sets[seg.set_name].phi @ seg.response(which)
    return out.reshape(result.batch_shape + (n_dof, result.n_steps))


def modal(result: LiftoffResult, set_name: str, which: str = "d", fill=np.nan) -> np.ndarray:
    """Modal coordinates of one set on the full grid, ``fill`` where the set is inactive.

    Returns
    -------
    ndarray, shape (*batch_shape, n_modes of the set, n_steps) [modal units]
    """
    if set_name not in SET_NAMES:
        raise InputError("set_name", f"one of {SET_NAMES}", set_name)
    if which not in ("d", "v", "a"):
        raise InputError("which", '"d", "v" or "a"', which)
    n_m = result.sets[set_name].n_modes
    out = np.full((int(np.prod(result.batch_shape, dtype=int)), n_m, result.n_steps), fill, float)
    for seg in result.segments:
        if seg.set_name == set_name:
            out[seg.case, :, seg.start:seg.stop] = seg.response(which)
    return out.reshape(result.batch_shape + (n_m, result.n_steps))


# -- static states ---------------------------------------------------------------------


def free_static_state(free: ModeSet, force0: np.ndarray) -> np.ndarray:
    """Inertia-relief static modal state of a free model (S66 Eq 4.5, M12; ``static.py``).

    Rigid coordinates get zero displacement; elastic ``q_e = phi_e' f0 / omega_e^2`` (the
    self-equilibrated part, since ``phi_e' M phi_r = 0``).

    Parameters
    ----------
    free : ModeSet
    force0 : ndarray, shape (..., n_dof) [force unit]

    Returns
    -------
    ndarray, shape (..., n_modes) [modal displacement]
    """
    return static_modal_ic(free.phi, free.omega, free.rigid, force0)[0]


def pad_static_state(pad: ModeSet, force0: np.ndarray) -> np.ndarray:
    """Static physical deflection on the pad, ``x0 = phi diag(1/omega^2) phi' f0`` (Eq 4.5).

    Exact ``K^-1 f0`` with the full (fixed, no rigid mode) pad set; a modal truncation
    otherwise.

    Parameters
    ----------
    pad : ModeSet
        Must have no rigid modes.
    force0 : ndarray, shape (..., n_dof) [force unit]

    Returns
    -------
    ndarray, shape (..., n_dof) [length]
    """
    if np.any(pad.rigid) or np.any(pad.omega == 0):
        raise InputError("pad", "a fixed mode set without rigid modes")
    return static_modal_ic(pad.phi, pad.omega, pad.rigid, force0)[0] @ pad.phi.T


# -- simpler launch methods (S66 4.3.2, M15) --------------------------------------------


def solve_instantaneous_release(free: ModeSet, mass, force_response, force_initial, dt):
    """Instantaneous-release launch on the free-free modes (S66 Sec. 4.3.2, M15).

    Initial state: the inertia-relief static deflection of the free vehicle under thrust +
    gravity + launcher force (``force_initial``), at rest; response forcing: thrust and
    weight only (``force_response``), so the launcher force vanishes as a step at t = 0.
    The most severe release.

    Parameters
    ----------
    free : ModeSet
        Free-free vehicle modes, rigid modes included.
    mass : ndarray, shape (n_dof, n_dof) or (n_dof,)
        Physical mass [mass]; checks ``phi' M phi = I``.
    force_response : ndarray, shape (..., n_dof, n_steps)
        Thrust + gravity histories, without the launcher [force unit].
    force_initial : ndarray, shape (..., n_dof)
        Thrust + gravity + launcher force at release [force unit].
    dt : float
        Time step [s].

    Returns
    -------
    (d, v, a) : ndarrays, shape (..., n_modes, n_steps) [modal units]
    """
    f = _check_force(force_response, free.phi.shape[0], "force_response")
    mass = _check_mass(mass, free.phi.shape[0])
    _check_normalised(free, mass, "free")
    f0 = np.asarray(force_initial, float)
    if f0.shape != f.shape[:-1]:
        raise InputError("force_initial", f"shape {f.shape[:-1]} (force_response without steps)",
                         f0.shape)
    d0 = free_static_state(free, f0)
    return solve_controlled_release(free, f, dt, d0, np.zeros_like(d0))


def solve_controlled_release(free: ModeSet, force_with_launcher_history, dt, d0=None, v0=None):
    """Controlled-release launch: the launcher force history applied to the free modes (M15).

    Approximate: the vehicle is not truly free until the launcher force is zero (S66).

    Parameters
    ----------
    free : ModeSet
    force_with_launcher_history : ndarray, shape (..., n_dof, n_steps)
        Thrust + gravity + launcher release force (e.g. Fig 4.13, M17) [force unit].
    dt : float
        Time step [s].
    d0, v0 : ndarray, shape (..., n_modes), optional
        Free-set modal initial state; default the inertia-relief static state under the
        t = 0 forces, at rest (a vehicle at rest starts without transient).

    Returns
    -------
    (d, v, a) : ndarrays, shape (..., n_modes, n_steps) [modal units]
    """
    f = _check_force(force_with_launcher_history, free.phi.shape[0], "force_with_launcher_history")
    _check_dt(dt)
    p = np.einsum("dm,...ds->...ms", free.phi, f)
    if d0 is None:
        d0 = free_static_state(free, f[..., 0])
    d0 = _check_state(d0, p.shape[:-1], "d0")
    v0 = np.zeros_like(d0) if v0 is None else _check_state(v0, p.shape[:-1], "v0")
    return solve_uncoupled(free.omega_solve, free.zeta, p, dt, d0, v0)


# -- validation ------------------------------------------------------------------------


def _check_dt(dt):
    if not (np.isscalar(dt) and np.isfinite(dt) and dt > 0):
        raise InputError("dt", "a finite time step > 0 [s]", dt)


def _check_force(force, n_dof, where="force"):
    if isinstance(force, SparseForce):
        v = np.asarray(force.values, float)
        idx = np.asarray(force.dofs, dtype=int)
        if idx.ndim != 1 or v.ndim < 2 or v.shape[-2] != idx.size or v.shape[-1] < 2:
            raise InputError(f"{where}.values", f"shape (..., n_f={idx.size}, n_steps>=2)", v.shape)
        if idx.size and (idx.min() < 0 or idx.max() >= n_dof or np.unique(idx).size != idx.size):
            raise InputError(f"{where}.dofs", f"distinct DOF indices in [0, {n_dof})", idx.tolist())
        if not np.all(np.isfinite(v)):
            raise InputError(f"{where}.values", "finite values")
        if force.constant is not None:
            c = np.asarray(force.constant, float)
            if c.shape != (n_dof,) or not np.all(np.isfinite(c)):
                raise InputError(f"{where}.constant", f"finite values of shape ({n_dof},)", c.shape)
        return force
    f = np.asarray(force, float)
    if f.ndim < 2 or f.shape[-2] != n_dof or f.shape[-1] < 2:
        raise InputError(where, f"shape (..., n_dof={n_dof}, n_steps>=2)", f.shape)
    if not np.all(np.isfinite(f)):
        raise InputError(where, "finite values")
    return f


def _check_mass(mass, n_dof):
    m = np.asarray(mass, float)
    m = np.diag(m) if m.ndim == 1 else m
    if m.shape != (n_dof, n_dof):
        raise InputError("mass", f"shape ({n_dof}, {n_dof}) or ({n_dof},)", np.shape(mass))
    return m


def _check_normalised(mset, mass, where):
    g = mset.phi.T @ mass @ mset.phi
    if not np.allclose(g, np.eye(mset.n_modes), rtol=0, atol=NORM_TOL):
        err = np.abs(g - np.eye(mset.n_modes)).max()
        raise InputError(f"{where}.phi", "mass-normalised modes (phi' M phi = I)",
                         detail=f"max |phi' M phi - I| = {err:.3g}")


def _check_state(x, shape, where):
    x = np.asarray(x, float)
    if x.shape != tuple(shape):
        raise InputError(where, f"shape {tuple(shape)}", x.shape)
    return x


def _check_sets(pad, free, mass, contact, force, switch, contact_required, ws):
    for where, s in (("pad", pad), ("free", free)):
        if not isinstance(s, ModeSet):
            raise InputError(where, "a ModeSet", type(s).__name__)
    n_dof = pad.phi.shape[0]
    if free.phi.shape[0] != n_dof:
        raise InputError("free.phi", f"{n_dof} rows (the pad set's DOF count)", free.phi.shape)
    given = mass
    mass = _check_mass(mass, n_dof)
    for where, s in (("pad", pad), ("free", free)):
        # once per (set, mass) of a caller's workspace: phi' M phi is O(n_dof^2 n_modes)
        ws.memo(("normalised", where), (s, given),
                lambda s=s, where=where: _check_normalised(s, mass, where))
    f = _check_force(force, n_dof)
    if switch not in ("contact", "time"):
        raise InputError("switch", '"contact" or "time"', switch)
    if contact is None:
        if contact_required:
            raise InputError("contact", 'a Contact (required for switch="contact")')
    else:
        if not isinstance(contact, Contact):
            raise InputError("contact", "a Contact", type(contact).__name__)
        for key in ("dof", "ref_dof"):
            v = getattr(contact, key)
            if v is not None and not 0 <= v < n_dof:
                raise InputError(f"contact.{key}", f"a DOF index in [0, {n_dof})", v)
    return mass, f


# -- the switching solver ----------------------------------------------------------------


@dataclass
class _Case:
    """Mutable per-case state of the segment loop."""

    set_idx: int = 0
    start: int = 0
    q: np.ndarray = None
    qd: np.ndarray = None
    t_switch: float = -np.inf
    done: bool = False
    n_liftoff: int = 0
    hold: float = -np.inf  # end of the bilateral holddown [s]
    hold_pending: bool = False  # the hold end is still ahead
    release_force: float = np.nan  # clamp force at the hold end [force]
    release_step: int = -1  # first grid step after the release (held force from here)
    offset: float = 0.0  # contact gap offset of the current segment [length]
    guard: bool = False  # reverse switch only on a physical closure/opening (after a switch)
    seen0: bool = False  # the segment started beyond the contact (release in tension)


def solve_liftoff(pad, free, mass, contact, force, dt, d0=None, v0=None, *, switch="contact",
                  switch_time=None, recontact=True, min_dwell=None,
                  hold_until=None, hold_release=None, workspace=None,
                  stream_above=None) -> LiftoffResult:
    """Liftoff transient switching between pad and free-free mode sets (S66 4.3.2, M14).

    Parameters
    ----------
    pad : ModeSet
        Launcher-fixed modes (vehicle + launcher spring ``contact.k``), S66 Eq 4.6.
    free : ModeSet
        Free-free modes of the same DOFs (rigid modes included), S66 Eq 4.7 (``Phi_L`` empty).
    mass : ndarray, shape (n_dof, n_dof) or (n_dof,)
        Shared lumped physical mass [mass]; may be zero on condensed massless DOFs.
    contact : Contact or None
        Launcher spring. Required for ``switch="contact"``; for ``"time"`` only used for the
        contact-force history (None: no history).
    force : ndarray, shape (..., n_dof, n_steps), or SparseForce
        Physical applied forces (thrust, gravity ``-m g``, ...) on the grid [force unit];
        a :class:`SparseForce` gives the same result without a dense array.
    dt : float
        Time step [s].
    d0, v0 : ndarray, shape (..., n_dof), optional
        Physical initial displacement [length] and velocity [length/s]; default 0. For a
        vehicle at rest use :func:`pad_static_state` of the t = 0 forces.
    switch : {"contact", "time"}
        ``"contact"``: switch on the contact displacement (liftoff and, if ``recontact``,
        recontact). ``"time"``: one pad -> free switch at ``switch_time`` (e.g. a lateral
        model leaving the launcher at the longitudinal model's liftoff time).
    switch_time : float or ndarray, shape batch_shape
        Imposed release time [s] for ``switch="time"``; ``inf``: never.
    recontact : bool
        Allow free -> pad switches when the gap closes.
    min_dwell : float, optional
        Minimum time on a set after a switch before the reverse switch [s]; default
        ``DWELL_STEPS * dt`` (3 steps). A reverse switch also needs a physical closure
        (recontact) or compression (re-liftoff) first, or the reverse condition on every
        step of the last ``min_dwell``.
    hold_until : float or ndarray, shape batch_shape, optional
        Held-down launches (``switch="contact"``): the launcher connection is bilateral
        (holddown arms) until this time [s], so the contact cannot open before it; at that
        time (located on an exact sub-step) the switch happens at once if the spring is in
        tension, otherwise at the first crossing after it. Default: no holddown (free
        launch). ``-inf``: no holddown for that case; ``inf``: never released.
    hold_release : ndarray, shape (*batch_shape, n_steps), optional
        With ``hold_until``: the fraction of the clamp force at the release instant that
        the holddown keeps applying afterwards (e.g. the Fig. 4.13 bleed, 1 at the release).
        The kept force is ``F_r`` at the release instant and ``F_r * hold_release[k]`` on
        each later grid step (linear in between), at the contact DOF (with the opposite
        force on ``ref_dof``); ``F_r = -k x_c(t_hold) <= 0`` is the spring's tension at the
        release instant, so the launcher force is continuous there. Values at steps up to
        the release are not used. Default: the clamp force vanishes at the release.
    workspace : Workspace, optional
        Scratch arrays reused from call to call (a campaign's batches): the modal forces and
        every round's arrays come from it instead of fresh memory. The result's segment
        arrays are then views of the workspace, valid until its next use.
    stream_above : int, optional
        Bytes: a free-set round of ``switch="time"`` (no switch can follow it) whose
        ``d``, ``v``, ``a`` would take more than this is not solved here; its segments are
        streamed (:class:`SegmentStream`: columns on demand, read in windows, the same
        bits), so a large model's free-set histories are never held whole. They read the
        modal forces in place: with a ``workspace``, valid until its next use, like the
        segment views. Default: none.

    Returns
    -------
    LiftoffResult
    """
    ws = workspace if workspace is not None else Workspace()
    mass, f = _check_sets(pad, free, mass, contact, force, switch, switch == "contact", ws)
    _check_dt(dt)
    min_dwell = DWELL_STEPS * float(dt) if min_dwell is None else min_dwell
    if not (np.isscalar(min_dwell) and min_dwell >= 0):
        raise InputError("min_dwell", "a time >= 0 [s]", min_dwell)
    n_dof = pad.phi.shape[0]
    sparse = isinstance(f, SparseForce)
    fv = np.asarray(f.values, float) if sparse else f
    batch, n_steps = fv.shape[:-2], fv.shape[-1]
    n_cases = int(np.prod(batch, dtype=int))
    fv = fv.reshape((n_cases,) + fv.shape[-2:])
    x0 = np.zeros((n_cases, n_dof)) if d0 is None else _check_state(d0, batch + (n_dof,), "d0")
    xd0 = np.zeros((n_cases, n_dof)) if v0 is None else _check_state(v0, batch + (n_dof,), "v0")
    t_rel = _switch_times(switch, switch_time, batch, n_cases)

    sets = (pad, free)
    # Per-case products of one fixed shape: a case's bits never depend on the batch.
    p = [_modal_forces(st.phi, f, fv, n_cases, n_steps,
                       ws.array(("p", k), (n_cases, st.phi.shape[1], n_steps)))
         for k, st in enumerate(sets)]
    rows = [contact.row(s.phi) if contact is not None else None for s in sets]
    xres = _contact_residuals(contact, f, fv, n_cases, n_steps)
    x0, xd0 = x0.reshape(n_cases, n_dof), xd0.reshape(n_cases, n_dof)
    # Eq 4.4 under truncation (M12): q = phi' M x
    q0 = np.array([pad.phi.T @ (mass @ x0[c]) for c in range(n_cases)]).reshape(n_cases, -1)
    qd0 = np.array([pad.phi.T @ (mass @ xd0[c]) for c in range(n_cases)]).reshape(n_cases, -1)
    hold = _hold_times(hold_until, batch, n_cases, switch)
    shape = _hold_shape(hold_release, hold_until, batch, n_cases, n_steps)
    if hold_until is not None:  # held forces are added per case: own arrays per set
        xres = [x.copy() for x in xres]
    # The holddown acts as a dwell on the pad set that ends at the release time.
    cases = [_Case(q=q0[c], qd=qd0[c], t_switch=hold[c] - min_dwell, hold=hold[c],
                   hold_pending=bool(np.isfinite(hold[c]))) for c in range(n_cases)]
    rdof = [0.0, 0.0]
    if contact is not None and contact.residual is not None:
        rdof = [float(contact.row(np.asarray(r, float)[:, None])[0]) for r in contact.residual]
    resid = [ws.memo(("resid", k), (st,), st.residual_flexibility) for k, st in enumerate(sets)]
    ctx = _Context(sets, p, rows, mass, dt, n_steps, switch, t_rel, recontact, min_dwell, xres,
                   None if contact is None else float(contact.k), shape, rdof, resid,
                   f if sparse else None, fv, contact, workspace=ws,
                   stream_above=_check_stream_above(stream_above))
    segments, events = [], []
    while not all(c.done for c in cases):
        for s in (0, 1):
            idx = [i for i, c in enumerate(cases) if not c.done and c.set_idx == s]
            if idx:
                _advance_round(ctx, s, idx, cases, segments, events)

    segments.sort(key=lambda g: (g.case, g.start))
    events.sort(key=lambda e: (e.case, e.time))
    active = np.zeros((n_cases, n_steps), np.int8)
    cforce = None if contact is None else np.zeros((n_cases, n_steps))
    for g in segments:
        active[g.case, g.start:g.stop] = SET_NAMES.index(g.set_name)
        if cforce is not None and g.set_name == "pad":
            cforce[g.case, g.start:g.stop] = -contact.k * (rows[0] @ g.d + g.offset
                                                           + xres[0][g.case, g.start:g.stop])
    hforce = None
    if shape is not None:
        hforce = np.zeros((n_cases, n_steps))
        for i, c in enumerate(cases):
            if c.release_step >= 0 and c.release_force != 0.0:
                hforce[i, c.release_step:] = c.release_force * shape[i, c.release_step:]
        hforce = hforce.reshape(batch + (n_steps,))
    rforce = None
    if hold_until is not None:
        rforce = np.array([c.release_force for c in cases]).reshape(batch)
    contacts = _contact_phases(events, segments, cforce, n_cases, n_steps, dt)
    return LiftoffResult(
        dt=float(dt), n_steps=n_steps, batch_shape=tuple(batch),
        sets={"pad": pad, "free": free}, segments=segments,
        active=active.reshape(batch + (n_steps,)),
        contact_force=None if cforce is None else cforce.reshape(batch + (n_steps,)),
        events=events, hold_force=hforce, release_force=rforce, contacts=contacts)


def _contact_phases(events, segments, cforce, n_cases, n_steps, dt):
    """One :class:`ContactPhase` per recontact: impact velocity and the phase's peak force."""
    if cforce is None:
        return []
    lf = cforce.reshape(n_cases, n_steps)  # the spring's compression: the impact
    stops = {(g.case, g.start): g.stop for g in segments if g.set_name == "pad"}
    out = []
    for ev in events:
        if ev.kind != "recontact":
            continue
        stop = stops[(ev.case, ev.step)]
        phase = lf[ev.case, ev.step:stop]
        j = int(np.argmax(phase))
        out.append(ContactPhase(ev.case, ev.time, -ev.velocity, float(phase[j]),
                                float((ev.step + j) * dt)))
    return out


def _hold_times(hold_until, batch, n_cases, switch):
    if hold_until is None:
        return np.full(n_cases, -np.inf)
    if switch != "contact":
        raise InputError("hold_until", 'only with switch="contact"', switch)
    t = np.asarray(hold_until, float)
    try:
        t = np.broadcast_to(t, batch).reshape(n_cases)
    except ValueError:
        raise InputError("hold_until", f"a scalar or shape {tuple(batch)}", t.shape) from None
    if np.any(np.isnan(t)):
        raise InputError("hold_until", "times [s] (-inf: no holddown, inf: never released)")
    return t


def _hold_shape(hold_release, hold_until, batch, n_cases, n_steps):
    if hold_release is None:
        return None
    if hold_until is None:
        raise InputError("hold_release", "only with hold_until (a held-down launch)")
    a = np.asarray(hold_release, float)
    if a.shape != tuple(batch) + (n_steps,):
        raise InputError("hold_release", f"shape {tuple(batch) + (n_steps,)}", a.shape)
    if not np.all(np.isfinite(a)):
        raise InputError("hold_release", "finite values")
    return a.reshape(n_cases, n_steps)


def _modal_forces(phi, f, fv, n_cases, n_steps, out=None):
    """Modal forces (n_cases, n_modes, n_steps) of dense or sparse physical forces (into
    ``out`` when given)."""
    if not n_cases:
        return np.zeros((0, phi.shape[1], n_steps))
    if isinstance(f, SparseForce):
        rows = phi[np.asarray(f.dofs, dtype=int)].T
        p = np.empty((n_cases, phi.shape[1], n_steps)) if out is None else out
        for c in range(n_cases):  # one product per case, into its place (no stacked copy)
            np.matmul(rows, fv[c], out=p[c])
        if f.constant is not None:
            p_const = phi.T @ np.asarray(f.constant, float)
            for c in range(n_cases):  # numpy's additions, without the broadcast's buffering
                add_row_offsets(p[c], p_const)
        return p
    return np.stack([phi.T @ fv[c] for c in range(n_cases)])


def _switch_times(switch, switch_time, batch, n_cases):
    if switch == "contact":
        return None
    if switch_time is None:
        raise InputError("switch_time", 'a release time [s] (required for switch="time")')
    t = np.asarray(switch_time, float)
    try:
        t = np.broadcast_to(t, batch).reshape(n_cases)
    except ValueError:
        raise InputError("switch_time", f"a scalar or shape {tuple(batch)}", t.shape) from None
    if np.any(np.isnan(t)) or np.any(t < 0):
        raise InputError("switch_time", "times >= 0 [s] (inf: never)")
    return t


@dataclass(frozen=True)
class _Context:
    sets: tuple
    p: list  # modal forces per set, (n_cases, n_modes, n_steps)
    rows: list  # contact rows per set, (n_modes,) or None
    mass: np.ndarray
    dt: float
    n_steps: int
    switch: str
    t_release: np.ndarray | None
    recontact: bool
    min_dwell: float
    xres: list  # residual contact deflection per set, (n_cases, n_steps) [length]
    k: float | None = None  # launcher spring stiffness [force/length]
    hold_shape: np.ndarray | None = None  # (n_cases, n_steps) held-force fraction
    rdof: list = field(default_factory=lambda: [0.0, 0.0])  # residual row at the contact force
    resid: list = field(default_factory=lambda: [None, None])  # residual flexibility per set
    sparse: SparseForce | None = None  # the physical force (sparse form) or None (dense fv)
    fv: np.ndarray | None = None  # physical force values (n_cases, n_f or n_dof, n_steps)
    contact: Contact | None = None
    held: dict = field(default_factory=dict)  # case -> kept holddown force (n_steps,) [force]
    workspace: "Workspace | None" = None
    rounds: list = field(default_factory=lambda: [0])  # rounds solved so far
    stream_above: float | None = None  # bytes of d, v, a above which a last round streams


def _contact_residuals(contact, f, fv, n_cases, n_steps):
    """``r_s . f_c(t)`` per set and case (zeros without ``contact.residual``) [length]."""
    zero = np.zeros((n_cases, n_steps))
    if contact is None or contact.residual is None:
        return [zero, zero]
    out = []
    for r in contact.residual:
        r = np.asarray(r, float)
        if isinstance(f, SparseForce):
            rf = r[np.asarray(f.dofs, dtype=int)]
            x = np.stack([rf @ fv[c] for c in range(n_cases)]) if n_cases else zero
            if f.constant is not None:
                x = x + float(r @ np.asarray(f.constant, float))
        else:
            x = np.stack([r @ fv[c] for c in range(n_cases)]) if n_cases else zero
        out.append(x)
    return out


def _check_stream_above(value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise InputError("stream_above", "a number of bytes >= 0, or None", value)
    return float(value)


def _streamed(ctx, s, idx, cases) -> bool:
    """Whether the round is a free-set round of an imposed switch time (nothing switches
    after it: every case runs to the end of the record) too large to hold whole."""
    if ctx.stream_above is None or ctx.switch != "time" or s != 1:
        return False
    steps = sum(ctx.n_steps - cases[i].start for i in idx)
    return 3 * 8 * ctx.sets[s].omega_solve.size * steps > ctx.stream_above


def _stream_round(ctx, s, idx, cases, segments) -> None:
    """One streamed segment per case, to the end of the record (:class:`SegmentStream`)."""
    mset = ctx.sets[s]
    coef = recurrence_coefficients(mset.omega_solve, mset.zeta, ctx.dt)
    for i in idx:
        c = cases[i]
        stream = SegmentStream(coef, mset.omega_solve.size, np.array(c.q, float),
                               np.array(c.qd, float), ctx.p[s][i, :, c.start:])
        segments.append(Segment(int(i), SET_NAMES[s], c.start, ctx.n_steps, None, None,
                                None, c.offset, stream))
        c.done = True


def _advance_round(ctx, s, idx, cases, segments, events):
    """Solve set ``s`` for cases ``idx`` from their start steps; cut at the first switch.

    The recurrence runs over a prefix of the remaining record, extended (by continuing the
    recurrence, which keeps every bit) until each case's switch, and its hold end, lie
    inside it: the steps after a switch, which the next round solves on the other set, are
    not computed. Every quantity below at step j depends only on steps <= j, so the cut is
    the one a solve over the whole record finds.
    """
    if _streamed(ctx, s, idx, cases):
        return _stream_round(ctx, s, idx, cases, segments)
    idx = np.asarray(idx)
    start = np.array([cases[i].start for i in idx])
    n_valid = ctx.n_steps - start
    t_dwell = np.array([cases[i].t_switch for i in idx]) + ctx.min_dwell
    hold_step = np.array([_hold_step(ctx, cases[i]) for i in idx])  # segment-relative
    run = _RoundSolver(ctx, s, idx, start, cases)
    length = _first_length(ctx, s, idx, start, n_valid, t_dwell, hold_step, run.full)
    while True:
        d, v, a = run.advance(length)
        t_grid = _t_grid(ctx, start, length)
        cond, xc = _switch_condition(ctx, s, idx, d, t_grid, cases)
        eligible = _eligible(ctx, cond, t_grid, n_valid, t_dwell)
        if xc is not None:
            eligible &= _physical_reversal(ctx, s, idx, cases, xc, cond)
        has = eligible.any(axis=1)
        settled = (has | (length >= n_valid)) & ((hold_step < length) | (hold_step >= n_valid))
        if length == run.full or settled.all():
            break
        length = min(run.full, 2 * length)
    first = np.argmax(eligible, axis=1)
    released = {}
    if s == 0 and ctx.switch == "contact":
        for n, i in enumerate(idx):
            c = cases[i]
            if not c.hold_pending:
                continue
            hit = _hold_end(ctx, int(i), c, d[n], v[n], n_valid[n])
            if hit is not None:  # tension at the hold end: the release is the switch
                j, located = hit
                released[n] = located
                has[n], first[n] = True, j
    for n, i in enumerate(idx):
        c = cases[i]
        stop = c.start + (first[n] if has[n] else n_valid[n])
        m = stop - c.start
        # views of the round's buffers (no copy): each segment keeps its steps alive
        segments.append(Segment(int(i), SET_NAMES[s], c.start, stop, d[n, :, :m],
                                v[n, :, :m], a[n, :, :m], c.offset))
        if not has[n]:
            c.done = True
            continue
        j = first[n]
        xc_hi = None if xc is None else float(xc[n, j])
        _switch(ctx, s, int(i), c, stop, d[n, :, j - 1], v[n, :, j - 1], t_dwell[n],
                bool(cond[n, j - 1]), xc_hi, events, released.get(n))


PREFIX_STEPS = 256
"""First prefix of a contact-switch round [steps], doubled until every switch is inside."""


def _t_grid(ctx, start, length) -> np.ndarray:
    """Times [s] of a round's first ``length`` steps, per case (n, length)."""
    return (start[:, None] + np.arange(length)[None, :]) * ctx.dt


def _eligible(ctx, cond, t_grid, n_valid, t_dwell) -> np.ndarray:
    """Steps where the switch may happen: the condition holds at the step end, inside the
    case's record, after the first step and after the dwell."""
    j_ax = np.arange(t_grid.shape[1])[None, :]
    after_dwell = t_grid >= t_dwell[:, None] - ROOT_TOL * ctx.dt
    return cond & (j_ax >= 1) & (j_ax < n_valid[:, None]) & after_dwell


def _hold_step(ctx, c) -> int:
    """Segment-relative grid step of a pending hold end (:func:`_hold_end`), else -1."""
    if not c.hold_pending:
        return -1
    return max(int(np.ceil(c.hold / ctx.dt - ROOT_TOL)), c.start + 1) - c.start


def _first_length(ctx, s, idx, start, n_valid, t_dwell, hold_step, full) -> int:
    """Steps of the round's first prefix: exact for an imposed switch time; the whole record
    on the free set; on the pad set a first guess, doubled as needed."""
    if ctx.switch == "time":
        if s == 1:
            return full
        t_grid = _t_grid(ctx, start, full)
        cond = t_grid >= ctx.t_release[idx][:, None]  # _switch_condition's, without d
        eligible = _eligible(ctx, cond, t_grid, n_valid, t_dwell)
        has = eligible.any(axis=1)
        if not has.all():
            return full
        return min(full, int(np.argmax(eligible, axis=1).max()) + 1)
    if s == 1:  # off the launcher: most cases stay free to the end of the record
        return full
    return min(full, max(PREFIX_STEPS, int(hold_step.max()) + 2))


class Workspace:
    """Scratch arrays kept from one :func:`solve_liftoff` call to the next.

    A campaign solves batch after batch of one shape; fresh arrays of tens of MB each are
    fresh ``mmap`` pages the kernel faults in and zeroes (measured: about half the liftoff
    solve of a 16-case default batch). Arrays are keyed by their use and grown on demand,
    so a worker's memory stays at the largest batch's: callers that solve one model after
    another (the axes of a liftoff case) share one, and its size is the largest solve's.
    The segments of a result are views of these arrays, valid until the next call with
    the same workspace. Not thread safe: one per caller.
    """

    def __init__(self):
        self._arrays: dict = {}
        self._memo: dict = {}

    def memo(self, key, objs: tuple, compute):
        """``compute()``, or its value kept from a call with the same objects (``is``) under
        ``key``: per-set constants of a caller that passes the same sets every batch (one
        entry per objects: the axes of a campaign share one workspace). The entry holds the
        objects, so their ids are never reused while it lives."""
        ids = (key, tuple(id(o) for o in objs))
        hit = self._memo.get(ids)
        if hit is not None and all(a is b for a, b in zip(hit[0], objs)):
            return hit[1]
        value = compute()
        self._memo[ids] = (tuple(objs), value)
        return value

    def array(self, key, shape, capacity: int = 0) -> np.ndarray:
        """A float64 array of ``shape`` (C order, contents undefined) for ``key``; a new
        one holds at least ``capacity`` values (the largest size the key will need)."""
        n = int(np.prod(shape, dtype=np.int64))
        a = self._arrays.get(key)
        if a is None or a.size < n:
            a = self._arrays[key] = np.empty(max(n, int(capacity), 1))
        return a[:n].reshape(shape)


class _RoundSolver:
    """The recurrence of one round, all cases together, each forcing shifted to start at
    index 0 (past a case's record the last force column repeats), extended on demand."""

    def __init__(self, ctx, s, idx, start, cases):
        mset = ctx.sets[s]
        self.full = ctx.n_steps - int(start.min())
        self.p_set, self.idx, self.start, self.n_steps = ctx.p[s], idx, start, ctx.n_steps
        self.n_modes = mset.omega_solve.size
        self.coef = recurrence_coefficients(mset.omega_solve, mset.zeta, ctx.dt)
        self.rows = len(idx) * self.n_modes
        self.ws, self.round = ctx.workspace, ctx.rounds[0]
        ctx.rounds[0] += 1
        # consecutive cases from one start (a first round; or a one-case batch, whose pitch
        # and yaw switch together): the modal forces are read in place, the rows of the
        # set's array from that column on (a view), not copied into a round buffer
        i0, s0 = int(idx[0]), int(start[0])
        self.direct = bool(np.array_equal(idx, np.arange(i0, i0 + len(idx)))
                           and not (start != s0).any())
        self.p_direct = (ctx.p[s][i0:i0 + len(idx)].reshape(self.rows, ctx.n_steps)[:, s0:]
                         if self.direct else None)
        self.q0 = np.concatenate([cases[i].q for i in idx])
        self.qd0 = np.concatenate([cases[i].qd for i in idx])
        self.bufs, self.width, self.done = None, 0, 0  # columns held, columns solved
        self.grown = 0  # buffers taken so far

    def _grow(self, width):
        """2-D row buffers (p, d, v, a) of ``width`` columns holding the columns solved so
        far: every column range of them is a view the kernel writes into. Each growth has
        its own workspace arrays (a wider one never overwrites the narrower one it copies),
        reused by the same round and growth of the next batch (room for twice the width)."""
        g, self.grown = self.grown, self.grown + 1
        room = self.rows * min(self.n_steps, 2 * width)
        new = [self.p_direct if k == 0 and self.direct else
               self.ws.array(("round", self.round, k, g), (self.rows, width), room)
               for k in range(4)]
        if self.bufs is None:
            new[1][:, 0], new[2][:, 0] = self.q0, self.qd0
        else:
            for k in range(4):
                if not (k == 0 and self.direct):
                    new[k][:, :self.done] = self.bufs[k][:, :self.done]
        self.bufs, self.width = new, width

    def advance(self, length):
        """Solve up to ``length`` columns; ``(d, v, a)`` of shape (n, n_modes, length)."""
        if length > self.width:
            self._grow(length)
        p = self.bufs[0]
        lo = self.done
        if length > lo:
            m = self.n_modes
            for n, (i, s0) in enumerate(zip(self.idx, self.start)):
                if self.direct:
                    break
                rows = slice(n * m, (n + 1) * m)
                have = max(0, min(s0 + length, self.n_steps) - s0 - lo)  # its own columns,
                p[rows, lo:lo + have] = self.p_set[i, :, s0 + lo:s0 + lo + have]
                if lo + have < length:  # then its last column repeated
                    p[rows, lo + have:length] = self.p_set[i, :, self.n_steps - 1][:, None]
            c0 = max(lo - 1, 0)  # overlap one column: the last solved state
            run_recurrence(self.coef, *(b[:, c0:length] for b in self.bufs), self.n_modes)
            self.done = length
        shape = (len(self.idx), self.n_modes, self.width)
        return tuple(b.reshape(shape)[:, :, :length] for b in self.bufs[1:])


def _physical_reversal(ctx, s, idx, cases, xc, cond):
    """Where a reverse switch is a physical one (``(n, n_steps)`` bool).

    After a contact switch the contact deflection starts at 0 (continuous by the gap
    offset). A recontact (free -> pad) needs the gap to have opened (``x_c > 0`` on an
    earlier step of the segment) and then closed; a re-liftoff needs the spring to have
    been compressed first. Failing that, the reverse condition must hold on every step of
    the last ``min_dwell`` (the gap stays closed, or open, over the dwell): a state that
    only grazes zero after a switch never switches back.
    """
    out = np.ones(cond.shape, bool)
    n_w = max(1, int(np.ceil(ctx.min_dwell / ctx.dt - ROOT_TOL)))
    for n, i in enumerate(idx):
        c = cases[i]
        if not c.guard:
            continue
        opposite = xc[n] < 0.0 if s == 0 else xc[n] > 0.0
        seen = np.logical_or.accumulate(np.concatenate([[c.seen0], opposite[:-1]]))
        j = np.arange(cond.shape[1])
        # consecutive steps meeting the condition up to and including step j
        run = j - np.maximum.accumulate(np.where(cond[n], -1, j))
        out[n] = seen | (run >= n_w)
    return out


def _hold_end(ctx, case, c, d, v, n_valid):
    """Evaluate the contact at the hold end of a pad case (segment arrays ``d``, ``v``).

    Returns ``(j, (h, (q, qd)))`` (segment-relative step of the switch, its sub-step and
    state) when the spring is in tension at the hold end, else None; records the clamp
    force at the hold end in ``c.release_force``.
    """
    dt = ctx.dt
    k_abs = max(int(np.ceil(c.hold / dt - ROOT_TOL)), c.start + 1)
    j = k_abs - c.start
    if j >= n_valid:  # the hold does not end inside the record
        return None
    c.hold_pending = False
    h = float(np.clip(c.hold - (k_abs - 1) * dt, 0.0, dt))
    mset, row = ctx.sets[0], ctx.rows[0]
    p_lo, p_hi = ctx.p[0][case, :, k_abs - 1], ctx.p[0][case, :, k_abs]
    q, qd = d[:, j - 1], v[:, j - 1]
    qs, qds = _substep(mset, p_lo, p_lo + (p_hi - p_lo) * (h / dt), q, qd, h, dt)
    r_lo = ctx.xres[0][case, k_abs - 1]
    xc = float(row @ qs + r_lo + (ctx.xres[0][case, k_abs] - r_lo) * (h / dt) + c.offset)
    if xc < 0.0:  # resting on the launcher: the holddown carries nothing
        c.release_force = 0.0
        return None
    c.release_force = -ctx.k * xc  # the clamp's tension on the vehicle (<= 0)
    return j, (h, (qs, qds))


def _switch_condition(ctx, s, idx, d, t_grid, cases):
    """``(cond, x_c)``: where the switch away from set ``s`` is called for at the step end,
    and the contact deflection per step (with the segment's gap offset; None for a time
    switch)."""
    if ctx.switch == "time":
        if s == 1:
            return np.zeros(d.shape[::2], bool), None
        return t_grid >= ctx.t_release[idx][:, None], None
    steps = np.minimum(np.rint(t_grid / ctx.dt).astype(int), ctx.n_steps - 1)
    xc = np.stack([ctx.rows[s] @ d[n] + ctx.xres[s][i, steps[n]] + cases[i].offset
                   for n, i in enumerate(idx)])
    if s == 0:
        return xc >= 0.0, xc
    if not ctx.recontact:
        return np.zeros(xc.shape, bool), xc
    return xc < 0.0, xc


def _expm_small(m: np.ndarray) -> np.ndarray:
    """``expm`` of a stack of small matrices (n, 4, 4): scaling and squaring with Taylor.

    The sub-step matrices of :func:`_substep` have norms below a few units; after scaling
    to norm <= 1/2 the degree-18 Taylor remainder is below 1e-24 relative, i.e. the result
    is exact to round-off like :func:`scipy.linalg.expm`, at a small fraction of its cost
    for one-off step lengths (scipy's batched Pade is ~30 ms for 15 modes).

    Compiled (:func:`_taylor_expm`): the same element operations as
    :func:`_expm_small_numpy`, whose stacked products numpy hands to BLAS one 4 x 4 matrix
    at a time (18 + s products of 48 matrices: ~145 us a lateral sub-step, 15-30 us
    compiled). Each product entry is the fused multiply-add chain of the BLAS kernel
    (``acc = fma(t_il, a_lj, acc)``, l = 0..3 from acc = 0); the results are bitwise
    those of the numpy form (tested).
    """
    m = np.ascontiguousarray(m, dtype=float)
    s = _squarings(_stack_norm(m))
    a = np.ascontiguousarray((m / 2.0**s).transpose(1, 2, 0))  # (4, 4, n): n innermost
    out = np.empty_like(a)
    _taylor_expm(a, s, out, np.empty_like(a), np.empty_like(a))
    return out.transpose(2, 0, 1)


def _scaling(m: np.ndarray) -> int:
    """Squarings of :func:`_expm_small`: the 1-norm of the stack scaled to <= 1/2."""
    return _squarings(np.abs(m).sum(axis=-2).max(axis=-1).max(initial=0.0))


def _squarings(norm) -> int:
    return max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0


@numba.njit(cache=True, nogil=True)
def _stack_norm(m):  # pragma: no cover - compiled
    """``np.abs(m).sum(axis=-2).max()`` of a stack (n, 4, 4) (or 0.0 when empty): each
    column sum in numpy's order, rows 0..3 (tested bitwise)."""
    norm = 0.0
    for p in range(m.shape[0]):
        for j in range(4):
            c = abs(m[p, 0, j])
            for i in range(1, 4):
                c = c + abs(m[p, i, j])
            if c > norm:
                norm = c
    return norm


def _expm_small_numpy(m: np.ndarray) -> np.ndarray:
    """The numpy form of :func:`_expm_small` (the reference its compiled kernel matches)."""
    s = _scaling(m)
    a = m / 2.0**s
    eye = np.broadcast_to(np.eye(m.shape[-1]), m.shape)
    out, term = eye.copy(), eye.copy()
    for k in range(1, 19):
        term = term @ a / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


@numba.njit(fastmath={"contract"}, cache=True, nogil=True)
def _product_4x4(x, y, dst, div):  # pragma: no cover - compiled
    """``dst[:, :, p] = (x[:, :, p] @ y[:, :, p]) / div`` for every p (stacks (4, 4, n),
    the stack innermost so each operation runs over p in SIMD lanes): each entry the BLAS
    kernel's fma chain over l = 0..3 from 0 (the ``contract`` flag fuses ``acc + x y`` and
    nothing else: no division or sum is reassociated), then one IEEE division (exact for
    div = 1)."""
    n = x.shape[2]
    for i in range(4):
        for j in range(4):
            for p in range(n):
                acc = 0.0
                for k in range(4):
                    acc += x[i, k, p] * y[k, j, p]
                dst[i, j, p] = acc / div


@numba.njit(cache=True, nogil=True)
def _taylor_expm(a, s, out, term, nxt):  # pragma: no cover - compiled
    """Degree-18 Taylor of each scaled matrix ``a[:, :, p]``, then ``s`` squarings, into
    ``out`` (stacks (4, 4, n); ``term``, ``nxt`` scratch of that shape): the element
    operations of :func:`_expm_small_numpy`."""
    n = a.shape[2]
    for i in range(4):
        for j in range(4):
            v = 1.0 if i == j else 0.0
            for p in range(n):
                out[i, j, p] = v
                term[i, j, p] = v
    for k in range(1, 19):
        _product_4x4(term, a, nxt, float(k))
        for i in range(4):
            for j in range(4):
                for p in range(n):
                    term[i, j, p] = nxt[i, j, p]
                    out[i, j, p] = out[i, j, p] + nxt[i, j, p]
    for _ in range(s):
        _product_4x4(out, out, nxt, 1.0)
        out[...] = nxt


def _substep(mset, p_lo, p_hi, q, qd, tau, dt):
    """Exact step of length ``tau`` from state (q, qd), force linear from p_lo towards p_hi.

    ``p_hi`` is the force at ``tau`` (already interpolated by the caller). Same discrete
    system as :func:`mcloads.models.transient.recurrence_coefficients` (first-order hold,
    dimensionless augmented matrix), evaluated with :func:`_expm_small`.
    """
    if tau <= 1e-12 * dt:
        return q, qd
    h = mset.omega_solve * tau
    m = np.zeros((h.size, 4, 4))
    m[:, 0, 1] = 1.0
    m[:, 1, 0] = -(h * h)
    m[:, 1, 1] = -2.0 * mset.zeta * h
    m[:, 1, 2] = 1.0
    m[:, 2, 3] = 1.0
    e = _expm_small(m)
    # state y = (q, tau q'), inputs u0 = tau^2 p_lo, du = tau^2 (p_hi - p_lo)
    y0, y1 = q, tau * qd
    u0, du = tau * tau * p_lo, tau * tau * (p_hi - p_lo)
    qn = e[:, 0, 0] * y0 + e[:, 0, 1] * y1 + e[:, 0, 2] * u0 + e[:, 0, 3] * du
    vn = (e[:, 1, 0] * y0 + e[:, 1, 1] * y1 + e[:, 1, 2] * u0 + e[:, 1, 3] * du) / tau
    return qn, vn


def _locate(ctx, s, case, k, q, qd, t_dwell, cond_lo, xc_hi, offset=0.0):
    """Switch in step interval (k-1, k]: sub-step h in [0, dt] and the set-s state there."""
    dt, t_lo = ctx.dt, (k - 1) * ctx.dt
    mset, row = ctx.sets[s], ctx.rows[s]
    p_lo, p_hi = ctx.p[s][case, :, k - 1], ctx.p[s][case, :, k]

    def state(h):
        return _substep(mset, p_lo, p_lo + (p_hi - p_lo) * (h / dt), q, qd, h, dt) + (h,)

    if ctx.switch == "time":
        h = float(np.clip(ctx.t_release[case] - t_lo, 0.0, dt))
        return h, state(h)[:2]
    sign = 1.0 if s == 0 else -1.0  # g = sign x_c rises through 0 at the switch
    r_lo = ctx.xres[s][case, k - 1] + offset
    r_rate = (ctx.xres[s][case, k] - ctx.xres[s][case, k - 1]) / dt  # linear in the step

    def g(st):
        return (sign * (row @ st[0] + r_lo + r_rate * st[2]),
                sign * (row @ st[1] + r_rate))

    h_lo = float(np.clip(t_dwell - t_lo, 0.0, dt))
    if h_lo == 0.0 and cond_lo:
        return 0.0, (q, qd)
    st = state(h_lo)
    g_lo = g(st)[0]
    if g_lo >= 0.0 if s == 0 else g_lo > 0.0:  # condition already met at the dwell end
        return h_lo, st[:2]
    h, st = _bracketed_newton(state, g, h_lo, dt, g_lo, sign * xc_hi, ROOT_TOL * dt)
    return h, st[:2]


def _bracketed_newton(state, g, a, b, g_a, g_b, tol):
    """Root of g(state(h)) in [a, b], g(a) < 0 <= g(b): Newton with dg/dh = sign v_c exact,
    safeguarded by bisection; starts from the secant point. Returns (h, state(h))."""
    h = a - g_a * (b - a) / (g_b - g_a) if g_b > g_a else 0.5 * (a + b)
    for _ in range(100):
        st = state(h)
        gh, dgh = g(st)
        if gh == 0.0:
            return h, st
        a, b = (h, b) if gh < 0.0 else (a, h)
        h_new = h - gh / dgh if dgh != 0.0 else np.nan
        if abs(h_new - h) <= tol or b - a <= tol:  # converged (NaN compares False)
            return h, st
        h = h_new if a < h_new < b else 0.5 * (a + b)
    return h, st  # pragma: no cover - bisection reaches tol in < 60 halvings


def _switch(ctx, s, case, c, k, q, qd, t_dwell, cond_lo, xc_hi, events, located=None):
    """Locate the switch in (k-1, k], transfer to the other set, land on step k.

    ``located``: ``(h, (q, qd))`` of a release at the hold end (already located); the
    holddown force kept after it (``ctx.hold_shape``) is added to the forcing from here.
    """
    dt, o = ctx.dt, 1 - s
    if located is None:
        h, (qs, qds) = _locate(ctx, s, case, k, q, qd, t_dwell, cond_lo, xc_hi, c.offset)
    else:
        h, (qs, qds) = located
    frac = h / dt
    kept = 0.0  # holddown force taken over as an applied force at this switch [force]
    if located is not None and ctx.hold_shape is not None and c.release_force != 0.0:
        kept = c.release_force
    f_t, fd_t = _force_at(ctx, case, k, frac)
    f_new = f_t
    if kept and f_t is not None:
        f_new = f_t + ctx.contact.row(np.eye(f_t.size)[:, :, None])[:, 0] * kept
    q_new, qd_new, res = _transfer(ctx, s, qs, qds, f_t, f_new, fd_t)
    vel, off = np.nan, 0.0
    if ctx.rows[s] is not None:
        def xres(s2):
            return ctx.xres[s2][case, k - 1] * (1 - frac) + ctx.xres[s2][case, k] * frac
        xc_old = float(ctx.rows[s] @ qs + xres(s) + c.offset)
        xc_new = float(ctx.rows[o] @ q_new + xres(o) + ctx.rdof[o] * kept)
        vel = float(ctx.rows[s] @ qds + (ctx.xres[s][case, k] - ctx.xres[s][case, k - 1]) / dt)
        off = xc_old - xc_new  # 0 for full sets: the contact deflection stays continuous
        c.seen0 = bool(o == 1 and located is not None and xc_old > 0.0)
        c.guard = ctx.switch == "contact"
    p_o = ctx.p[o][case, :, k - 1] * (1 - frac) + ctx.p[o][case, :, k] * frac
    if kept:
        # the holddown force: F_r at the release instant, F_r * shape on the later steps
        held = kept * ctx.hold_shape[case, k:]
        for s2 in (0, 1):
            add_outer(ctx.p[s2][case, :, k:], ctx.rows[s2], held)  # numpy's bits
            ctx.xres[s2][case, k:] += ctx.rdof[s2] * held
        hf = np.zeros(ctx.n_steps)
        hf[k:] = held
        ctx.held[case] = hf
        p_o = p_o + ctx.rows[o] * kept
        c.release_step = k
    c.q, c.qd = _substep(ctx.sets[o], p_o, ctx.p[o][case, :, k], q_new, qd_new, dt - h, dt)
    t_s = (k - 1) * dt + h
    if o == 1:
        kind = "liftoff" if c.n_liftoff == 0 else "reliftoff"
        c.n_liftoff += 1
    else:
        kind = "recontact"
    events.append(Event(int(case), kind, float(t_s), int(k), float(res), vel, off))
    c.set_idx, c.start, c.t_switch, c.offset = o, k, t_s, off


def _force_at(ctx, case, k, frac):
    """Physical applied force ``(f, df/dt)`` at ``t = (k - 1 + frac) dt`` (linear in the
    step), kept holddown force included; ``(None, None)`` when no set carries ``flex``."""
    if all(r is None for r in ctx.resid):
        return None, None
    n_dof = ctx.sets[0].phi.shape[0]

    def col(j):
        if ctx.sparse is None:
            out = np.array(ctx.fv[case, :, j], float)
        else:
            out = np.zeros(n_dof)
            out[np.asarray(ctx.sparse.dofs, dtype=int)] = ctx.fv[case, :, j]
            if ctx.sparse.constant is not None:
                out += np.asarray(ctx.sparse.constant, float)
        hf = ctx.held.get(case)
        if hf is not None:
            out += ctx.contact.row(np.eye(n_dof)[:, :, None])[:, 0] * hf[j]
        return out

    lo, hi = col(k - 1), col(k)
    return lo + (hi - lo) * frac, (hi - lo) / ctx.dt


def _transfer(ctx, s, q, qd, f_old=None, f_new=None, fd=None):
    """State transfer onto the other set (Eq 4.8 under truncation), residual corrected.

    The physical state on set ``s`` is its mode-acceleration deflection
    ``x = phi q + R_s f_old`` (``xd = phi qd + R_s df/dt``), ``R`` the set's residual
    flexibility (0 without ``flex``). The new set's coordinates reproduce it in the mass
    metric, ``q' = phi'^T M (x - R' f_new)``, so that ``phi' q' + R' f_new`` is the new
    set's deflection: exact for full sets, and for truncated sets the quasi-static part
    that neither set carries in its modes is handed over by the flexibilities instead of
    being lost. Returns ``(q', qd', residual)``, ``residual = max|x - x'|/max|x|`` over
    displacement and velocity.
    """
    a, b = ctx.sets[s].phi, ctx.sets[1 - s].phi
    r_a, r_b = ctx.resid[s], ctx.resid[1 - s]
    x, xd = a @ q, a @ qd
    xs_b, xds_b = 0.0, 0.0
    if f_old is not None:
        if r_a is not None:
            x, xd = x + r_a @ f_old, xd + r_a @ fd
        if r_b is not None:
            xs_b, xds_b = r_b @ f_new, r_b @ fd
    q2, qd2 = b.T @ (ctx.mass @ (x - xs_b)), b.T @ (ctx.mass @ (xd - xds_b))
    res = 0.0
    for y, y2 in ((x, b @ q2 + xs_b), (xd, b @ qd2 + xds_b)):
        scale = np.abs(y).max()
        if scale > 0:
            res = max(res, float(np.abs(y - y2).max() / scale))
    return q2, qd2, res
