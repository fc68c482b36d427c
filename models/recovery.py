"""Load recovery from modal responses, streamed over time: mode displacement, mode acceleration.

Loads are recovered with load transformation matrices (LTMs) block by block along the time
axis and reduced at once to per-(case, item) extrema, so memory stays proportional to one
block, not to the case length. Full histories are kept only for a chosen subset of items.

Methods (seed 001, Titan IV maneuvering loads; methods digest M9, M10):

``DisplacementLTM``
    Mode displacement, ``l = LTM_md q + l0`` with ``LTM_md = LTMD Phi`` (Eq 2). Also used for
    acceleration outputs, ``a = Phi_rows q''``.
``AccelerationLTM``
    Mode acceleration, ``l = (LTMF f + l0) + LTMQ (q'' + 2 zeta omega q')`` (Eqs 5-9 with the
    modal damping term kept). The first bracket is the pseudostatic part (Eq 8), the second
    the dynamic part (Eq 9); the total is formed as exactly their sum.

A constant force (gravity, a preload) enters either as the precomputed load offset
``l0 = LTMF f_const`` (n_out,), or as one more forced DOF whose history is constant.

Bitwise reproducibility
-----------------------
Every matrix product is one BLAS call of a fixed shape per case, ``(rows, n) @ (n,
BLOCK_STEPS)``: rows a slab of the LTM fixed by its shape, blocks counted from the start of
each segment, the last block of a segment zero padded to a multiple of ``TAIL_STEPS``. OpenBLAS picks other kernels for
other shapes (gemv for a single column, small-matrix and edge kernels), which changes the
last bit of a load with the width of the product; with one fixed shape a load's bits do not
depend on the caller's chunking or on how many cases are batched. They may still depend on
the BLAS library, its version and its thread count.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from .errors import InputError

BLOCK_STEPS = 1024
"""Time steps per BLAS product [steps]: fixed, see the module notes."""

TAIL_STEPS = 16
"""A segment's last, partial block is a product of its length rounded up to a multiple of
this [steps] (zero padded), not of BLOCK_STEPS: the width is still a function of the
segment length only. On OpenBLAS 0.3.31 (Haswell kernels) a product of any width that is
a multiple of 4 gives the bits of the same columns of the full-width product (measured on
every shape the campaign uses and more), so this removed padding changed no result."""


def _block_width(m: int) -> int:
    """Columns of the product of a block holding ``m`` steps."""
    return BLOCK_STEPS if m >= BLOCK_STEPS else min(BLOCK_STEPS, -(-m // TAIL_STEPS) * TAIL_STEPS)

SLAB_ROWS = 256
"""Output rows per BLAS product for LTMs of fewer than SLAB_MAX_MODES columns. A block's
products then run slab by slab and each slab is reduced while it is in cache (256 x 1024
float64 = 2 MB: the L3, or two of the development VM's 1 MB per-core L2; 64- and 128-row
slabs, which fit one L2, measured the same there, benchmarks/README.md). A row's slab and
its place in it depend only on the row index and the LTM's shape, so bitwise invariance
holds."""

SLAB_MAX_MODES = 256
"""From this many LTM columns on a block is one product: the product dominates, and reading
the packed responses once per slab would cost more than the cache saves."""

DEFAULT_CHUNK_STEPS = 1024
"""Time steps the ``recover_*`` drivers hand to :meth:`LoadRecovery.update` at once."""


# ---------------------------------------------------------------------------------------
# Validation helpers: every error names the argument.


def _float_array(x, name: str) -> np.ndarray:
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, "an array of numbers", type(x).__name__, detail=str(exc)) from None


def _checked(x, name: str, dims: tuple[tuple[str, int | None], ...]) -> np.ndarray:
    """``x`` as a finite float array of the given shape; ``dims`` = ((label, size or None), ...)."""
    a = _float_array(x, name)
    if a.ndim != len(dims) or any(n is not None and n != s for (_, n), s in zip(dims, a.shape)):
        want = ", ".join(lab if n is None else f"{lab}={n}" for lab, n in dims)
        raise InputError(name, f"shape ({want})", a.shape)
    if not np.isfinite(a).all():
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise InputError(name, "finite values", detail=f"{bad} NaN or inf entries")
    return a


def _positive_int(x, name: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 1:
        raise InputError(name, "an integer >= 1", x)
    return int(x)


def _times(t, name: str) -> np.ndarray:
    """A finite, non-decreasing time vector [s] (a repeated time joins two segments)."""
    t = _checked(t, name, (("n_steps", None),))
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise InputError(name, "non-decreasing times [s]", detail=f"first decrease at index "
                         f"{int(np.argmax(np.diff(t) < 0)) + 1}")
    return t


def _items(items, n_out: int) -> np.ndarray | None:
    if items is None:
        return None
    a = np.asarray(items)
    if a.ndim != 1 or (a.size and a.dtype.kind not in "iu"):
        raise InputError("history_items", "a 1-D list of integer item indices", items)
    if a.size and (a.min() < 0 or a.max() >= n_out):
        raise InputError("history_items", f"indices in [0, n_out={n_out})", a.tolist())
    return a.astype(np.intp)


# ---------------------------------------------------------------------------------------
# Extrema


@dataclass(frozen=True)
class Extrema:
    """Per-(case, item) extremes of a recovered quantity over all time steps.

    Attributes
    ----------
    max, min : ndarray, shape (n_cases, n_out) [load unit]
    t_max, t_min : ndarray, shape (n_cases, n_out) [s]
        Time of the first occurrence of ``max`` and ``min`` (in processing order).
    """

    max: np.ndarray
    min: np.ndarray
    t_max: np.ndarray
    t_min: np.ndarray


class ExtremaAccumulator:
    """Running max, min and their first times per (case, item), fed chunk by chunk.

    The result is bitwise that of one reduction over the concatenated history, whatever the
    chunking: within a chunk ``argmax`` returns the first occurrence, across chunks only a
    strictly larger value replaces the running one.

    Parameters
    ----------
    n_cases, n_out : int
    """

    def __init__(self, n_cases: int, n_out: int):
        self.n_cases = _positive_int(n_cases, "n_cases")
        self.n_out = _positive_int(n_out, "n_out")
        shape = (self.n_cases, self.n_out)
        self._max, self._min = np.full(shape, -np.inf), np.full(shape, np.inf)
        self._t_max, self._t_min = np.full(shape, np.nan), np.full(shape, np.nan)
        self._t_last = -np.inf
        self.n_steps = 0

    def update(self, loads_chunk, t_chunk) -> None:
        """Fold in ``loads_chunk`` (n_cases, n_out, n_chunk) [load unit] at ``t_chunk`` [s]."""
        t = self._check_times(t_chunk, "t_chunk")
        x = _float_array(loads_chunk, "loads_chunk")
        if x.shape != (self.n_cases, self.n_out, t.size):
            want = f"(n_cases={self.n_cases}, n_out={self.n_out}, n_chunk={t.size})"
            raise InputError("loads_chunk", f"shape {want}", x.shape)
        self._reduce(slice(None), x, t, "loads_chunk")  # raises before changing anything
        self._commit(t)

    def result(self) -> Extrema:
        """The extrema so far (copies)."""
        if self.n_steps == 0:
            raise InputError("ExtremaAccumulator.result", "at least one time step accumulated")
        return Extrema(self._max.copy(), self._min.copy(), self._t_max.copy(), self._t_min.copy())

    def _check_times(self, t_chunk, name: str) -> np.ndarray:
        """``t_chunk`` validated as continuing the times seen so far."""
        t = _times(t_chunk, name)
        if t.size and t[0] < self._t_last:
            last = float(self._t_last)
            raise InputError(name, f"times >= the previous chunk's last time {last!r} [s]",
                             float(t[0]))
        return t

    def _commit(self, t: np.ndarray) -> None:
        if t.size:
            self._t_last = t[-1]
            self.n_steps += t.size

    def _advance(self, t_chunk, name: str) -> np.ndarray:
        """Check and commit ``t_chunk`` ahead of per-case :meth:`_reduce` calls."""
        t = self._check_times(t_chunk, name)
        self._commit(t)
        return t

    def _reduce(self, cases, x: np.ndarray, t: np.ndarray, name: str) -> None:
        """Fold ``x`` (n_sel, n_out, n) into the rows ``cases``; times already advanced."""
        if t.size:
            i_max, i_min = np.argmax(x, axis=-1), np.argmin(x, axis=-1)
            v_max = np.take_along_axis(x, i_max[..., None], axis=-1)[..., 0]
            v_min = np.take_along_axis(x, i_min[..., None], axis=-1)[..., 0]
            self._fold(cases, v_max, i_max, v_min, i_min, t, name)

    def _fold(self, cases, v_max, i_max, v_min, i_min, t, name: str) -> None:
        """Fold the chunk's first-occurrence extrema and their indices into rows ``cases``."""
        # argmax stops at a NaN, so a non-finite load always shows in the reduced values
        if not (np.isfinite(v_max).all() and np.isfinite(v_min).all()):
            raise InputError(name, "finite loads", detail="NaN or inf found")
        up = v_max > self._max[cases]
        np.copyto(self._max[cases], v_max, where=up)
        np.copyto(self._t_max[cases], t[i_max], where=up)
        down = v_min < self._min[cases]
        np.copyto(self._min[cases], v_min, where=down)
        np.copyto(self._t_min[cases], t[i_min], where=down)


