"""One liftoff case, end to end: draw -> forces -> longitudinal liftoff -> lateral -> loads.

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
also get ``...:ps`` / ``...:dyn`` companions (pseudostatic and dynamic parts).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mcloads.inputs.forcing import make_batch
from mcloads.models.liftoff import (Contact, ModeSet, SparseForce, residual_flexibility_row,
                                    solve_liftoff)
from mcloads.models.library import load_vehicle, vehicle_info
from mcloads.models.recovery import AccelerationLTM, DisplacementLTM, LoadRecovery

from .config import CampaignConfig
from .contexts import ContextOutputs
from .dispatch import BatchOutput

PLANES = ("pitch", "yaw")
# inputs DOF suffix -> (lateral model DOF, sign), per plane (see module notes)
LATERAL_DOF_MAP = {
    "pitch": {"y": ("y", 1.0), "rz": ("rz", -1.0)},
    "yaw": {"z": ("y", 1.0), "ry": ("rz", 1.0)},
}
QUANTITY_UNIT = {"shear": "force", "moment": "moment", "axial": "force",
                 "spring_force": "force", "spring_moment": "moment",
                 "acceleration": "acceleration", "displacement": "length"}


@dataclass
class AxisRecovery:
    """Recovery matrices of one axis for one mode set, on the monitored items."""

    loads: object            # AccelerationLTM or DisplacementLTM over load items
    accel: DisplacementLTM | None  # acceleration items, driven by q''
    parts: AccelerationLTM | None = None  # the items whose ps/dyn parts are kept
    two_zeta_omega: np.ndarray | None = None  # (n_modes, 1) modal damping term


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

    def dof_index(self, name: str) -> int:
        node, dof = name.split(":")
        return self.pad.dof_index(node, dof)


def _rows(model, names):
    """Row indices of ``names`` in ``model``'s outputs; -1 where the model lacks the item."""
    index = {n: i for i, n in enumerate(model.output_names)}
    return np.array([index.get(n, -1) for n in names], dtype=int)


def _take_rows(mat, rows):
    out = np.zeros((len(rows), mat.shape[1]))
    ok = rows >= 0
    out[ok] = mat[rows[ok]]
    return out


def _acceleration_ltm(model, names, forced_idx, gravity) -> AccelerationLTM:
    rows = _rows(model, names)
    ltm_f = _take_rows(model.ltm_f, rows)
    l0 = ltm_f @ gravity if gravity is not None else None
    return AccelerationLTM(ltm_f[:, forced_idx], _take_rows(model.ltm_q, rows),
                           model.damping, model.omega, l0)


def _axis_recovery(model, load_items, accel_items, parts_items, forced_idx, gravity,
                   method) -> AxisRecovery:
    parts = None
    if method == "acceleration":
        # Totals in one product: [LTMF | LTMQ] @ [f ; q'' + 2 zeta omega q'] (T96 Eq 5);
        # the parts of the interface items are recovered separately below.
        a = _acceleration_ltm(model, load_items, forced_idx, gravity)
        loads = DisplacementLTM(np.hstack([a.ltm_f, a.ltm_q]), a.l0)
        if parts_items:
            parts = _acceleration_ltm(model, parts_items, forced_idx, gravity)
    else:
        loads = DisplacementLTM(_take_rows(model.ltm_md, _rows(model, load_items)))
    accel = None
    if accel_items:
        arow = _rows(model, accel_items)
        accel = DisplacementLTM(_take_rows(model.ltm_a @ model.phi, arow))
    return AxisRecovery(loads, accel, parts, (2.0 * model.damping * model.omega)[:, None])


def _select_items(model, monitor) -> tuple[tuple, tuple]:
    """Load and acceleration item names of ``model`` selected by ``monitor``."""
    names = model.output_names
    acc = set(np.asarray(names)[model.acceleration_items]) if len(names) else set()
    if monitor != ("all",):
        names = tuple(n for n in names if n in set(monitor))
    return (tuple(n for n in names if n not in acc), tuple(n for n in names if n in acc))


