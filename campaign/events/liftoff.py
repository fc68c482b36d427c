"""The liftoff event: draw -> forces -> longitudinal liftoff -> lateral -> loads, per case.

:func:`build_context` builds everything a worker needs once (the four modal models, their
mode sets and recovery matrices, the validated inputs); :meth:`LiftoffContext.run_batch`
runs a batch of cases:

1. ``mcloads.inputs.forcing.make_batch`` draws each case from (seed, case id) and builds the
   nodal forces: axial thrust and launcher-mechanism forces, and lateral forces and moments
   resolved in the pitch and yaw planes.
2. Longitudinal model: gravity ``-m_i g`` on every mass, static initial deflection under the
   t = 0 loads (S66 Eq 4.5), then :func:`mcloads.models.liftoff.solve_liftoff` on the pad
   set while the compression-only launcher spring carries load and on the free-free set
   after liftoff (with recontact). Held-down launches keep the launcher connection
   bilateral (clamped) until ``clamp_until``: the release time for an instantaneous
   release, motion start for a controlled one (the holddown restrains the vehicle until
   its pressure has bled below the restraining level, S66 4.4.2.2). At that instant the
   solver takes the clamp force from the state and, for a controlled release, keeps
   applying it times the Fig. 4.13 bleed (``hold_release``), so the launcher force is
   continuous; the other mechanism forces (aux arm, rise-off, arm weight) act as given.
   The first pad -> free switch is the case's ``liftoff`` (the vehicle leaves the
   launcher contact: motion start for a controlled release, the release for an
   instantaneous one, thrust reaching the launcher load for a free launch); ``release``
   and ``motion_start`` are the mechanism's events from the forcing.
3. Lateral model, both planes as one batch (the vehicle is axisymmetric, one lateral model
   serves pitch and yaw): pad set until the longitudinal liftoff time, then free-free. The
   unsymmetric-release moment is rescaled from the static preload estimate to the solved
   clamp force.
4. Loads by mode acceleration (pseudostatic and dynamic parts kept; T96 Eqs 5-9) or mode
   displacement, per segment with that segment's LTMs, streamed into per-case extrema.

Axes. Inputs use x up (thrust direction), y pitch-plane lateral, z yaw-plane lateral, with
moments ``rz`` (pitch) and ``ry`` (yaw). The lateral beam model uses ``y`` and
``rz = dy/dstation`` (station increasing aft), so a pitch moment ``M_z`` enters as ``-M_z``
on the beam rotation, and in the yaw plane ``z -> y`` and ``M_y -> +M_y``. The longitudinal
model's ``x`` is positive forward, as the inputs'.

Item names: longitudinal items keep the model's names (``P_21-22_at21``); lateral items get
the plane as a suffix (``M_21-22_at21:pitch``). With mode acceleration, the interface items
also get ``...:ps`` / ``...:dyn`` companions (pseudostatic and dynamic parts). The
interfaces of ``[outputs] interfaces`` add derived items computed per case at every step
from the kept histories of their components (:func:`derived_item_rows`): resultants
``M_21-22_at21:res``, equivalent axial loads ``PEQ_21-22_at21:comp`` / ``:tens``,
directional peaks ``M_21-22_at21:dir045`` and load factors ``N_101``, ``N_101:lat`` [g].
"""


from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from mcloads.inputs.forcing import engine_axial_force, engine_thrust, make_batch, parse_liftoff_spec
from mcloads.models.errors import InputError
from mcloads.models.library import load_vehicle, vehicle_info
from mcloads.models.liftoff import (Contact, ModeSet, SegmentStream, SparseForce, Workspace,
                                    residual_flexibility_row, solve_liftoff)
from mcloads.models.modal_model import ModalModel, spd_solve
from mcloads.models.recovery import (BLOCK_STEPS, AccelerationLTM, CaseExtrema,
                                     DisplacementLTM, fill_mode_acceleration)

from ..batch import ExtremaRows, run_batch
from ..contexts import ContextOutputs
from ..event import Event, EventItems
from ..interfaces import (DIRECTIONS_DEG, acceleration_item, derived_item_names,
                          derived_item_rows, direction_cosines, half_turn, history_extrema,
                          interface_items, interface_required_items, label_interface_items,
                          load_factor_nodes, mirrored, project_directions,
                          selected_interfaces)
from ..items import (PLANES, item_row, monitor_bases, output_rows, select_outputs,
                     split_accelerations, with_item_columns)

# inputs DOF suffix -> (lateral model DOF, sign), per plane (see module notes)
LATERAL_DOF_MAP = {
    "pitch": {"y": ("y", 1.0), "rz": ("rz", -1.0)},
    "yaw": {"z": ("y", 1.0), "ry": ("rz", 1.0)},
}


STREAM_ABOVE = 256 * 2 ** 20
"""Bytes: a lateral free-set round whose histories (d, v, a) would take more is streamed
into the recovery (:func:`mcloads.models.liftoff.solve_liftoff` ``stream_above``): a
Nastran-size case then never holds them whole. Smaller rounds are solved whole, which
is faster (one kernel call for the batch; the default campaign's round is ~0.1 GB)."""


@dataclass
class AxisRecovery:
    """Recovery matrices of one axis for one mode set, on the monitored items."""

    loads: object            # AccelerationLTM or DisplacementLTM over load items
    accel: DisplacementLTM | None  # acceleration items, driven by q''
    parts: AccelerationLTM | None = None  # the items whose ps/dyn parts are kept
    two_zeta_omega: np.ndarray | None = None  # (n_modes, 1) modal damping term
    rigid_cols: np.ndarray | None = None  # rigid modes whose displacement ``loads`` takes
    # (mode acceleration, free set: the rigid rotation in the relative displacements)


@dataclass
class AxisModels:
    """Pad and free modal models of one axis with everything the solver and recovery need."""

    axis: str
    pad: object
    free: object
    sets: dict               # "pad"/"free" -> ModeSet
    mass: np.ndarray
    load_items: tuple        # model output names recovered as loads
    accel_items: tuple       # model output names recovered as accelerations
    parts_items: tuple       # load items whose pseudostatic/dynamic parts are kept
    forced_dofs: tuple       # DOF names that carry forcing (gravity rides in l0)
    gravity: np.ndarray | None  # physical gravity force vector (n_dof,) or None
    recovery: dict           # set name -> AxisRecovery
    contact: Contact | None = None
    kept_loads: tuple = ()   # indices in load_items whose histories every case keeps
    kept_accels: tuple = ()  # indices in accel_items whose histories every case keeps
    load_index: np.ndarray = None  # load item -> its row of the (distinct-row) load LTMs

    def dof_index(self, name: str) -> int:
        node, dof = name.split(":")
        return self.pad.dof_index(node, dof)

    def __getstate__(self):
        # A worker solves and recovers: of the physical models it needs only the pad
        # model's DOFs and static flexibility (the static state). Their physical LTMs
        # (n_items x n_dof, most of a Nastran-size context) stay with the client, whose
        # models keep them for the items tables and reruns.
        state = self.__dict__.copy()
        state["pad"] = PadStatics.of(self.pad)
        state["free"] = None
        return state