# ---------------------------------------------------------------------------------------
# LTM sets of one segment


def _offset(l0, n_out: int) -> np.ndarray | None:
    return None if l0 is None else _checked(l0, "l0", (("n_out", n_out),))


@dataclass(frozen=True)
class DisplacementLTM:
    """Mode-displacement recovery of one mode set, ``l = LTM_md q + l0`` (seed 001 Eq 2).

    Parameters
    ----------
    ltm_md : ndarray, shape (n_out, n_modes)
        ``LTMD Phi`` [load unit per modal displacement]; for acceleration outputs the mode
        shape rows ``Phi_rows`` [-], driven by ``q''``.
    l0 : ndarray, shape (n_out,), optional
        Constant load offset [load unit].
    """

    ltm_md: np.ndarray
    l0: np.ndarray | None = None

    def __post_init__(self):
        ltm = _checked(self.ltm_md, "ltm_md", (("n_out", None), ("n_modes", None)))
        object.__setattr__(self, "ltm_md", np.ascontiguousarray(ltm))
        object.__setattr__(self, "l0", _offset(self.l0, ltm.shape[0]))

    @property
    def n_out(self) -> int:
        return self.ltm_md.shape[0]

    @property
    def n_modes(self) -> int:
        return self.ltm_md.shape[1]