def build_axis(cfg: CampaignConfig, axis: str, forced_dofs: tuple) -> AxisModels:
    n_modes = cfg.model.lateral_modes if axis == "lateral" else cfg.model.longitudinal_modes
    vehicle = cfg.model.vehicle
    # [model] damping per mode class (slosh modes their own value), rigid modes 0
    pad = cfg.model.damping.apply(load_vehicle(vehicle, axis=axis, condition="pad",
                                               n_modes=n_modes))
    free = cfg.model.damping.apply(load_vehicle(vehicle, axis=axis, condition="free",
                                                n_modes=n_modes))
    sets = {"pad": ModeSet.from_model(pad, "pad"), "free": ModeSet.from_model(free, "free")}
    mass = np.asarray(pad.mass)
    monitor = _monitor_for_axis(cfg.outputs.monitor, axis)
    load_items, accel_items = _select_items(pad, monitor)
    gravity = None
    if axis == "longitudinal" and cfg.inputs.gravity:
        # x positive forward (up on the pad): weight acts in -x on every mass
        gravity = -np.diag(mass) * cfg.system.gravity
    forced_idx = np.array([pad.dof_index(*d.split(":")) for d in forced_dofs], dtype=int)
    parts_items = tuple(n for n in load_items if n in interface_items(vehicle))
    recovery = {name: _axis_recovery(m, load_items, accel_items, parts_items, forced_idx,
                                     gravity, cfg.outputs.recovery)
                for name, m in (("pad", pad), ("free", free))}
    contact = None
    if axis == "longitudinal":
        info = vehicle_info(vehicle)
        i = pad.dof_index(info.launcher_node, "x")
        k = float(np.asarray(pad.stiffness)[i, i] - np.asarray(free.stiffness)[i, i])
        # contact deflection by mode acceleration: the retained modes plus the residual
        # static flexibility, so liftoff is found where the launcher force reaches zero
        residual = tuple(residual_flexibility_row(m.flex_f, sets[name], int(i))
                         for name, m in (("pad", pad), ("free", free)))
        contact = Contact(dof=int(i), k=k, residual=residual)
    return AxisModels(axis, pad, free, sets, mass, load_items, accel_items, parts_items,
                      tuple(forced_dofs), gravity, recovery, contact)


def _monitor_for_axis(monitor: tuple, axis: str) -> tuple:
    """The model item names a campaign ``monitor`` list selects on one axis."""
    if monitor == ("all",):
        return monitor
    if axis == "lateral":
        return tuple(sorted({m.rsplit(":", 1)[0] for m in monitor if m.endswith(tuple(f":{p}" for p in PLANES))}))
    return tuple(m for m in monitor if ":" not in m)