@dataclass(frozen=True, eq=False)
class PadStatics:
    """The part of a pad :class:`~mcloads.models.modal_model.ModalModel` a worker uses:
    DOF names (``dof_index``) and the static flexibility ``flex_f`` [length/force]."""

    name: str
    axis: str
    dof_names: tuple
    flex_f: np.ndarray

    @classmethod
    def of(cls, model) -> "PadStatics":
        return model if isinstance(model, cls) else cls(model.name, model.axis,
                                                         model.dof_names, model.flex_f)

    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    _dof_lookup = ModalModel._dof_lookup
    dof_index = ModalModel.dof_index


def _take_rows(mat, rows):
    out = np.zeros((len(rows), mat.shape[1]))
    ok = rows >= 0
    out[ok] = mat[rows[ok]]
    return out


def _reference_rows(model, ref: int) -> tuple:
    """``(ltm_f, ltm_q, ltm_md)`` rows of a displacement item at DOF ``ref``, computed as
    ``model`` computes its own (:attr:`ModalModel.ltm_f`, ``ltm_q``, ``ltm_md``)."""
    e = np.zeros(model.n_dof)
    e[ref] = 1.0
    if model.stiffness is not None and model.is_fixed:
        row_f = spd_solve(model.stiffness, e)
    else:
        row_f = np.asarray(model.flex_f)[ref].copy()
    row_q = np.zeros(model.n_modes)
    el = model.elastic
    row_q[el] = -np.asarray(model.phi)[ref, el] / model.omega[el] ** 2
    return row_f, row_q, np.asarray(model.phi)[ref].copy()


def _displacement_mask(model, names) -> np.ndarray:
    quantity = {o.name: o.quantity for o in model.outputs}
    return np.array([quantity.get(n) == "displacement" for n in names], dtype=bool)


def _relative(mat, model, names, ref, which: int):
    """``mat`` (rows of ``names``) with the displacement rows made relative to DOF ``ref``
    (``D_i = x_i - x_ref``); ``which``: 0 ltm_f, 1 ltm_q, 2 ltm_md rows. Other rows are
    left as they are (the same bits)."""
    mask = _displacement_mask(model, names)
    if ref is None or not mask.any():
        return mat
    mat = np.array(mat, dtype=float)
    mat[mask] -= _reference_rows(model, ref)[which]
    return mat


def _acceleration_ltm(model, names, forced_idx, gravity, ref=None) -> AccelerationLTM:
    rows = output_rows(model, names, missing=-1)
    ltm_f = _relative(_take_rows(model.ltm_f, rows), model, names, ref, 0)
    l0 = ltm_f @ gravity if gravity is not None else None
    return AccelerationLTM(ltm_f[:, forced_idx],
                           _relative(_take_rows(model.ltm_q, rows), model, names, ref, 1),
                           model.damping, model.omega, l0)


RIGID_TOL = 1e-9
"""A rigid mode enters the relative displacements when ``max |phi_r[i] - phi_r[ref]|``
exceeds this fraction of ``max |phi_r|`` (a uniform translation cancels to round-off)."""


def _axis_recovery(model, load_items, accel_items, parts_items, forced_idx, gravity,
                   method, ref=None) -> AxisRecovery:
    """Recovery matrices of ``model``; ``ref``: the DOF the displacement items are relative
    to (``D_i = x_i - x_ref``, the rigid-body motion included; None: as the model has
    them)."""
    parts, rigid_cols = None, None
    if method == "acceleration":
        # Totals in one product: [LTMF | LTMQ] @ [f ; q'' + 2 zeta omega q'] (T96 Eq 5);
        # the parts of the interface items are recovered separately below.
        a = _acceleration_ltm(model, load_items, forced_idx, gravity, ref)
        blocks = [a.ltm_f, a.ltm_q]
        if ref is not None and model.rigid.any():
            # mode acceleration recovers the elastic deflection only; the relative
            # displacement also takes the rigid modes' part, (phi_r[i] - phi_r[ref]) q_r
            # (a rigid rotation; a uniform translation cancels): [... | LTM_r] @ [... ; q_r]
            mask = _displacement_mask(model, load_items)
            md = _relative(_take_rows(model.ltm_md, output_rows(model, load_items,
                                                                missing=-1)),
                           model, load_items, ref, 2)
            md[~mask] = 0.0
            cols = [int(j) for j in np.flatnonzero(model.rigid)
                    if np.abs(md[:, j]).max() > RIGID_TOL * np.abs(model.phi[:, j]).max()]
            if cols:
                rigid_cols = np.array(cols, dtype=int)
                blocks.append(md[:, rigid_cols])
        loads = DisplacementLTM(np.hstack(blocks), a.l0)
        if parts_items:
            parts = _acceleration_ltm(model, parts_items, forced_idx, gravity, ref)
    else:
        loads = DisplacementLTM(_relative(
            _take_rows(model.ltm_md, output_rows(model, load_items, missing=-1)),
            model, load_items, ref, 2))
    accel = None
    if accel_items:
        arow = output_rows(model, accel_items, missing=-1)
        accel = DisplacementLTM(_take_rows(model.ltm_a @ model.phi, arow))
    return AxisRecovery(loads, accel, parts, (2.0 * model.damping * model.omega)[:, None],
                        rigid_cols)