@dataclass(frozen=True)
class AccelerationLTM:
    """Mode-acceleration recovery of one mode set (seed 001 Eqs 5-9, damping term kept).

    ``l_ps = LTMF f + l0`` (Eq 8), ``l_dyn = LTMQ (q'' + 2 zeta omega q')`` (Eq 9 with
    damping), ``l = l_ps + l_dyn``.

    Parameters
    ----------
    ltm_f : ndarray, shape (n_out, n_forced)
        ``LTMD K^-1`` restricted to the forced DOFs (Eq 6) [load unit per force unit].
    ltm_q : ndarray, shape (n_out, n_modes)
        ``-LTMD phi omega^-2`` (Eq 7), zero columns for rigid modes [load unit per modal
        acceleration].
    zeta : ndarray, shape (n_modes,)
        Modal damping ratios [-].
    omega : ndarray, shape (n_modes,)
        Modal circular frequencies [rad/s], >= 0.
    l0 : ndarray, shape (n_out,), optional
        Constant pseudostatic load, e.g. ``LTMF f_gravity`` [load unit].
    """

    ltm_f: np.ndarray
    ltm_q: np.ndarray
    zeta: np.ndarray
    omega: np.ndarray
    l0: np.ndarray | None = None
    two_zeta_omega: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        ltm_f = _checked(self.ltm_f, "ltm_f", (("n_out", None), ("n_forced", None)))
        n_out = ltm_f.shape[0]
        ltm_q = _checked(self.ltm_q, "ltm_q", (("n_out", n_out), ("n_modes", None)))
        n_modes = ltm_q.shape[1]
        zeta = _checked(self.zeta, "zeta", (("n_modes", n_modes),))
        omega = _checked(self.omega, "omega", (("n_modes", n_modes),))
        if np.any(omega < 0):
            raise InputError("omega", "circular frequencies >= 0 [rad/s]", omega.min())
        set_ = object.__setattr__
        set_(self, "ltm_f", np.ascontiguousarray(ltm_f))
        set_(self, "ltm_q", np.ascontiguousarray(ltm_q))
        set_(self, "zeta", zeta)
        set_(self, "omega", omega)
        set_(self, "l0", _offset(self.l0, n_out))
        set_(self, "two_zeta_omega", (2.0 * zeta * omega)[:, None])

    @property
    def n_out(self) -> int:
        return self.ltm_q.shape[0]

    @property
    def n_modes(self) -> int:
        return self.ltm_q.shape[1]

    @property
    def n_forced(self) -> int:
        return self.ltm_f.shape[1]


# ---------------------------------------------------------------------------------------
# Block kernels: one case, one block of exactly BLOCK_STEPS columns (zero padded).


def _displacement_rows(ltms: DisplacementLTM, blk: dict, out: dict, rows: slice) -> dict:
    """``{"total": LTM_md q + l0}`` of the slab ``rows`` of one padded block (Eq 2), into
    ``out`` (one buffer of the slab's shape per quantity)."""
    total = np.matmul(ltms.ltm_md[rows], blk["q"], out=out["total"])
    if ltms.l0 is not None:
        total += ltms.l0[rows, None]
    return {"total": total}


def _acceleration_prepare(ltms: AccelerationLTM, blk: dict) -> None:
    """``q'' + 2 zeta omega q'`` in place of the padded ``qdd`` block (our own buffer)."""
    blk["qdd"] += np.multiply(blk["qd"], ltms.two_zeta_omega, out=blk["qd"])


def _acceleration_rows(ltms: AccelerationLTM, blk: dict, out: dict, rows: slice) -> dict:
    """Pseudostatic, dynamic and total loads of one row slab (Eqs 5-9), after the prepare."""
    ps = np.matmul(ltms.ltm_f[rows], blk["f"], out=out["pseudostatic"])
    if ltms.l0 is not None:
        ps += ltms.l0[rows, None]
    dyn = np.matmul(ltms.ltm_q[rows], blk["qdd"], out=out["dynamic"])
    total = np.add(ps, dyn, out=out["total"])
    return {"total": total, "pseudostatic": ps, "dynamic": dyn}


_KERNELS = {  # LTM type -> (prepare a padded block, loads of a row slab, quantities)
    DisplacementLTM: (None, _displacement_rows, ("total",)),
    AccelerationLTM: (_acceleration_prepare, _acceleration_rows,
                      ("total", "pseudostatic", "dynamic")),
}


# ---------------------------------------------------------------------------------------
# Streaming recovery over segments


@dataclass(frozen=True)
class Recovered:
    """Result of a streamed recovery.

    Attributes
    ----------
    total : Extrema
        Extrema of the recovered loads.
    pseudostatic, dynamic : Extrema or None
        Extrema of the two mode-acceleration parts (``parts=True``), else None.
    history_items : ndarray of int, shape (n_sub,), or None
        Items whose full histories were kept.
    histories, histories_pseudostatic, histories_dynamic : ndarray or None
        Shape (n_cases, n_sub, n_steps) [load unit]; the parts only with ``parts=True``.
    """

    total: Extrema
    pseudostatic: Extrema | None = None
    dynamic: Extrema | None = None
    history_items: np.ndarray | None = None
    histories: np.ndarray | None = None
    histories_pseudostatic: np.ndarray | None = None
    histories_dynamic: np.ndarray | None = None


