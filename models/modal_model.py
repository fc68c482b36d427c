"""Modal model: modes, output items and load transformation matrices (T96 Eqs 2-9).

Units are those of the model's unit system (``units``; the library uses ``"in-lbf-s"``:
length [in], force [lbf], time [s], mass [lbf-s^2/in], rotary inertia [lbf-s^2-in]).

Load recovery
-------------
Mode displacement (S66 Eq 2.144, T96 Eq 2)::

    l_MD = ltm_md @ q                       (ltm_md = ltm_d @ phi)

Mode acceleration (S66 Eq 2.145, T96 Eqs 5-9, with the damping term kept)::

    l_MA = ltm_f @ f + ltm_q @ (q_e'' + 2 zeta omega q_e')

with ``ltm_f = ltm_d @ flex_f`` and ``ltm_q = -ltm_d phi_e diag(1/omega_e^2)``. Keeping the
damping term makes the substitution ``omega^2 q = phi' f - q'' - 2 zeta omega q'`` exact,
so with all modes MA equals MD to round-off for forces at DOFs with mass (for forces at
massless DOFs MA also carries the local static flexibility that MD cannot). In a free
model, displacement items in MA are the elastic part only; add ``ltm_md[:, rigid] @ q_r``
for the rigid-body displacement (element loads do not see rigid motion).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from .blas import blas_threads
from .errors import InputError

QUANTITIES = ("shear", "moment", "axial", "spring_force", "spring_moment", "acceleration", "displacement")


@dataclass(frozen=True)
class OutputItem:
    """One recovered quantity.

    Parameters
    ----------
    name : str
        ``V_{n1}-{n2}_at{n}``, ``M_{n1}-{n2}_at{n}``, ``F_{n1}-{n2}``, ``MR_{n1}-{n2}``,
        ``P_{n1}-{n2}_at{n}``, ``A_{node}``, ``D_{node}``.
    quantity : str
        One of :data:`QUANTITIES`.
    node : str
        Node where the item is evaluated.
    station : float
        Station of ``node`` [length].
    unit : str
        Unit label in the model's system (``"lbf"``, ``"lbf-in"``, ``"in/s^2"``, ``"in"``).
    element : str or None
        Element name ``"n1-n2"`` for element loads.
    """

    name: str
    quantity: str
    node: str
    station: float
    unit: str
    element: str | None = None

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise InputError(f"output item {self.name!r}: quantity", f"one of {QUANTITIES}", self.quantity)


def spd_solve(stiffness, rhs, refine: int = 2) -> np.ndarray:
    """Solve ``K X = B`` for symmetric positive definite K, accurately.

    Symmetric diagonal scaling (``D K D``, ``D = diag(K)^-1/2``), Cholesky, then
    ``refine`` steps of iterative refinement with residuals in extended precision
    (``np.longdouble``). Stick models mix very stiff and soft elements (the library's
    lateral pad model has cond(K) ~ 2e13); refinement brings recovered element loads to
    ~1e-12 relative, against ~4e-10 for a plain solve.

    Parameters
    ----------
    stiffness : ndarray (n, n)
    rhs : ndarray (n,) or (n, k)
    """
    k = np.asarray(stiffness, float)
    d = 1.0 / np.sqrt(np.diag(k))
    fac = sla.cho_factor(d[:, None] * k * d[None, :])
    b = np.asarray(rhs, float)
    ds = d if b.ndim == 1 else d[:, None]
    x = ds * sla.cho_solve(fac, ds * b)
    kl, bl = k.astype(np.longdouble), b.astype(np.longdouble)
    for _ in range(refine):
        r = (bl - kl @ x.astype(np.longdouble)).astype(float)
        x = x + ds * sla.cho_solve(fac, ds * r)
    return x


def _freeze(a, dtype=float):
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ModalModel:
    """A structural model in modal form, with output items and LTMs.

    Parameters
    ----------
    name : str
    axis : {"lateral", "longitudinal"}
    condition : str
        ``"pad"`` (on the launcher, fixed), ``"free"`` (free-free flight), ...
    units : str
        Unit-system name, e.g. ``"in-lbf-s"``.
    dof_names : tuple of str, length n_dof
        All physical DOFs (``"65:y"``, ``"65:rz"``, ``"65:x"``), massless ones included.
    node_station : dict
        Node id -> station [length].
    mass : ndarray (n_dof, n_dof) or None
        Physical lumped mass [mass, rotary inertia]; zero on condensed DOFs.
    stiffness : ndarray (n_dof, n_dof) or None
        Physical stiffness [force/length, ...].
    frequencies_hz : ndarray (n_modes,)
        Natural frequencies [Hz]; exactly 0 for rigid-body modes.
    damping : ndarray (n_modes,)
        Fraction of critical damping [-].
    rigid : ndarray of bool (n_modes,)
    phi : ndarray (n_dof, n_modes)
        Mass-normalised mode shapes [1/sqrt(mass)].
    outputs : tuple of OutputItem, length n_out
    ltm_d : ndarray (n_out, n_dof)
        Loads per unit displacement [force/length, ...]; identity rows for displacement
        items, zero rows for acceleration items (see :attr:`ltm_a`).
    flex_f : ndarray (n_dof, n_dof)
        Exact static flexibility [length/force]: ``K^-1`` (fixed model) or the
        inertia-relief flexibility ``G = sum_elastic phi w^-2 phi'`` (+ the local
        flexibility of massless DOFs) of a free model, from the full mode set.
    node_groups : dict, optional
        Subsystem label -> tuple of node ids (for mode descriptions).
    notes : str, optional
    """

    name: str
    axis: str
    condition: str
    units: str
    dof_names: tuple
    node_station: dict
    mass: np.ndarray | None
    stiffness: np.ndarray | None
    frequencies_hz: np.ndarray
    damping: np.ndarray
    rigid: np.ndarray
    phi: np.ndarray
    outputs: tuple
    ltm_d: np.ndarray
    flex_f: np.ndarray
    node_groups: dict = field(default_factory=dict)
    notes: str = ""

    def __post_init__(self):
        for name, dtype in (("frequencies_hz", float), ("damping", float), ("rigid", bool),
                            ("phi", float), ("ltm_d", float), ("flex_f", float)):
            object.__setattr__(self, name, _freeze(getattr(self, name), dtype))
        for name in ("mass", "stiffness"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _freeze(getattr(self, name)))
        object.__setattr__(self, "dof_names", tuple(self.dof_names))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        self._check_shapes()

    def _check_shapes(self):
        nd, nm, no = len(self.dof_names), self.frequencies_hz.size, len(self.outputs)
        want = {"phi": (nd, nm), "damping": (nm,), "rigid": (nm,), "ltm_d": (no, nd),
                "flex_f": (nd, nd), "mass": (nd, nd), "stiffness": (nd, nd)}
        for key, shape in want.items():
            a = getattr(self, key)
            if a is not None and a.shape != shape:
                raise InputError(f"modal model {self.name!r}: {key}", f"shape {shape}", a.shape)
        if len(set(self.dof_names)) != nd:
            raise InputError(f"modal model {self.name!r}: dof_names", "unique names")

    # -- basic properties --------------------------------------------------------------
    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies [rad/s]."""
        return 2.0 * np.pi * self.frequencies_hz

    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)

    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    @property
    def elastic(self) -> np.ndarray:
        """Mask of elastic modes."""
        return ~self.rigid

    _DERIVED = ("ltm_f", "ltm_a", "ltm_q", "ltm_md")
    """Cached matrices derived from the fields (each rebuilt on demand, the same bits: one
    BLAS thread): a pickled model (a campaign context shipped to its workers) leaves them
    out. For a Nastran-size model they are 0.1 GB each (n_out x n_dof)."""

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}

    @cached_property
    def output_names(self) -> tuple:
        return tuple(o.name for o in self.outputs)

    @cached_property
    def _output_lookup(self) -> dict:
        out = {}
        for i, n in enumerate(self.output_names):
            out.setdefault(n, i)  # the first, as tuple.index
        return out

    @cached_property
    def _dof_lookup(self) -> dict:
        return {d: i for i, d in enumerate(self.dof_names)}

    def dof_index(self, node, dof=None) -> int:
        """Index of DOF ``"node:dof"``; ``dof`` defaults to the translation (y or x)."""
        node = str(node)
        if dof is None and ":" in node:
            node, dof = node.split(":", 1)
        dof = dof or ("y" if self.axis == "lateral" else "x")
        try:
            return self._dof_lookup[f"{node}:{dof}"]
        except KeyError:
            raise InputError(f"modal model {self.name!r}: DOF", "a DOF of the model, e.g. "
                             f"{self.dof_names[0]!r}", f"{node}:{dof}") from None

    def output_index(self, name) -> int:
        """Row of output item ``name`` in the LTMs."""
        try:
            return self._output_lookup[name]
        except (KeyError, TypeError):
            raise InputError(f"modal model {self.name!r}: output item", "a defined item name", name) from None

    def truncate(self, n_modes: int) -> "ModalModel":
        """A model with the first ``n_modes`` modes; ``flex_f`` stays exact."""
        if not 1 <= n_modes <= self.n_modes:
            raise InputError(f"modal model {self.name!r}: n_modes", f"1..{self.n_modes}", n_modes)
        k = slice(0, n_modes)
        new = replace(self, frequencies_hz=self.frequencies_hz[k], damping=self.damping[k],
                      rigid=self.rigid[k], phi=self.phi[:, k])
        return self._carry_static(new)

    def _carry_static(self, new: "ModalModel") -> "ModalModel":
        """Hand the (mode-independent) static LTMs to a derived model."""
        for key in ("ltm_f", "ltm_a"):
            new.__dict__[key] = getattr(self, key)
        return new

    def with_damping(self, damping) -> "ModalModel":
        """A copy with damping ``damping`` (scalar or (n_modes,)) [fraction of critical]."""
        z = np.asarray(damping, float)
        z = np.full(self.n_modes, float(z)) if z.ndim == 0 else z
        if z.shape != (self.n_modes,) or np.any(z < 0) or not np.all(np.isfinite(z)):
            raise InputError(f"modal model {self.name!r}: damping",
                             f"a fraction of critical >= 0, or {self.n_modes} of them", damping)
        return self._carry_static(replace(self, damping=z))

    # -- LTMs (T96 Eqs 2-9) ------------------------------------------------------------
    @property
    def acceleration_items(self) -> np.ndarray:
        """Mask of acceleration items (their ``ltm_d`` rows are zero)."""
        return np.array([o.quantity == "acceleration" for o in self.outputs], dtype=bool)

    @cached_property
    def ltm_a(self) -> np.ndarray:
        """Selection (n_out, n_dof): acceleration items = ``ltm_a @ x''``; zero rows elsewhere."""
        a = np.zeros((len(self.outputs), self.n_dof))
        for i, o in enumerate(self.outputs):
            if o.quantity == "acceleration":
                a[i, self.dof_index(o.node)] = 1.0
        return a

    @property
    def is_fixed(self) -> bool:
        """True for a grounded model (no rigid-body modes, K positive definite)."""
        return self.condition != "free" and not self.rigid.any()

    @cached_property
    def ltm_f(self) -> np.ndarray:
        """Pseudostatic LTM ``ltm_d @ flex_f`` (n_out, n_dof), T96 Eq 6.

        For a fixed model with a stiffness matrix it is computed as ``(K^-1 ltm_d')'`` with
        :func:`spd_solve` (the same matrix, fewer round-off digits lost).
        """
        with blas_threads(1):  # the bits must not depend on the process's thread count
            if self.stiffness is not None and self.is_fixed and self.ltm_d.shape[0]:
                return spd_solve(self.stiffness, self.ltm_d.T).T
            return self.ltm_d @ self.flex_f

    @cached_property
    def ltm_q(self) -> np.ndarray:
        """Modal-acceleration LTM (n_out, n_modes), T96 Eq 7; zero on rigid columns."""
        q = np.zeros((len(self.outputs), self.n_modes))
        e = self.elastic
        with blas_threads(1):
            q[:, e] = -(self.ltm_d @ self.phi[:, e]) / self.omega[e] ** 2
        return q

    @cached_property
    def ltm_md(self) -> np.ndarray:
        """Mode-displacement LTM ``ltm_d @ phi`` (n_out, n_modes), T96 Eq 2."""
        with blas_threads(1):
            return self.ltm_d @ self.phi

    def modal_force(self, dof_names, forces) -> np.ndarray:
        """Generalized forces ``phi[rows]' @ forces`` (S66 Eq 2.7, T96 Eq 1).

        Parameters
        ----------
        dof_names : sequence of str
            DOFs the forces act on (``"64:y"``; a bare node id means its translation).
        forces : ndarray, shape (..., n_f, n_steps) or (n_f,)
            Force [force] / moment [force length] histories.

        Returns
        -------
        ndarray, shape (..., n_modes, n_steps) or (n_modes,)
        """
        rows = [self.dof_index(d) for d in dof_names]
        forces = np.asarray(forces, float)
        if forces.shape[0 if forces.ndim == 1 else -2] != len(rows):
            raise InputError(f"modal model {self.name!r}: forces", f"{len(rows)} rows to match dof_names", forces.shape)
        return self.phi[rows].T @ forces

    def loads_md(self, q) -> np.ndarray:
        """Mode-displacement loads ``ltm_md @ q`` (S66 Eq 2.144)."""
        return self.ltm_md @ q

    def loads_ma(self, f, qd, qdd) -> np.ndarray:
        """Mode-acceleration loads ``ltm_f f + ltm_q (qdd + 2 zeta omega qd)`` (S66 2.145).

        ``f`` is on all DOFs (n_dof, ...); ``qd``, ``qdd`` (n_modes, ...).
        """
        c = (2.0 * self.damping * self.omega).reshape((-1,) + (1,) * (np.ndim(qd) - 1))
        return self.ltm_f @ f + self.ltm_q @ (qdd + c * qd)

    # -- tables ------------------------------------------------------------------------
    def translation_rows(self) -> np.ndarray:
        """Indices of the translational DOFs (y or x)."""
        t = "y" if self.axis == "lateral" else "x"
        return np.array([i for i, d in enumerate(self.dof_names) if d.endswith(":" + t)])