def build_axis(cfg, axis: str, forced_dofs: tuple,
               required: tuple = ()) -> AxisModels:
    """Models, mode sets and recovery matrices of one axis; ``required``: model items
    recovered whatever ``[outputs] monitor`` says, with their histories kept every case
    (the interface outputs are computed from them)."""
    n_modes = cfg.model.lateral_modes if axis == "lateral" else cfg.model.longitudinal_modes
    vehicle = cfg.model.vehicle
    # [model] damping per mode class (slosh modes their own value), rigid modes 0
    pad = cfg.model.damping.apply(load_vehicle(vehicle, axis=axis, condition="pad",
                                               n_modes=n_modes))
    free = cfg.model.damping.apply(load_vehicle(vehicle, axis=axis, condition="free",
                                                n_modes=n_modes))
    sets = {"pad": ModeSet.from_model(pad, "pad"), "free": ModeSet.from_model(free, "free")}
    mass = np.asarray(pad.mass)
    bases = monitor_bases(cfg.outputs.monitor, PLANES if axis == "lateral" else None)
    load_items, accel_items = split_accelerations(pad, select_outputs(pad, bases, None, required))
    gravity = None
    if axis == "longitudinal" and cfg.inputs.gravity:
        # x positive forward (up on the pad): weight acts in -x on every mass
        gravity = -np.diag(mass) * cfg.system.gravity
    forced_idx = np.array([pad.dof_index(*d.split(":")) for d in forced_dofs], dtype=int)
    parts_items = tuple(n for n in load_items if n in interface_items(vehicle))
    # displacement items relative to the launcher contact node, on both sets (one
    # definition across the switch): D_i = x_i - x_launcher
    ref = pad.dof_index(vehicle_info(vehicle).launcher_node,
                        "y" if axis == "lateral" else "x")
    recovery = {name: _axis_recovery(m, load_items, accel_items, parts_items, forced_idx,
                                     gravity, cfg.outputs.recovery, ref)
                for name, m in (("pad", pad), ("free", free))}
    contact = None
    if axis == "longitudinal":
        i = pad.dof_index(vehicle_info(vehicle).launcher_node, "x")
        k = launcher_contact_stiffness(vehicle, pad, free, int(i))
        # contact deflection by mode acceleration: the retained modes plus the residual
        # static flexibility, so liftoff is found where the launcher force reaches zero
        residual = tuple(residual_flexibility_row(m.flex_f, sets[name], int(i))
                         for name, m in (("pad", pad), ("free", free)))
        contact = Contact(dof=int(i), k=k, residual=residual)
    kept_loads = tuple(load_items.index(n) for n in required if n in load_items)
    kept_accels = tuple(accel_items.index(n) for n in required if n in accel_items)
    # Items whose load rows are the same bits on both sets (the moment at a node from the
    # elements on either side, ...) are recovered once: one product row per distinct row.
    keep, load_index = distinct_rows([recovery[n].loads for n in ("pad", "free")])
    for name, r in recovery.items():
        l0 = None if r.loads.l0 is None else r.loads.l0[keep]
        recovery[name] = replace(r, loads=DisplacementLTM(r.loads.ltm_md[keep], l0))
    return AxisModels(axis, pad, free, sets, mass, load_items, accel_items, parts_items,
                      tuple(forced_dofs), gravity, recovery, contact, kept_loads, kept_accels,
                      load_index)