class LoadRecovery:
    """Running recovery of one batch of cases over time chunks and mode-set segments.

    Call :meth:`update` with each time chunk in time order, each with the LTM set of its
    segment (e.g. pad modes before release, free modes after); then :meth:`result`.

    Chunks are gathered into blocks of ``BLOCK_STEPS`` steps counted from the start of each
    segment (a segment runs while the same LTM object is passed), so the products, and every
    bit of the result, do not depend on how the caller chunks time, and short chunks cost
    no padding. A block is recovered when full, when the LTM set changes and in
    :meth:`result`.

    Parameters
    ----------
    n_cases, n_out : int
    parts : bool
        Also keep the extrema (and histories) of the pseudostatic and dynamic parts; every
        segment must then use an :class:`AccelerationLTM`.
    history_items : sequence of int, optional
        Items (rows of the LTMs) whose full histories are kept.
    """

    def __init__(self, n_cases: int, n_out: int, *, parts: bool = False, history_items=None):
        self.n_cases = _positive_int(n_cases, "n_cases")
        self.n_out = _positive_int(n_out, "n_out")
        self.parts = bool(parts)
        self._names = ("total", "pseudostatic", "dynamic") if self.parts else ("total",)
        self._acc = {k: ExtremaAccumulator(self.n_cases, self.n_out) for k in self._names}
        self._items = _items(history_items, self.n_out)
        self._hist = {k: [] for k in self._names}
        self._buffers: dict = {}
        self._t_last = -np.inf
        self._ltms = None  # LTM set of the pending block
        self._fill = 0  # steps in the pending block

    def update(self, ltms, t_chunk, *, q=None, qd=None, qdd=None, f=None) -> None:
        """Add one time chunk of modal responses.

        Parameters
        ----------
        ltms : DisplacementLTM or AccelerationLTM
            The LTM set of this chunk's segment; its ``n_out`` must match.
        t_chunk : ndarray, shape (n_chunk,) [s]
            Non-decreasing, continuing the previous chunk.
        q, qd, qdd : ndarray, shape (n_cases, n_modes, n_chunk)
            Modal displacement (DisplacementLTM) or velocity and acceleration
            (AccelerationLTM) [modal units].
        f : ndarray, shape (n_cases, n_forced, n_chunk)
            Forces at the forced DOFs (AccelerationLTM) [force unit].
        """
        t = _times(t_chunk, "t_chunk")
        if t.size and t[0] < self._t_last:
            raise InputError("t_chunk", f"times >= the previous chunk's last time "
                             f"{float(self._t_last)!r} [s]", float(t[0]))
        self._accumulate(ltms, t, self._responses(ltms, t.size, q=q, qd=qd, qdd=qdd, f=f))

    def result(self) -> Recovered:
        """Extrema of every kept quantity and the kept histories (ends the pending block)."""
        self._flush()
        ext = {k: self._acc[k].result() for k in self._names}
        hist = {k: self._history(k) for k in self._names}
        return Recovered(
            total=ext["total"], pseudostatic=ext.get("pseudostatic"), dynamic=ext.get("dynamic"),
            history_items=None if self._items is None else self._items.copy(),
            histories=hist["total"], histories_pseudostatic=hist.get("pseudostatic"),
            histories_dynamic=hist.get("dynamic"),
        )

    # -- internals ----------------------------------------------------------------------

    def _responses(self, ltms, n_chunk: int, steps: str = "n_chunk", **given) -> dict:
        """Validated response arrays the segment's method needs, by name."""
        if type(ltms) not in _KERNELS:
            raise InputError("ltms", "a DisplacementLTM or an AccelerationLTM", type(ltms).__name__)
        if self.parts and not isinstance(ltms, AccelerationLTM):
            raise InputError("ltms", "an AccelerationLTM (parts=True)", type(ltms).__name__)
        if ltms.n_out != self.n_out:
            raise InputError("ltms", f"n_out={self.n_out} rows", ltms.n_out)
        out = {}
        for name, (label, rows) in _input_rows(ltms).items():
            if given.get(name) is None:
                raise InputError(name, f"an array for {type(ltms).__name__}", None)
            dims = (("n_cases", self.n_cases), (label, rows), (steps, n_chunk))
            out[name] = _checked(given[name], name, dims)
        return out

    def _accumulate(self, ltms, t: np.ndarray, resp: dict) -> None:
        """Copy validated responses into the pending block, recovering each full block."""
        if ltms is not self._ltms:
            self._flush()
            self._ltms = ltms
        pos = 0
        while pos < t.size:
            take = min(BLOCK_STEPS - self._fill, t.size - pos)
            dst = slice(self._fill, self._fill + take)
            self._buffer("t", (BLOCK_STEPS,))[dst] = t[pos : pos + take]
            for k, x in resp.items():
                self._block_input(k, x.shape[1])[:, :, dst] = x[:, :, pos : pos + take]
            self._fill += take
            pos += take
            if self._fill == BLOCK_STEPS:
                self._flush()
        if t.size:
            self._t_last = t[-1]

    def _flush(self) -> None:
        """Recover the pending block (zero padded to BLOCK_STEPS) and reduce it."""
        m, ltms = self._fill, self._ltms
        if m == 0:
            return
        prepare, rows_kernel, quantities = _KERNELS[type(ltms)]
        t_blk = self._buffer("t", (BLOCK_STEPS,))[:m]
        for acc in self._acc.values():
            acc._advance(t_blk, "t_chunk")
        slab = _slab_rows(ltms)
        out = {k: self._buffer(("out", k, slab), (slab, BLOCK_STEPS)) for k in quantities}
        red = {k: (self._buffer(("arg", k), (2, self.n_out), np.intp),
                   self._buffer(("val", k), (2, self.n_out))) for k in self._names}
        inputs = {k: self._block_input(k, n) for k, (_, n) in _input_rows(ltms).items()}
        hist = self._new_history_block(m)
        w = _block_width(m)
        for i in range(self.n_cases):
            blk = {k: x[i][:, :w] for k, x in inputs.items()}
            for x in blk.values():
                x[:, m:] = 0.0
            if prepare is not None:
                prepare(ltms, blk)
            for r0 in range(0, self.n_out, slab):
                rows = slice(r0, min(r0 + slab, self.n_out))
                n_rows = rows.stop - r0
                slab_out = {k: b[:n_rows, :w] for k, b in out.items()}
                loads = rows_kernel(ltms, blk, slab_out, rows)
                for k in self._names:  # reduce the slab while it is in cache
                    _slab_extrema(loads[k][:, :m], *red[k], rows)
                    if hist is not None:
                        sel = (self._items >= r0) & (self._items < rows.stop)
                        hist[k][i][sel] = loads[k][self._items[sel] - r0, :m]
            for k in self._names:
                (i_max, i_min), (v_max, v_min) = red[k]
                one = slice(i, i + 1)
                self._acc[k]._fold(one, v_max[None], i_max[None], v_min[None], i_min[None],
                                   t_blk, "loads")
        self._fill = 0

    def _block_input(self, key: str, rows: int) -> np.ndarray:
        return self._buffer(("in", key, rows), (self.n_cases, rows, BLOCK_STEPS))

    def _buffer(self, key, shape, dtype=float) -> np.ndarray:
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = np.empty(shape, dtype)
        return buf

    def _new_history_block(self, m: int) -> dict | None:
        if self._items is None:
            return None
        blocks = {k: np.empty((self.n_cases, self._items.size, m)) for k in self._names}
        for k, b in blocks.items():
            self._hist[k].append(b)
        return blocks

    def _history(self, key: str) -> np.ndarray | None:
        if self._items is None:
            return None
        parts = self._hist[key]
        if not parts:
            return np.empty((self.n_cases, self._items.size, 0))
        return np.concatenate(parts, axis=2)