@dataclass
class LiftoffContext(ContextOutputs):
    """Everything a worker needs for the cases of a liftoff campaign (built once)."""

    cfg: CampaignConfig
    spec: object
    axial: AxisModels
    lateral: AxisModels
    axial_dofs: tuple
    lateral_dofs: dict       # plane -> tuple of input DOF names
    items: pd.DataFrame      # item metadata (name, quantity, axis, plane, node, station, unit)
    parts_items: tuple       # lateral/axial items whose ps/dyn parts are kept
    history_items: tuple = ()
    fail_cases: frozenset = field(default_factory=frozenset)  # fault injection (tests)

    # ---- metadata --------------------------------------------------------------
    def model_tables(self) -> dict:
        return {
            "longitudinal-pad": self.axial.pad, "longitudinal-free": self.axial.free,
            "lateral-pad": self.lateral.pad, "lateral-free": self.lateral.free}

    # ---- the batch ---------------------------------------------------------------
    def run_batch(self, case_ids: list[int]) -> BatchOutput:
        timings = {"sampling+forcing": 0.0, "solve": 0.0, "recovery": 0.0, "tables": 0.0}
        good, failures = [], []
        t0 = time.perf_counter()
        forcing = None
        try:
            forcing = make_batch(self.spec, case_ids)
            good = list(case_ids)
        except Exception:  # isolate the bad case(s)
            good = []
            for cid in case_ids:
                try:
                    make_batch(self.spec, [cid])
                    good.append(cid)
                except Exception as exc:
                    failures.append(_failure(cid, exc))
            forcing = make_batch(self.spec, good) if good else None
        good, forcing = self._inject_failures(good, forcing, failures)
        timings["sampling+forcing"] += time.perf_counter() - t0
        frames, events = [], []
        if good:
            try:
                frames, events = self._solve_and_recover(good, forcing, timings)
            except Exception:
                frames, events = [], []
                for k, cid in enumerate(good):  # retry one by one to isolate failures
                    try:
                        f, e = self._solve_and_recover([cid], make_batch(self.spec, [cid]),
                                                       timings)
                        frames += f
                        events += e
                    except Exception as exc:
                        failures.append(_failure(cid, exc))
        t1 = time.perf_counter()
        ext = (pd.concat(frames, ignore_index=True) if frames
               else pd.DataFrame({c: pd.Series(dtype=t) for c, t in
                                  (("case_id", "int64"), ("item", "object"), ("max", "float64"),
                                   ("min", "float64"), ("t_max", "float64"), ("t_min", "float64"))}))
        ext = ext.sort_values(["case_id", "item"], kind="mergesort").reset_index(drop=True)
        ev = pd.DataFrame(events, columns=["case_id", "event", "time"])
        fl = pd.DataFrame(failures, columns=["case_id", "error", "traceback"])
        fl["case_id"] = fl["case_id"].astype("int64")
        timings["tables"] += time.perf_counter() - t1
        return BatchOutput(batch=-1, extrema=ext, events=ev, failures=fl, seconds=timings)

    def run_case_histories(self, case_id: int):
        """Rebuild one case from (seed, case id) with full histories.

        Returns ``(histories, extrema, events)``: a DataFrame with ``t`` [s], one
        ``thrust:<engine>`` column per engine, ``launcher_force`` (launcher spring plus
        mechanism force on the vehicle, +x up) and every recovered item; the case's long
        extrema rows, computed exactly as in the campaign; and its event rows.
        """
        forcing = make_batch(self.spec, [int(case_id)])
        hist: dict = {}
        frames, events = self._solve_and_recover([int(case_id)], forcing,
                                                 {"solve": 0.0, "recovery": 0.0}, hist)
        t = np.arange(self.cfg.time.n_steps) * self.cfg.time.dt
        cols = {"t": t}
        for k, e in enumerate(self.spec.engines):
            cols[f"thrust:{e.name}"] = _engine_thrust(self.spec, forcing, e)
        cols.update(hist)
        ext = pd.concat(frames, ignore_index=True).sort_values(["case_id", "item"],
                                                               kind="mergesort")
        return pd.DataFrame(cols), ext.reset_index(drop=True), events

    def _inject_failures(self, good, forcing, failures):
        bad = [c for c in good if c in self.fail_cases]
        if not bad:
            return good, forcing
        for c in bad:
            failures.append(_failure(c, RuntimeError(f"injected failure of case {c}")))
        good = [c for c in good if c not in self.fail_cases]
        return good, (make_batch(self.spec, good) if good else None)

    def _solve_and_recover(self, case_ids, forcing, timings, histories=None):
        t0 = time.perf_counter()
        ax = self.axial
        f_ax = self._physical_forces(ax, forcing.dofs["axial"], forcing.values["axial"], {})
        d0 = self._static_state(ax, f_ax)
        # Held-down launches: the launcher connection is bilateral until clamp_until; the
        # holddown then keeps the clamp force it had there times its bleed (continuous).
        hold = forcing.clamp_until
        res_ax = solve_liftoff(ax.sets["pad"], ax.sets["free"], ax.mass, ax.contact, f_ax,
                               self.cfg.time.dt, d0=d0, switch="contact", hold_until=hold,
                               hold_release=None if hold is None else forcing.holddown_shape)
        if res_ax.hold_force is not None:  # the kept holddown force is an applied force
            values = f_ax.values.copy()
            values[:, list(f_ax.dofs).index(ax.contact.dof), :] += res_ax.hold_force
            f_ax = SparseForce(f_ax.dofs, values, f_ax.constant)
        t_lift = np.asarray(res_ax.liftoff_time, dtype=float)
        lat = self.lateral
        lat_values = self._release_moments(forcing, res_ax)
        planes = [self._physical_forces(lat, forcing.dofs[p], lat_values[p],
                                        LATERAL_DOF_MAP[p]) for p in PLANES]
        f_lat = SparseForce(planes[0].dofs, np.concatenate([f.values for f in planes]), None)
        d0_lat = self._static_state(lat, f_lat)
        switch = np.where(np.isfinite(t_lift), t_lift, np.inf)
        res_lat = solve_liftoff(lat.sets["pad"], lat.sets["free"], lat.mass, None, f_lat,
                                self.cfg.time.dt, d0=d0_lat, switch="time",
                                switch_time=np.concatenate([switch, switch]))
        t1 = time.perf_counter()
        timings["solve"] += t1 - t0
        n = len(case_ids)
        frames = []
        frames.append(self._recover(ax, res_ax, f_ax, case_ids, "", histories))
        frames.append(self._recover(lat, res_lat, f_lat, case_ids * 2,
                                    [":pitch"] * n + [":yaw"] * n, histories))
        if histories is not None:  # spring (clamp) + kept holddown + other mechanism forces
            launcher = [j for j, d in enumerate(f_ax.dofs) if d == ax.contact.dof]
            mechanism = f_ax.values[0, launcher[0]] if launcher else 0.0
            histories["launcher_force"] = res_ax.contact_force[0] + mechanism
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

    def _recover(self, axm: AxisModels, res, force, case_ids, suffixes, histories=None):
        """Streamed recovery of every case of ``res``; long extrema rows.

        ``histories``: a dict filled with ``{item name: (n_steps,) history}`` of every
        recovered load and acceleration item (one-case reruns only).
        """
        n_cases = len(case_ids)
        t = np.arange(res.n_steps) * res.dt
        method = self.cfg.outputs.recovery
        per_case = {c: [] for c in range(n_cases)}
        for seg in res.segments:
            per_case[seg.case].append(seg)
        rows = _Rows()
        names = _NameCache()
        parts = method == "acceleration" and bool(axm.parts_items)
        keep = histories is not None
        for c in range(n_cases):
            rec = LoadRecovery(1, len(axm.load_items),
                               history_items=range(len(axm.load_items)) if keep else None)
            prt = LoadRecovery(1, len(axm.parts_items), parts=True) if parts else None
            acc = (LoadRecovery(1, len(axm.accel_items),
                                history_items=range(len(axm.accel_items)) if keep else None)
                   if axm.accel_items else None)
            for seg in per_case[c]:
                r = axm.recovery[seg.set_name]
                sl = slice(seg.start, seg.stop)
                if method == "acceleration":
                    f = force.values[c][:, sl][None]
                    z = np.concatenate([f[0], seg.a + r.two_zeta_omega * seg.v])[None]
                    rec.update(r.loads, t[sl], q=z)
                    if prt is not None:
                        prt.update(r.parts, t[sl], qd=seg.v[None], qdd=seg.a[None], f=f)
                else:
                    rec.update(r.loads, t[sl], q=seg.d[None])
                if acc is not None:
                    acc.update(r.accel, t[sl], q=seg.a[None])
            suffix = suffixes[c] if suffixes else ""
            total = rec.result()
            rows.add(case_ids[c], names(axm.load_items, suffix), total.total)
            if keep:
                histories.update(zip((n + suffix for n in axm.load_items), total.histories[0]))
            if prt is not None:
                out = prt.result()
                rows.add(case_ids[c], names(axm.parts_items, suffix + ":ps"), out.pseudostatic)
                rows.add(case_ids[c], names(axm.parts_items, suffix + ":dyn"), out.dynamic)
            if acc is not None:
                ares = acc.result()
                rows.add(case_ids[c], names(axm.accel_items, suffix), ares.total)
                if keep:
                    histories.update(zip((n + suffix for n in axm.accel_items),
                                         ares.histories[0]))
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
        return rows