def distinct_rows(ltms) -> tuple[np.ndarray, np.ndarray]:
    """``(keep, index)``: the rows of the first occurrence of each distinct row (bit for bit)
    of the DisplacementLTMs ``ltms`` taken together (LTM and offset of every set), in
    order, and for each row the position of its distinct row in ``keep``."""
    n = ltms[0].n_out
    key = np.hstack([np.hstack([l.ltm_md, np.zeros((n, 1)) if l.l0 is None else l.l0[:, None]])
                     for l in ltms])
    bits = np.ascontiguousarray(key).view(np.uint64)  # bitwise: 0.0 and -0.0 differ
    _, first, inverse = np.unique(bits, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # distinct rows by first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[np.asarray(inverse).reshape(-1)]


def launcher_contact_stiffness(vehicle: str, pad, free, i: int) -> float:
    """Axial launcher contact stiffness [force/length] at DOF ``i``: ``K_pad - K_free`` on
    the diagonal when both models carry a stiffness matrix (stick models), else the
    vehicle's ``[roles.launcher] contact_stiffness`` (modal data; required there by
    :func:`mcloads.campaign.config.check_vehicle_for_event`)."""
    if pad.stiffness is not None and free.stiffness is not None:
        return float(np.asarray(pad.stiffness)[i, i] - np.asarray(free.stiffness)[i, i])
    k = vehicle_info(vehicle).launcher.contact_stiffness
    if k is None or not k > 0:
        raise InputError(f"vehicle {vehicle}: [roles.launcher] contact_stiffness",
                         "an axial contact stiffness > 0 [force/length] (the modal data "
                         "carries no stiffness matrix)", k)
    return float(k)


_THREADS_LOCK = threading.Lock()
"""Guards the creation of a context's per-thread store (:meth:`LiftoffContext.workspace`)."""


@dataclass
class LiftoffContext(ContextOutputs):
    """Everything a worker needs for the cases of a liftoff campaign (built once)."""

    cfg: object              # CampaignConfig
    spec: object
    axial: AxisModels
    lateral: AxisModels
    axial_dofs: tuple
    lateral_dofs: dict       # plane -> tuple of input DOF names
    items: pd.DataFrame      # item metadata (name, quantity, axis, plane, node, station, unit)
    parts_items: tuple       # lateral/axial items whose ps/dyn parts are kept
    history_items: tuple = ()
    fail_cases: frozenset = field(default_factory=frozenset)  # fault injection (tests)
    interfaces: tuple = ()   # InterfaceOutputs of [outputs] interfaces
    derived_items: tuple = ()  # names of the derived interface items, in table order
    load_factor_nodes: tuple = ()  # (node, interface name or "") of the load factors
    accel_names: dict = field(default_factory=dict)  # node -> {axis: acceleration item}
    # scratch arrays of the liftoff solves, reused batch after batch, one per thread
    # (a threading.local: a thread's arrays go with it; never shipped)
    _threads: threading.local | None = field(default=None, repr=False, compare=False)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_threads"] = None
        return state

    def workspace(self) -> Workspace:
        """The calling thread's scratch arrays of the solves: one for both axes. Each axis
        is recovered before the next is solved (its segments are views of these arrays),
        so a batch holds the larger axis's arrays, not the sum of both. A worker with
        several threads (``dask worker --nthreads 2``) runs batches of one context at the
        same time: each thread has its own workspace, never another batch's arrays."""
        if self._threads is None:
            with _THREADS_LOCK:  # one threading.local per context, whichever thread asks
                if self._threads is None:
                    self._threads = threading.local()
        ws = getattr(self._threads, "workspace", None)
        if ws is None:
            ws = self._threads.workspace = Workspace()
        return ws

    def batch_bytes(self, n_cases: int) -> int:
        """Estimated working memory of one batch of ``n_cases`` beyond the context [bytes]:
        the liftoff workspace (shared by the axes: the larger axis's modal forces of both
        sets over the record and its round buffers), a streamed lateral round's windows
        instead of its buffers, and the recovery's block buffers. Measured at Nastran size
        (500 modes, 20,000 steps): 0.74 GB for the first one-case batch, this estimate
        0.71 GB; on the default campaign a 4-case batch's workspace holds 78 MB, the
        estimate 85 MB."""
        n, steps, word = int(n_cases), int(self.cfg.time.n_steps), 8
        axes = []
        for axm, planes in ((self.axial, 1), (self.lateral, len(PLANES))):
            modes = max(st.omega_solve.size for st in axm.sets.values())
            rows = n * planes * modes
            forces = 2 * rows * steps * word  # both sets over the record
            # the free round's p, d, v, a over the record; a pad round's d, v, a over
            # twice its prefix (prefixes double from 256 steps: about 1,000 to liftoff)
            rounds = rows * (4 * steps + 3 * min(steps, 2048)) * word
            if axm is self.lateral and 3 * rows * steps * word > STREAM_ABOVE:
                rounds = rows * 3 * min(steps, SegmentStream.WINDOW) * word
            blocks = sum(r.loads.n_out + (0 if r.accel is None else r.accel.n_out)
                         for r in axm.recovery.values()) * BLOCK_STEPS * word
            axes.append((forces, rounds, blocks))
        return int(sum(max(a[k] for a in axes) for k in range(3)))

    # ---- metadata --------------------------------------------------------------
    def model_tables(self) -> dict:
        return {
            "longitudinal-pad": self.axial.pad, "longitudinal-free": self.axial.free,
            "lateral-pad": self.lateral.pad, "lateral-free": self.lateral.free}

    # ---- the batch ---------------------------------------------------------------
    def run_batch(self, case_ids: list[int]):
        timings = {"sampling+forcing": 0.0, "solve": 0.0, "recovery": 0.0}

        def solve(ids):
            t0 = time.perf_counter()
            forcing = make_batch(self.spec, ids)
            timings["sampling+forcing"] += time.perf_counter() - t0
            return self._solve_and_recover(ids, forcing, timings)

        return run_batch(case_ids, solve, fail_cases=self.fail_cases, timings=timings)

    def run_case_histories(self, case_id: int, keep=None):
        """Rebuild one case from (seed, case id) with full histories.

        Returns ``(histories, extrema, events)``: a DataFrame with ``t`` [s], one
        ``thrust:<engine>`` column per engine, ``launcher_force`` (launcher spring plus
        mechanism force on the vehicle, +x up) and every recovered item (or those whose
        name ``keep(name)`` accepts: the others' histories are never formed, which at
        Nastran size is 3 GB a case); the case's long extrema rows, computed exactly as in
        the campaign; and its event rows.
        """
        forcing = make_batch(self.spec, [int(case_id)])
        hist: dict = {}
        frames, events = self._solve_and_recover([int(case_id)], forcing,
                                                 {"solve": 0.0, "recovery": 0.0}, hist, keep)
        cols = {"t": forcing.t}  # the grid the forcing was built on
        for k, e in enumerate(self.spec.engines):
            cols[f"thrust:{e.name}"] = _engine_thrust(self.spec, forcing, e)
        cols.update(hist)
        ext = pd.concat(frames, ignore_index=True).sort_values(["case_id", "item"],
                                                               kind="mergesort")
        return pd.DataFrame(cols), ext.reset_index(drop=True), events

    def _mechanism_force(self, f_ax, forcing) -> np.ndarray | float:
        """The release mechanism's force at the launcher DOF of a one-case batch: the applied
        force there less the axial thrust of any engine acting at the same DOF."""
        dof = self.axial.contact.dof
        launcher = [j for j, d in enumerate(f_ax.dofs) if d == dof]
        if not launcher:
            return 0.0
        force = f_ax.values[0, launcher[0]]
        for e in self.spec.engines:
            if self.axial.pad.dof_index(e.node, "x") == dof:
                force = force - engine_axial_force(e, forcing.t, forcing.parameters)[0]
        return force

    def _solve_and_recover(self, case_ids, forcing, timings, histories=None, wanted=None):
        # one time grid: the solver steps on the grid the forcing was sampled on (the
        # spec's, from the campaign's [time]), never on a second copy of dt
        t0 = time.perf_counter()
        ax = self.axial
        f_ax = self._physical_forces(ax, forcing.dofs["axial"], forcing.values["axial"], {})
        d0 = self._static_state(ax, f_ax)
        # Held-down launches: the launcher connection is bilateral until clamp_until; the
        # holddown then keeps the clamp force it had there times its bleed (continuous).
        hold = forcing.clamp_until
        res_ax = solve_liftoff(ax.sets["pad"], ax.sets["free"], ax.mass, ax.contact, f_ax,
                               self.spec.dt, d0=d0, switch="contact", hold_until=hold,
                               hold_release=None if hold is None else forcing.holddown_shape,
                               workspace=self.workspace())
        if res_ax.hold_force is not None:  # the kept holddown force is an applied force
            values = f_ax.values.copy()
            values[:, list(f_ax.dofs).index(ax.contact.dof), :] += res_ax.hold_force
            f_ax = SparseForce(f_ax.dofs, values, f_ax.constant)
        n = len(case_ids)
        frames = []
        kept_ax, kept_lat = ({}, {}) if self.derived_items else (None, None)
        t1 = time.perf_counter()
        timings["solve"] += t1 - t0
        # recovered before the lateral solve: its segments are views of the shared workspace
        frames.append(self._recover(ax, res_ax, f_ax, case_ids, "", histories, kept_ax,
                                    wanted))
        t2 = time.perf_counter()
        timings["recovery"] += t2 - t1
        t_lift = np.asarray(res_ax.liftoff_time, dtype=float)
        lat = self.lateral
        lat_values = self._release_moments(forcing, res_ax)
        planes = [self._physical_forces(lat, forcing.dofs[p], lat_values[p],
                                        LATERAL_DOF_MAP[p]) for p in PLANES]
        f_lat = SparseForce(planes[0].dofs, np.concatenate([f.values for f in planes]), None)
        d0_lat = self._static_state(lat, f_lat)
        switch = np.where(np.isfinite(t_lift), t_lift, np.inf)
        res_lat = solve_liftoff(lat.sets["pad"], lat.sets["free"], lat.mass, None, f_lat,
                                self.spec.dt, d0=d0_lat, switch="time",
                                switch_time=np.concatenate([switch, switch]),
                                workspace=self.workspace(), stream_above=STREAM_ABOVE)
        t1 = time.perf_counter()
        timings["solve"] += t1 - t2
        frames.append(self._recover(lat, res_lat, f_lat, case_ids * 2,
                                    [":pitch"] * n + [":yaw"] * n, histories, kept_lat, wanted))
        if self.derived_items:
            t2 = time.perf_counter()
            frames.append(self._interface_frame(case_ids, kept_ax, kept_lat, histories,
                                                wanted))
            timings["interfaces"] = timings.get("interfaces", 0.0) + time.perf_counter() - t2
            t1 += time.perf_counter() - t2  # not counted twice in "recovery"
        if histories is not None:  # spring (clamp) + kept holddown + other mechanism forces
            histories["launcher_force"] = res_ax.contact_force[0] + self._mechanism_force(
                f_ax, forcing)
        timings["recovery"] += time.perf_counter() - t1
        events = self._events(case_ids, forcing, res_ax)
        return frames, events

    def _release_moments(self, forcing, res_ax) -> dict:
        """Lateral input values per plane, the unsymmetric-release moment rescaled from the
        static preload to the clamp tension the longitudinal solve found at the release."""
        values = {p: forcing.values[p] for p in PLANES}
        if not forcing.release_moment_unit or res_ax.release_force is None:
            return values
        tension = -np.asarray(res_ax.release_force, dtype=float).reshape(-1)
        delta = np.where(np.isfinite(tension), tension - forcing.preload, 0.0)
        for p in PLANES:
            name, unit = forcing.release_moment_unit[p]
            j = forcing.dofs[p].index(name)
            values[p] = values[p].copy()
            values[p][:, j, :] += delta[:, None] * unit
        return values

    def _physical_forces(self, axm: AxisModels, dofs, values, dof_map) -> SparseForce:
        """Forces on the axis model's forced DOFs (``axm.forced_dofs`` order) plus gravity."""
        n_cases, _, n_steps = values.shape
        index = {name: j for j, name in enumerate(axm.forced_dofs)}
        out = np.zeros((n_cases, len(axm.forced_dofs), n_steps))
        for j, name in enumerate(dofs):
            node, dof = name.split(":")
            sign = 1.0
            if dof_map:
                if dof not in dof_map:
                    continue  # the other plane's component
                dof, sign = dof_map[dof]
            out[:, index[f"{node}:{dof}"], :] += sign * values[:, j, :]
        idx = np.array([axm.dof_index(d) for d in axm.forced_dofs], dtype=int)
        return SparseForce(idx, out, axm.gravity)

    def _static_state(self, axm: AxisModels, force: SparseForce) -> np.ndarray:
        """Static deflection of the pad model under the t = 0 loads (S66 Eq 4.5)."""
        flex = np.asarray(axm.pad.flex_f)
        f0 = np.zeros((force.values.shape[0], axm.pad.n_dof))
        f0[:, force.dofs] = force.values[..., 0]
        if force.constant is not None:
            f0 += force.constant
        return np.stack([flex @ f0[c] for c in range(f0.shape[0])])  # per case: batch-independent bits

    def _recover(self, axm: AxisModels, res, force, case_ids, suffixes, histories=None,
                 kept=None, wanted=None):
        """Streamed recovery of every case of ``res``; long extrema rows.

        ``histories``: a dict filled with ``{item name: (n_steps,) history}`` of every
        recovered load and acceleration item (one-case reruns only), or of those whose
        name ``wanted(name)`` accepts. ``kept``: a dict filled with ``{case index in res:
        {"t": times [s], base item name: history}}`` of the items ``axm.kept_loads`` /
        ``axm.kept_accels`` (the interface outputs' inputs).
        """
        n_cases = len(case_ids)
        t = np.arange(res.n_steps) * res.dt
        method = self.cfg.outputs.recovery
        per_case = {c: [] for c in range(n_cases)}
        for seg in res.segments:
            per_case[seg.case].append(seg)
        rows = ExtremaRows()
        names = _NameCache()
        parts = method == "acceleration" and bool(axm.parts_items)
        keep = histories is not None
        sfx = sorted(set(suffixes)) if suffixes else [""]

        def history_rows(items, kept_rows):
            """Items whose histories are kept (a rerun's, or those ``wanted`` accepts in
            any plane, and the interface inputs), in order; None for none."""
            if not keep:
                return kept_rows if kept is not None and kept_rows else None
            if wanted is None:
                return range(len(items))
            sel = set(kept_rows) if kept is not None else set()
            sel.update(i for i, n in enumerate(items) if any(wanted(n + x) for x in sfx))
            return sorted(sel) or None
        load_rows = history_rows(axm.load_items, axm.kept_loads)
        accel_rows = history_rows(axm.accel_items, axm.kept_accels)
        load_pos = {} if load_rows is None else {i: k for k, i in enumerate(load_rows)}
        accel_pos = {} if accel_rows is None else {i: k for k, i in enumerate(accel_rows)}
        bufs = {}  # block buffers of every case (one case at a time)
        index = axm.load_index  # item -> distinct row recovered
        n_rows = int(index.max()) + 1
        hist_rows = None if load_rows is None else index[np.asarray(load_rows, dtype=int)]
        for c in range(n_cases):
            rec = CaseExtrema(n_rows, history_items=hist_rows, buffers=bufs)
            prt = CaseExtrema(len(axm.parts_items), parts=True, buffers=bufs) if parts else None
            acc = (CaseExtrema(len(axm.accel_items), history_items=accel_rows, buffers=bufs)
                   if axm.accel_items else None)
            for seg in per_case[c]:
                r = axm.recovery[seg.set_name]
                sl = slice(seg.start, seg.stop)
                if method == "acceleration":  # z = [f ; q'' + 2 zeta omega q' ; q_rigid]
                    rec.segment(r.loads, t[sl], _acceleration_fill(force.values[c], seg, r),
                                parts=None if prt is None else (r.parts, prt))
                else:
                    rec.segment(r.loads, t[sl], _rows_fill(seg, 0))
                if acc is not None:
                    acc.segment(r.accel, t[sl], _rows_fill(seg, 2))
            suffix = suffixes[c] if suffixes else ""
            rows.add(case_ids[c], names(axm.load_items, suffix), _expand(rec.result(), index))
            if keep and load_rows is not None:
                _add_histories(histories, axm.load_items, load_rows, suffix, rec.histories(),
                               wanted)
            if prt is not None:
                rows.add(case_ids[c], names(axm.parts_items, suffix + ":ps"),
                         prt.result("pseudostatic"))
                rows.add(case_ids[c], names(axm.parts_items, suffix + ":dyn"),
                         prt.result("dynamic"))
            if acc is not None:
                rows.add(case_ids[c], names(axm.accel_items, suffix), acc.result())
                if keep and accel_rows is not None:
                    _add_histories(histories, axm.accel_items, accel_rows, suffix,
                                   acc.histories(), wanted)
            if kept is not None:  # the same bits as the extrema above came from
                one = kept[c] = {"t": np.concatenate([t[s.start:s.stop] for s in per_case[c]])}
                for items, rows_kept, out, pos in (
                        (axm.load_items, axm.kept_loads, rec, load_pos),
                        (axm.accel_items, axm.kept_accels, acc, accel_pos)):
                    hist = out.histories() if rows_kept else None
                    for i in rows_kept:
                        one[items[i]] = hist[pos[i]]
        return rows.frame()

    def _interface_frame(self, case_ids, kept_ax, kept_lat, histories=None,
                         wanted=None) -> pd.DataFrame:
        """Extrema rows of the derived interface items of every case (``derived_items``).

        From the same case's kept histories at every time step: axial case ``k`` of the
        longitudinal solve, pitch and yaw cases ``k`` and ``k + n`` of the lateral batch.
        ``histories``: filled with the derived items' histories (reruns).
        """
        n = len(case_ids)
        rows = ExtremaRows()
        names = np.asarray(self.derived_items, dtype=object)
        half = half_turn(DIRECTIONS_DEG)
        own = np.array([i for i, (j, neg) in enumerate(half) if not neg], dtype=int)
        cos, sin = direction_cosines(np.asarray(DIRECTIONS_DEG)[own])
        # derived row -> (computed row, negated): theta >= 180 deg rows are negated copies
        src, neg, r = [], [], 0
        for itf in self.interfaces:
            src += [r, r + 1, r + 2, r + 3]
            neg += [False] * 4
            r += 4
            for _ in range(2):
                pos = {int(j): r + k for k, j in enumerate(own)}  # direction index -> row
                src += [pos[j] for j, _ in half]
                neg += [bool(b) for _, b in half]
                r += own.size
        n_lf = 4 * len(self.load_factor_nodes)
        src += list(range(r, r + n_lf))
        neg += [False] * n_lf
        src, neg = np.asarray(src, dtype=int), np.asarray(neg, dtype=bool)
        if src.size != names.size:
            raise RuntimeError(f"{src.size} derived interface histories for {names.size} items")
        g = self.cfg.system.gravity
        buf = {}  # reused across the cases (no page faults per case)
        for k, cid in enumerate(case_ids):
            ax, pitch, yaw = kept_ax[k], kept_lat[k], kept_lat[k + n]
            t = ax["t"]
            if not (np.array_equal(t, pitch["t"]) and np.array_equal(t, yaw["t"])):
                raise RuntimeError(f"case {cid}: axial and lateral time grids differ")
            if buf.get("x") is None or buf["x"].shape[1] != t.size:
                buf["x"] = np.empty((r + n_lf, t.size))
            x = buf["x"]
            i = 0
            for itf in self.interfaces:
                x[i] = np.hypot(pitch[itf.shear], yaw[itf.shear])
                x[i + 1] = np.hypot(pitch[itf.moment], yaw[itf.moment])
                bend = 2.0 * x[i + 1] / itf.radius
                np.subtract(ax[itf.axial], bend, out=x[i + 2])
                np.add(ax[itf.axial], bend, out=x[i + 3])
                i += 4
                for base in (itf.moment, itf.shear):
                    project_directions(x[i:i + own.size], cos, sin, pitch[base], yaw[base])
                    i += own.size
            for node, _ in self.load_factor_nodes:
                a = self.accel_names[node]
                x[i] = 1.0 + ax[a["longitudinal"]] / g
                x[i + 1] = pitch[a["lateral"]] / g
                x[i + 2] = yaw[a["lateral"]] / g
                x[i + 3] = np.hypot(x[i + 1], x[i + 2])
                i += 4
            rows.add(cid, names, mirrored(history_extrema(x, t), src, neg))
            if histories is not None:
                histories.update((name, -x[j] if b else x[j].copy())
                                 for name, j, b in zip(self.derived_items, src, neg)
                                 if wanted is None or wanted(name))
        return rows.frame()

    def _events(self, case_ids, forcing, res_ax):
        rows = []
        for k, cid in enumerate(case_ids):
            for name, values in forcing.events.items():
                v = float(np.asarray(values)[k])
                if np.isfinite(v):
                    rows.append((cid, name, v))
            lt = float(res_ax.liftoff_time[k])
            rows.append((cid, "liftoff", lt))
            rows.append((cid, "recontacts", float(len(res_ax.recontact_times(k)))))
            rows.extend(_contact_rows(cid, k, res_ax))
        drivers = case_drivers(self.spec, forcing)  # derived sensitivity drivers, per case
        for k, cid in enumerate(case_ids):
            rows.extend((cid, name, float(v[k])) for name, v in drivers.items() if np.isfinite(v[k]))
        return rows



def _add_histories(histories, items, rows, suffix, hist, wanted) -> None:
    """``histories[item + suffix]`` for the items ``rows`` (their order in ``hist``) that
    ``wanted`` accepts (every one without it)."""
    for k, i in enumerate(rows):
        name = items[i] + suffix
        if wanted is None or wanted(name):
            histories[name] = hist[k]


def _expand(ext, index):
    """Extrema of the distinct rows taken to every item (``index``: item -> row)."""
    return type(ext)(ext.max[:, index], ext.min[:, index], ext.t_max[:, index],
                     ext.t_min[:, index])


def _rows_fill(seg, which: int):
    """Block filler of :class:`CaseExtrema`: columns ``k0:k1`` of a segment's ``d`` (0) or
    ``a`` (2) (:meth:`Segment.columns`: views, or a streamed segment's window)."""
    def fill(dst, k0, k1):
        dst[...] = seg.columns(k0, k1)[which]
    return fill


def _acceleration_fill(values, seg, r: AxisRecovery):
    """Block filler of the one-product mode acceleration ``[f ; q'' + 2 zeta omega q' ;
    q_rigid]`` of segment ``seg`` (the same element operations as forming it whole)."""
    tzo = np.ravel(r.two_zeta_omega)
    rigid = None if r.rigid_cols is None else np.asarray(r.rigid_cols, dtype=np.intp)

    def fill(dst, k0, k1):  # rigid: the rigid part of the relative displacements
        d, v, a = seg.columns(k0, k1)
        fill_mode_acceleration(dst, values[:, seg.start + k0:seg.start + k1], v, a, tzo, d,
                               rigid)
    return fill


def _contact_rows(cid, k, res_ax) -> list:
    """Event rows of case ``k``'s contact history (the "time" column carries the value):
    ``recontact:<n>`` [s], ``impact_velocity:<n>`` (closing speed of the launcher contact
    DOF, [length/s] of the model), ``launcher_force_peak:<n>`` (peak spring compression
    of that contact phase [force]), ``reliftoff:<n>`` [s] (its end, if in the record),
    n = 1, 2, ... in time order, and ``transfer_residual:liftoff`` [-], the largest
    relative transfer residual of the case's switches (left out without a switch)."""
    rows = []
    phases = [p for p in res_ax.contacts if p.case == k]
    ends = np.sort(res_ax.reliftoff_times(k))
    for n, p in enumerate(sorted(phases, key=lambda p: p.time), start=1):
        rows += [(cid, f"recontact:{n}", float(p.time)),
                 (cid, f"impact_velocity:{n}", float(p.impact_velocity)),
                 (cid, f"launcher_force_peak:{n}", float(p.peak_force))]
        if n <= ends.size:
            rows.append((cid, f"reliftoff:{n}", float(ends[n - 1])))
    res = float(np.asarray(res_ax.transfer_residual).reshape(-1)[k])
    if np.isfinite(res):
        rows.append((cid, "transfer_residual:liftoff", res))
    return rows


def differential_pairs(engines) -> list[tuple]:
    """Engine pairs whose thrust difference is a couple on the vehicle (from the spec).

    Two engines form a differential-thrust pair when they are of the same kind (same
    buildup model and, for library curves, the same curve library), enter the lateral
    model at the same moment node, and sit symmetrically about the centerline (equal arms
    > 0, azimuths 180 deg apart): their couple is then ``arm (T_a - T_b)`` (S66 Sec. 4.4.3,
    "differential thrust"). Returns ``(engine_a, engine_b)`` tuples in spec order.
    """
    out = []
    for i, a in enumerate(engines):
        for b in engines[i + 1:]:
            la, lb = getattr(a.buildup, "library", None), getattr(b.buildup, "library", None)
            if (a.arm > 0 and np.isclose(a.arm, b.arm, rtol=1e-9, atol=0.0)
                    and a.moment_node == b.moment_node and a.buildup.model == b.buildup.model
                    and _same_library(la, lb) and abs(np.cos(a.azimuth - b.azimuth) + 1.0) < 1e-9):
                out.append((a, b))
    return out


def _same_library(la, lb) -> bool:
    """Same thrust-curve library (None: parametric buildups): the same object, or the same
    source and curve names."""
    if la is lb:
        return True
    return (la is not None and lb is not None and getattr(la, "source", None) == getattr(lb, "source", None)
            and tuple(getattr(la, "names", ())) == tuple(getattr(lb, "names", ())))


def case_drivers(spec, forcing) -> dict:
    """Derived per-case drivers of a batch, for the sensitivity step (event rows
    ``driver:<name>``; dimensions in :data:`mcloads.campaign.statistics.sensitivity.DRIVER_DIMENSIONS`).

    Per differential-thrust pair (:func:`differential_pairs`; names suffixed
    ``:<a>|<b>`` when the spec has more than one pair): ``peak_differential_thrust``
    ``max_t |T_a(t) - T_b(t)|`` [force], ``start_delay_difference`` start signal a - b [s]
    and, for library-curve engines, ``same_booster_curve`` (1.0 if both drew the same
    curve, else 0.0). Once per case: ``release_minus_full_thrust``, release - full-thrust
    time [s], where the release method has both events. Values are NaN where undefined.

    Returns
    -------
    dict
        ``"driver:<name>" -> ndarray (n_cases,)``.
    """
    out: dict[str, np.ndarray] = {}
    pairs = differential_pairs(tuple(spec.engines))
    df = forcing.parameters
    for a, b in pairs:
        tag = "" if len(pairs) == 1 else f":{a.name}|{b.name}"
        ta, _, sa = engine_thrust(a, forcing.t, df)
        tb, _, sb = engine_thrust(b, forcing.t, df)
        out[f"driver:peak_differential_thrust{tag}"] = np.max(np.abs(np.asarray(ta, float) - tb), axis=1)
        out[f"driver:start_delay_difference{tag}"] = np.asarray(sa, float) - np.asarray(sb, float)
        if a.buildup.model == "curve":
            ca = df[f"engines.{a.name}.buildup.curve"].astype(str).to_numpy()
            cb = df[f"engines.{b.name}.buildup.curve"].astype(str).to_numpy()
            out[f"driver:same_booster_curve{tag}"] = (ca == cb).astype(float)
    ev = forcing.events
    if "release" in ev and "full_thrust" in ev:
        out["driver:release_minus_full_thrust"] = (np.asarray(ev["release"], float).reshape(-1)
                                                   - np.asarray(ev["full_thrust"], float).reshape(-1))
    return out


def _engine_thrust(spec, forcing, engine) -> np.ndarray:
    """Axial thrust history of one engine of a one-case forcing [force unit]."""
    thrust, _, _ = engine_thrust(engine, forcing.t, forcing.parameters)
    return np.asarray(thrust, dtype=float).reshape(-1)


class _NameCache:
    """Item-name arrays ``base + suffix``, built once per (items, suffix)."""

    def __init__(self):
        self._cache: dict = {}

    def __call__(self, items: tuple, suffix: str) -> np.ndarray:
        key = (id(items), suffix)
        if key not in self._cache:
            self._cache[key] = np.asarray([n + suffix for n in items], dtype=object)
        return self._cache[key]



def displacement_label(node) -> str:
    """``items.parquet`` ``label`` of the liftoff displacement items (``D_<node>``,
    ``D_<node>:<plane>``): what they are on both mode sets."""
    return (f"displacement relative to the launcher contact node {node} (x_node - x_{node}; "
            "pad and free flight alike, continuous at liftoff)")


def _item_table(cfg, axial: AxisModels, lateral: AxisModels, parts_items,
                interfaces: tuple = ()) -> pd.DataFrame:
    """Item metadata (``items.parquet``): the recovered model items, then the derived
    interface items of ``interfaces`` (:func:`derived_item_rows`); with the columns
    :data:`ITEM_COLUMN_DEFAULTS` (``interface``, ``label``, ``components``,
    ``direction_deg``)."""
    system = cfg.system
    rows = []

    def add(model, name, plane, axis, suffix=""):
        rows.append(item_row(model, name, system, item=name + plane + suffix, axis=axis,
                             plane=plane.lstrip(":") or "axial",
                             part=suffix.lstrip(":") or "total"))

    method = cfg.outputs.recovery
    for name in axial.load_items + axial.accel_items:
        add(axial.pad, name, "", "longitudinal")
    for plane in PLANES:
        for name in lateral.load_items + lateral.accel_items:
            add(lateral.pad, name, ":" + plane, "lateral")
    if method == "acceleration":
        for name in axial.load_items:
            if name in parts_items:
                add(axial.pad, name, "", "longitudinal", ":ps")
                add(axial.pad, name, "", "longitudinal", ":dyn")
        for plane in PLANES:
            for name in lateral.load_items:
                if name in parts_items:
                    add(lateral.pad, name, ":" + plane, "lateral", ":ps")
                    add(lateral.pad, name, ":" + plane, "lateral", ":dyn")
    table = with_item_columns(pd.DataFrame(rows))
    label_interface_items(table, selected_interfaces(cfg.model.vehicle))
    disp = (table["quantity"] == "displacement").to_numpy()
    if disp.any():  # the one definition on the pad and the free set (see _axis_recovery)
        table.loc[disp, "label"] = displacement_label(vehicle_info(cfg.model.vehicle)
                                                      .launcher_node)
    derived = derived_item_rows(cfg.model.vehicle, interfaces)
    for r in derived:
        dim = r.pop("dimension")
        r["unit"] = "g" if dim == "g" else system.label(dim)
    if derived:
        table = pd.concat([table, pd.DataFrame(derived, columns=table.columns)],
                          ignore_index=True)
    return table



def build_context(cfg, fail_cases=()) -> LiftoffContext:
    """Build the models, recovery matrices and inputs of a liftoff campaign (once)."""
    spec = cfg.inputs
    if spec is None:
        raise ValueError("the campaign has no [engines]/[release] inputs")
    probe = make_batch(spec.with_vehicle_weight(1.0), [0]) if spec.vehicle_weight is None else None
    axial_dofs = tuple(probe.dofs["axial"]) if probe is not None else ()
    launcher_dof = f"{vehicle_info(cfg.model.vehicle).launcher_node}:x"
    if launcher_dof not in axial_dofs:  # the kept holddown force acts there
        axial_dofs += (launcher_dof,)
    lateral_in = {p: tuple(probe.dofs[p]) for p in PLANES} if probe is not None else {}
    lateral_dofs = tuple(sorted({f"{d.split(':')[0]}:{LATERAL_DOF_MAP[p][d.split(':')[1]][0]}"
                                 for p in PLANES for d in lateral_in[p]
                                 if d.split(":")[1] in LATERAL_DOF_MAP[p]}))
    interfaces = selected_interfaces(cfg.model.vehicle, cfg.outputs.interfaces, cfg.system)
    required = interface_required_items(cfg.model.vehicle, interfaces)
    axial = build_axis(cfg, "longitudinal", axial_dofs, required["longitudinal"])
    lateral = build_axis(cfg, "lateral", lateral_dofs, required["lateral"])
    weight = float(np.sum(np.diag(axial.mass)) * cfg.system.gravity)
    spec = spec.with_vehicle_weight(weight)
    parts = interface_items(cfg.model.vehicle)
    items = _item_table(cfg, axial, lateral, parts, interfaces)
    lf_nodes = load_factor_nodes(cfg.model.vehicle, interfaces)
    accel = {node: {"longitudinal": acceleration_item(axial.pad, node),
                    "lateral": acceleration_item(lateral.pad, node)} for node, _ in lf_nodes}
    return LiftoffContext(cfg=cfg, spec=spec, axial=axial, lateral=lateral,
                          axial_dofs=axial_dofs, lateral_dofs=lateral_in, items=items,
                          parts_items=parts, history_items=tuple(cfg.outputs.histories),
                          fail_cases=frozenset(int(c) for c in fail_cases),
                          interfaces=interfaces,
                          derived_items=derived_item_names(cfg.model.vehicle, interfaces),
                          load_factor_nodes=lf_nodes, accel_names=accel)


# ---- the event ----------------------------------------------------------------------------

def event_items(vehicle: str, interfaces=None) -> EventItems:
    """The items of a liftoff campaign on ``vehicle``: longitudinal pad-model items as
    named (``P_21-22_at21``), lateral ones with the plane (``M_21-22_at21:pitch``,
    ``:yaw``; a lateral item selects both planes); with mode acceleration the interface
    items add ``:ps`` / ``:dyn`` parts. The ``interfaces`` (names; None: all the
    vehicle's) add their derived items (``M_21-22_at21:res``, ``PEQ_21-22_at21:comp``,
    ``M_21-22_at21:dir045``, ``N_101``, ...) and always record the items those are
    computed from."""
    itf = set(interface_items(vehicle))
    lon = load_vehicle(vehicle, axis="longitudinal", condition="pad").output_names
    lat = load_vehicle(vehicle, axis="lateral", condition="pad").output_names
    bases = {n: ("lon", n) for n in lon}
    bases.update({f"{n}:{p}": ("lat", n) for p in PLANES for n in lat})

    def expand(sel, recovery):
        out = [n for n in lon if ("lon", n) in sel]
        out += [f"{n}:{p}" for p in PLANES for n in lat if ("lat", n) in sel]
        if recovery != "acceleration":  # parts only with mode acceleration
            return out
        parts = [n for n in lon if ("lon", n) in sel and n in itf]
        parts += [f"{n}:{p}" for p in PLANES for n in lat if ("lat", n) in sel and n in itf]
        return out + [f"{n}:{part}" for n in parts for part in ("ps", "dyn")]

    pattern = ("longitudinal items as the model names them (e.g. 'P_21-22_at21'), lateral "
               "items with the plane (e.g. 'M_21-22_at21:pitch', 'V_21-22_at21:yaw'), "
               "interface items of [outputs] interfaces (e.g. 'M_21-22_at21:res', "
               "'PEQ_21-22_at21:comp', 'M_21-22_at21:dir045', 'N_101:lat')")
    chosen = selected_interfaces(vehicle, interfaces)
    req = interface_required_items(vehicle, chosen)
    required = frozenset({("lon", n) for n in req["longitudinal"]}
                         | {("lat", n) for n in req["lateral"]})
    derived = derived_item_names(vehicle, chosen)
    return EventItems("liftoff", tuple(bases) + derived, pattern, bases, expand, required,
                      derived, recorded_note="the monitored items and their parts, the "
                      "interface items of [outputs] interfaces")


def check_vehicle(vehicle, source: str) -> list:
    """A liftoff needs a launcher role and, on modal data (no stiffness matrix to take the
    contact spring from), the launcher's axial contact stiffness."""
    if vehicle.info.launcher is None:
        return [InputError(f"{vehicle.path}: [roles.launcher]", "a launcher role (node, "
                           "ground) for a liftoff campaign", None, detail="missing")]
    if "longitudinal" in vehicle.info.axes and "pad" in vehicle.info.conditions:
        pad = vehicle.model("longitudinal", "pad")
        k = vehicle.info.launcher.contact_stiffness
        if pad.stiffness is None and not (k is not None and k > 0):
            return [InputError(f"{vehicle.path}: [roles.launcher] contact_stiffness",
                               "an axial contact stiffness > 0 [force/length] (the modal "
                               "data carries no stiffness matrix)", k, detail="missing")]
    return []


EVENT = Event(
    name="liftoff",
    title="Liftoff",
    sections=("inputs", "engines", "release"),
    parse_inputs=parse_liftoff_spec,
    models=(("lateral", "pad"), ("lateral", "free"), ("longitudinal", "pad"),
            ("longitudinal", "free")),
    time_models=(("lateral", "pad"), ("longitudinal", "pad")),
    items=event_items,
    build_context=build_context,
    check_vehicle=check_vehicle,
    labels={"time": "Time from ignition [s]", "time_origin": "Times from ignition.",
            "events_origin": ", times from ignition",
            "history": "thrust per engine, launcher force and the load; vertical lines: "
                       "release, motion start, liftoff"},
)