class _Running:
    """One case's :class:`ExtremaAccumulator` and the scratch of a block's reduction."""

    def __init__(self, n_out: int):
        self.acc = ExtremaAccumulator(1, n_out)
        self.arg = np.empty((2, n_out), np.intp)
        self.state = (self.acc._max[0], self.acc._t_max[0], self.acc._min[0],
                      self.acc._t_min[0])  # views the kernel folds into

    def reduce(self, x: np.ndarray, rows: slice, tb: np.ndarray) -> None:
        """Fold the rows ``rows`` of ``x`` (times ``tb``): numpy's first-occurrence argmax
        and argmin, then :func:`_fold_rows` (as :meth:`ExtremaAccumulator._fold`)."""
        i_max, i_min = self.arg[0, rows], self.arg[1, rows]
        np.argmax(x, axis=-1, out=i_max)
        np.argmin(x, axis=-1, out=i_min)
        if not _fold_rows(x, i_max, i_min, tb, rows.start, *self.state):
            raise InputError("loads", "finite loads", detail="NaN or inf found")

    def commit(self, tb: np.ndarray) -> None:
        self.acc._commit(tb)

    def extrema(self) -> Extrema:
        return self.acc.result()


@numba.njit(cache=True, nogil=True)
def _fold_rows(x, i_max, i_min, t, r0, v_max, t_max, v_min, t_min):  # pragma: no cover
    """Fold row r's values at ``i_max[r]``/``i_min[r]`` (times ``t``) into the running
    extrema of row ``r0 + r``: only a strictly larger (smaller) value replaces the running
    one, as :meth:`ExtremaAccumulator._fold`. False, with nothing changed, when a value
    is not finite (argmax stops at a NaN, so a NaN always shows here). Compiled: the
    numpy form was a dozen small array calls per block (about 1 ms a default case)."""
    for r in range(x.shape[0]):
        if not (np.isfinite(x[r, i_max[r]]) and np.isfinite(x[r, i_min[r]])):
            return False
    for r in range(x.shape[0]):
        a, b, j = x[r, i_max[r]], x[r, i_min[r]], r0 + r
        if a > v_max[j]:
            v_max[j] = a
            t_max[j] = t[i_max[r]]
        if b < v_min[j]:
            v_min[j] = b
            t_min[j] = t[i_min[r]]
    return True