def _engine_thrust(spec, forcing, engine) -> np.ndarray:
    """Axial thrust history of one engine of a one-case forcing [force unit]."""
    from mcloads.inputs.forcing import engine_thrust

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


class _Rows:
    """Long extrema rows of one-case results, gathered into one DataFrame at the end."""

    COLUMNS = ("case_id", "item", "max", "min", "t_max", "t_min")

    def __init__(self):
        self.cols = {k: [] for k in self.COLUMNS}

    def add(self, case_id, names: np.ndarray, ext) -> None:
        self.cols["case_id"].append(np.full(len(names), int(case_id), dtype=np.int64))
        self.cols["item"].append(names)
        for key, arr in (("max", ext.max), ("min", ext.min), ("t_max", ext.t_max),
                         ("t_min", ext.t_min)):
            self.cols[key].append(arr[0])

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame({k: np.concatenate(v) for k, v in self.cols.items()})


def _failure(case_id, exc) -> tuple:
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-3))
    return (int(case_id), f"{type(exc).__name__}: {exc}", tb[-2000:])


def _item_table(cfg, axial: AxisModels, lateral: AxisModels, parts_items) -> pd.DataFrame:
    system = cfg.system
    rows = []

    def add(model, name, plane, axis, suffix=""):
        it = model.outputs[model.output_index(name)]
        rows.append({"item": name + plane + suffix, "base": name, "quantity": it.quantity,
                     "axis": axis, "plane": plane.lstrip(":") or "axial",
                     "part": suffix.lstrip(":") or "total", "node": str(it.node),
                     "station": float(it.station), "element": it.element or "",
                     "unit": system.label(QUANTITY_UNIT.get(it.quantity, "force"))})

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
    return pd.DataFrame(rows)