class CaseExtrema:
    """Lean streamed recovery of one case, segment by segment (the campaign's hot loop).

    The form of :class:`LoadRecovery` for one case: the caller writes each block's
    responses straight into the padded block buffer (``fill``); there is no per-chunk
    validation, no intermediate copy and no accumulator object per call. (A compiled
    one-pass argmax/argmin measured 2.2 ns per value, branch-free 1.6, against 0.9 for
    numpy's vectorised argmax and argmin: the reduction stays numpy's; the fold of each
    slab's extrema into the running ones is compiled, :func:`_fold_rows`.) The products are
    the same BLAS calls of the same shapes on the same operands (blocks of ``BLOCK_STEPS``
    counted from each segment's start, zero padded; ``_slab_rows`` rows per product) and
    the reduction is the same first-occurrence fold, so extrema and histories are bitwise
    those of :class:`LoadRecovery` fed the same segments (tested).

    Parameters
    ----------
    n_out : int
    history_items : sequence of int, optional
        Rows whose full histories are kept (:meth:`histories`).
    parts : bool
        Segments are :class:`AccelerationLTM` (:meth:`parts_segment`): the pseudostatic
        and dynamic parts are reduced, not their sum.
    buffers : dict, optional
        Block buffers shared with other (sequential) instances, e.g. every case of a batch.
    """

    def __init__(self, n_out: int, history_items=None, *, parts: bool = False, buffers=None):
        self.n_out = _positive_int(n_out, "n_out")
        self._names = ("pseudostatic", "dynamic") if parts else ("total",)
        self._run = {k: _Running(self.n_out) for k in self._names}
        self._items = _items(history_items, self.n_out)
        self._hist = {k: [] for k in self._names}
        self._bufs: dict = {} if buffers is None else buffers
        self.n_steps = 0

    def _buf(self, key, rows) -> np.ndarray:
        b = self._bufs.get((key, rows))
        if b is None:
            b = self._bufs[(key, rows)] = np.empty((rows, BLOCK_STEPS))
        return b

    def segment(self, ltms: DisplacementLTM, t: np.ndarray, fill, parts=None) -> None:
        """Recover one segment at times ``t`` [s] with ``l = LTM_md z + l0``.

        ``fill(dst, k0, k1)`` writes ``z`` of the segment's steps ``k0:k1`` into ``dst``
        (shape (ltms.n_modes, k1 - k0), a view of the block buffer). ``parts``: ``(ltms,
        recovery)``, an :class:`AccelerationLTM` and a ``CaseExtrema(parts=True)`` fed
        from the same block when ``z`` starts with ``[f ; q'' + 2 zeta omega q']`` (the
        one-product mode acceleration): its parts' products read those rows of the block
        (the operands :meth:`parts_segment` would build, without building them again).
        """
        if parts is not None and parts[0].n_forced + parts[0].n_modes > ltms.n_modes:
            raise InputError("parts", f"at most {ltms.n_modes} response rows (n_forced + "
                             "n_modes of the parts' AccelerationLTM)",
                             parts[0].n_forced + parts[0].n_modes)
        blk = self._buf("in", ltms.n_modes)
        slab = _slab_rows(ltms)
        out = self._buf("out", slab)
        ltm, l0, run = ltms.ltm_md, ltms.l0, self._run["total"]
        for k0 in range(0, t.size, BLOCK_STEPS):
            k1 = min(t.size, k0 + BLOCK_STEPS)
            m = k1 - k0
            w = _block_width(m)
            fill(blk[:, :m], k0, k1)
            blk[:, m:w] = 0.0
            hist = self._history_block("total", m)
            tb = t[k0:k1]
            for r0 in range(0, self.n_out, slab):
                rows = slice(r0, min(r0 + slab, self.n_out))
                o = np.matmul(ltm[rows], blk[:, :w], out=out[:rows.stop - r0, :w])
                if l0 is not None:
                    add_row_offsets(o, l0[rows])
                self._reduce(o, m, run, hist, rows, tb)
            run.commit(tb)
            if parts is not None:
                p_ltms, p_rec = parts
                n_f, n_m = p_ltms.n_forced, p_ltms.n_modes
                p_rec._parts_block(p_ltms, blk[:n_f, :w], blk[n_f:n_f + n_m, :w], m, t[k0:k1])
        self.n_steps += t.size
        if parts is not None:
            parts[1].n_steps += t.size

    def parts_segment(self, ltms: AccelerationLTM, t: np.ndarray, f, qd, qdd) -> None:
        """Pseudostatic ``LTMF f + l0`` and dynamic ``LTMQ (q'' + 2 zeta omega q')`` parts
        of one segment; ``f`` (n_forced, n), ``qd``, ``qdd`` (n_modes, n) [s: t.size]."""
        fb, vb, ab = (self._buf(k, n) for k, n in (("f", ltms.n_forced), ("qd", ltms.n_modes),
                                                    ("qdd", ltms.n_modes)))
        for k0 in range(0, t.size, BLOCK_STEPS):
            k1 = min(t.size, k0 + BLOCK_STEPS)
            m = k1 - k0
            w = _block_width(m)
            for b, x in ((fb, f), (vb, qd), (ab, qdd)):
                b[:, :m] = x[:, k0:k1]
                b[:, m:w] = 0.0
            _acceleration_prepare(ltms, {"qd": vb[:, :w], "qdd": ab[:, :w]})
            self._parts_block(ltms, fb[:, :w], ab[:, :w], m, t[k0:k1])
        self.n_steps += t.size

    def _parts_block(self, ltms: AccelerationLTM, fb, ab, m, tb) -> None:
        """The two parts of one padded block: ``fb`` forces, ``ab`` ``q'' + 2 zeta omega
        q'``, both of the block's product width."""
        w = fb.shape[1]
        slab = _slab_rows(ltms)
        ps_out, dyn_out = self._buf("ps", slab), self._buf("dyn", slab)
        run_ps, run_dyn = self._run["pseudostatic"], self._run["dynamic"]
        h_ps, h_dyn = self._history_block("pseudostatic", m), self._history_block("dynamic", m)
        for r0 in range(0, self.n_out, slab):
            rows = slice(r0, min(r0 + slab, self.n_out))
            n_rows = rows.stop - r0
            ps = np.matmul(ltms.ltm_f[rows], fb, out=ps_out[:n_rows, :w])
            if ltms.l0 is not None:
                add_row_offsets(ps, ltms.l0[rows])
            dyn = np.matmul(ltms.ltm_q[rows], ab, out=dyn_out[:n_rows, :w])
            self._reduce(ps, m, run_ps, h_ps, rows, tb)
            self._reduce(dyn, m, run_dyn, h_dyn, rows, tb)
        run_ps.commit(tb)
        run_dyn.commit(tb)

    def _history_block(self, key, m):
        if self._items is None:
            return None
        h = np.empty((self._items.size, m))
        self._hist[key].append(h)
        return h

    def _reduce(self, o, m, run, hist, rows, tb) -> None:
        run.reduce(o[:, :m], rows, tb)
        if hist is not None:
            sel = (self._items >= rows.start) & (self._items < rows.stop)
            hist[sel] = o[self._items[sel] - rows.start, :m]

    def result(self, key: str = "total") -> Extrema:
        """Extrema of ``key`` ("total", or "pseudostatic"/"dynamic" with ``parts``),
        arrays of shape (1, n_out)."""
        if self.n_steps == 0:
            raise InputError("CaseExtrema.result", "at least one time step recovered")
        return self._run[key].extrema()

    def histories(self, key: str = "total") -> np.ndarray | None:
        """Kept histories of ``key``, (n_sub, n_steps) [load unit], or None."""
        if self._items is None:
            return None
        parts = self._hist[key]
        return np.concatenate(parts, axis=1) if parts else np.empty((self._items.size, 0))


def add_row_offsets(x: np.ndarray, l0: np.ndarray) -> None:
    """``x[r, :] += l0[r]`` in place, one compiled pass: the element additions of numpy's
    ``x += l0[:, None]`` (one IEEE addition per value: the same bits), without its
    buffered broadcast over a strided view (3x slower on the hot loop's slabs)."""
    if x.ndim != 2 or l0.shape != (x.shape[0],):
        raise InputError("l0", f"one offset per row of x ({x.shape[0]},)", l0.shape)
    _add_row_offsets(x, l0)


@numba.njit(cache=True, nogil=True)
def _add_row_offsets(x, l0):  # pragma: no cover - compiled
    for r in range(x.shape[0]):
        c = l0[r]
        row = x[r]
        for k in range(row.shape[0]):
            row[k] = row[k] + c


def add_outer(x: np.ndarray, r: np.ndarray, h: np.ndarray) -> None:
    """``x += r[:, None] * h[None, :]`` in place, one compiled pass: numpy's rounded
    product, then its rounded sum (no FMA: the same bits), without the temporary and the
    buffered broadcast."""
    if x.ndim != 2 or r.shape != (x.shape[0],) or h.shape != (x.shape[1],):
        raise InputError("add_outer", f"r of shape ({x.shape[0]},) and h of shape "
                         f"({x.shape[1]},)", (r.shape, h.shape))
    _add_outer(x, r, h)


@numba.njit(cache=True, nogil=True)
def _add_outer(x, r, h):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        c = r[i]
        row = x[i]
        for k in range(row.shape[0]):
            row[k] = row[k] + c * h[k]


def fill_mode_acceleration(dst, f, v, a, two_zeta_omega, d=None, rigid_cols=None) -> None:
    """``dst = [f ; a + 2 zeta omega v ; d[rigid_cols]]``, the one-product mode-acceleration
    block (``f`` (n_f, m) forces, ``v``, ``a`` (n_modes, m) modal velocity and acceleration,
    ``two_zeta_omega`` (n_modes,) or (n_modes, 1), ``d`` the modal displacements whose
    ``rigid_cols`` rows close the block). One compiled pass with numpy's element operations
    (``fl(fl(2 zeta omega v) + a)``, no fused multiply-add): the bits of forming it with
    numpy, about 20 % faster than its five array calls per block (114 -> 90-94 us a
    default-campaign block)."""
    rigid = _NO_ROWS if rigid_cols is None else np.asarray(rigid_cols, dtype=np.intp)
    _fill_acceleration(dst, f, v, a, np.ravel(two_zeta_omega), v if d is None else d, rigid)


_NO_ROWS = np.empty(0, np.intp)


@numba.njit(cache=True, nogil=True)
def _fill_acceleration(dst, f, v, a, tzo, d, rigid):  # pragma: no cover - compiled
    n_f, n_m, m = f.shape[0], v.shape[0], f.shape[1]
    for i in range(n_f):
        for k in range(m):
            dst[i, k] = f[i, k]
    for i in range(n_m):
        c = tzo[i]
        for k in range(m):
            dst[n_f + i, k] = c * v[i, k] + a[i, k]
    for j in range(rigid.size):
        for k in range(m):
            dst[n_f + n_m + j, k] = d[rigid[j], k]