def interface_items(vehicle: str) -> tuple:
    """Load items at the vehicle's structural interfaces (shear, moment, axial just aft)."""
    info = vehicle_info(vehicle)
    out = []
    for itf in info.interfaces.values():
        for q in ("V", "M", "P"):
            out.append(f"{q}_{itf.element_aft}_at{itf.node}")
    return tuple(out)


# event -> (module, function) building that event's batch context (campaign.dispatch
# BatchContext protocol: run_batch, write_static_outputs, extrema_units, first_item, items,
# run_case_histories).
EVENT_CONTEXTS = {
    "liftoff": (__name__, "build_liftoff_context"),
    "flight-winds": ("mcloads.campaign.flight_pipeline", "build_context"),
    "ground-winds": ("mcloads.campaign.ground_pipeline", "build_context"),
}


def build_context(cfg: CampaignConfig, fail_cases=()):
    """Build the batch context of ``cfg.event`` once (models, recovery matrices, inputs)."""
    import importlib

    module, func = EVENT_CONTEXTS[cfg.event]
    return getattr(importlib.import_module(module), func)(cfg, fail_cases=fail_cases)


def build_liftoff_context(cfg: CampaignConfig, fail_cases=()) -> LiftoffContext:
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
    axial = build_axis(cfg, "longitudinal", axial_dofs)
    lateral = build_axis(cfg, "lateral", lateral_dofs)
    weight = float(np.sum(np.diag(axial.mass)) * cfg.system.gravity)
    spec = spec.with_vehicle_weight(weight)
    parts = interface_items(cfg.model.vehicle)
    items = _item_table(cfg, axial, lateral, parts)
    return LiftoffContext(cfg=cfg, spec=spec, axial=axial, lateral=lateral,
                          axial_dofs=axial_dofs, lateral_dofs=lateral_in, items=items,
                          parts_items=parts, history_items=tuple(cfg.outputs.histories),
                          fail_cases=frozenset(int(c) for c in fail_cases))