def _slab_extrema(x: np.ndarray, arg: np.ndarray, val: np.ndarray, rows: slice) -> None:
    """First-occurrence argmax/argmin of each row of ``x`` and their values into
    ``arg[:, rows]`` and ``val[:, rows]``."""
    np.argmax(x, axis=-1, out=arg[0, rows])
    np.argmin(x, axis=-1, out=arg[1, rows])
    r = np.arange(x.shape[0])
    val[0, rows] = x[r, arg[0, rows]]
    val[1, rows] = x[r, arg[1, rows]]


def _input_rows(ltms) -> dict:
    """The response arrays a method reads: name -> (label, rows)."""
    if isinstance(ltms, DisplacementLTM):
        return {"q": ("n_modes", ltms.n_modes)}
    modes = ("n_modes", ltms.n_modes)
    return {"f": ("n_forced", ltms.n_forced), "qd": modes, "qdd": modes}


def _slab_rows(ltms) -> int:
    """Rows per product, a function of the LTM shape only (see SLAB_ROWS, SLAB_MAX_MODES)."""
    n = ltms.n_modes if isinstance(ltms, DisplacementLTM) else max(ltms.n_modes, ltms.n_forced)
    return SLAB_ROWS if n < SLAB_MAX_MODES else ltms.n_out


# ---------------------------------------------------------------------------------------
# Drivers over whole arrays


def _drive(ltms, t, chunk_steps, responses: dict, *, parts=False, history_items=None) -> Recovered:
    t = _times(t, "t")
    chunk = _positive_int(chunk_steps, "chunk_steps")
    first = next(iter(responses.values()))
    n_cases = np.shape(first)[0] if np.ndim(first) == 3 else 1  # else the shape check names it
    rec = LoadRecovery(n_cases, ltms.n_out, parts=parts, history_items=history_items)
    resp = rec._responses(ltms, t.size, "n_steps", **responses)
    for s in range(0, t.size, chunk):
        window = slice(s, s + chunk)
        rec._accumulate(ltms, t[window], {k: x[:, :, window] for k, x in resp.items()})
    return rec.result()


def recover_mode_displacement(ltm_md, q, t, *, l0=None, chunk_steps=DEFAULT_CHUNK_STEPS,
                              history_items=None) -> Recovered:
    """Streamed mode-displacement recovery, ``l = LTM_md q + l0`` (seed 001 Eq 2).

    Parameters
    ----------
    ltm_md : ndarray, shape (n_out, n_modes)
        ``LTMD Phi`` [load unit per modal displacement].
    q : ndarray, shape (n_cases, n_modes, n_steps)
        Modal displacements [-].
    t : ndarray, shape (n_steps,)
        Times [s], non-decreasing.
    l0 : ndarray, shape (n_out,), optional
        Constant load offset [load unit].
    chunk_steps : int
        Time steps per streamed chunk; results do not depend on it.
    history_items : sequence of int, optional
        Items whose full histories are returned.

    Returns
    -------
    Recovered
    """
    return _drive(DisplacementLTM(ltm_md, l0), t, chunk_steps, {"q": q},
                  history_items=history_items)


def recover_accelerations(phi_out, qdd, t, *, chunk_steps=DEFAULT_CHUNK_STEPS,
                          history_items=None) -> Recovered:
    """Streamed acceleration outputs, ``a = Phi_rows q''``.

    ``phi_out`` (n_out, n_modes) [-] holds the mode-shape rows of the output DOFs; ``qdd``
    (n_cases, n_modes, n_steps) the modal accelerations; the rest as in
    :func:`recover_mode_displacement`. Extrema are in the acceleration unit.
    """
    return _drive(DisplacementLTM(phi_out), t, chunk_steps, {"q": qdd},
                  history_items=history_items)


def recover_mode_acceleration(ltm_f, ltm_q, f, qd, qdd, t, *, zeta, omega, l0=None,
                              parts=False, chunk_steps=DEFAULT_CHUNK_STEPS,
                              history_items=None) -> Recovered:
    """Streamed mode-acceleration recovery (seed 001 Eqs 5-9, modal damping term kept).

    ``l = (LTMF f + l0) + LTMQ (q'' + 2 zeta omega q')``.

    Parameters
    ----------
    ltm_f : ndarray, shape (n_out, n_forced)
        ``LTMD K^-1`` restricted to the forced DOFs [load unit per force unit].
    ltm_q : ndarray, shape (n_out, n_modes)
        ``-LTMD phi omega^-2``, zero columns for rigid modes.
    f : ndarray, shape (n_cases, n_forced, n_steps)
        Forces at the forced DOFs [force unit].
    qd, qdd : ndarray, shape (n_cases, n_modes, n_steps)
        Modal velocities [1/s] and accelerations [1/s^2].
    t : ndarray, shape (n_steps,) [s]
    zeta, omega : ndarray, shape (n_modes,)
        Modal damping ratios [-] and circular frequencies [rad/s].
    l0 : ndarray, shape (n_out,), optional
        Constant pseudostatic load, e.g. ``LTMF f_gravity`` [load unit].
    parts : bool
        Also return extrema (and histories) of the pseudostatic and dynamic parts.
    chunk_steps, history_items
        As in :func:`recover_mode_displacement`.

    Returns
    -------
    Recovered
    """
    ltms = AccelerationLTM(ltm_f, ltm_q, zeta, omega, l0)
    return _drive(ltms, t, chunk_steps, {"f": f, "qd": qd, "qdd": qdd}, parts=parts,
                  history_items=history_items)
