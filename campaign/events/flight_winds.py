"""The flight-winds event, per case: sounding -> rigid-body flight -> modal transient -> loads.

:func:`build_context` builds once what every worker needs (the flight free-free lateral
model at t = 60 s, the forced-DOF mode rows, LTMF/LTMQ on the monitored items, the STEL
coefficients, the optional Eq 14 discretisation); :meth:`FlightContext.run_batch` runs a
batch of cases:

1. Draw each case (:func:`mcloads.inputs.sampling.draw_cases`: the sounding id and the
   dispersion factors) from (seed, case id).
2. Fly the nominal trajectory through the sounding: the wind at the vehicle's altitude,
   resolved normal to the flight path in pitch and yaw (:func:`wind_normal_components`),
   plus the optional 1-cosine gust, drives the rigid-body simulation with the chosen
   autopilot (:func:`mcloads.models.flight.simulate`), both planes as one batch.
3. The aerodynamic and gimbal force histories force the flight modal model (T96 Eq 1, or
   Eq 14 with aerodynamic stiffness and damping), started at the quasi-static state.
4. Loads: pseudostatic ``LTMF f`` (Eq 8), maneuvering ``LTMQ q_e''`` (Eq 9), total = their sum
   (Eq 5), and the balanced STEL (Eqs 12-13) at the interfaces; streamed into extrema.

Items: every shear/moment item of the lateral model per plane (``M_21-22_at21:pitch``); at
the interfaces also ``...:ps``, ``...:man`` and ``...:stel``. Extrema times are flight times
[s]. Events per case: ``window_start`` and the control lag (``control_lag:pitch`` /
``:yaw``, cross-correlation lag of the gimbal force behind the aero force [s]).

:func:`titan_station_combination` combines a finished campaign per interface station (T96
App. A) into ``combination.parquet``: the event's directory product, written after the
statistics by ``mcloads run`` / ``mcloads stats``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.inputs.flight import parse_flight_spec
from mcloads.inputs.sampling import draw_cases
from mcloads.inputs.winds import SOUNDING_PARAMETER
from mcloads.models import maneuver as mv
from mcloads.models.flight import (control_lag, one_minus_cosine_gust, penetration_distance,
                                   simulate, wind_normal_components)
from mcloads.models.library import get_vehicle, load_vehicle
from mcloads.models.modes import with_damping_source
from mcloads.models.transient import solve_uncoupled

from ..batch import extrema_frame, run_batch
from ..contexts import ContextOutputs
from ..event import Event, EventItems, Product
from ..interfaces import interface_items, label_interface_items, selected_interfaces
from ..items import PLANES, item_row, item_table, monitor_bases, select_outputs
from ..store import FILES

PARTS = ("ps", "man", "stel")
LOAD_QUANTITIES = ("shear", "moment")


@dataclass
class FlightModel:
    """The flight modal model reduced to what the kernels need."""

    model: object
    forced_dofs: tuple        # "node:y" of the aero stations then the gimbals
    phi_f: np.ndarray         # (n_f, n_modes)
    rigid: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    load_items: tuple
    parts_items: tuple
    ltm_f: np.ndarray         # (n_items, n_f) exact pseudostatic LTM (Eq 6, all modes)
    ltm_q: np.ndarray         # (n_items, n_e) Eq 7 on the retained elastic modes
    parts_rows: np.ndarray    # rows of parts_items in load_items
    c_stel: np.ndarray        # (n_parts, ) STEL load per rad at the nominal Q
    q_nom: float
    disc: object | None       # Eq 14 discretisation or None (Eq 1)
    aero_mats: object         # AeroMatrices at the window midpoint
    f_unit: np.ndarray        # balanced forces per rad of alpha at the midpoint (n_f,)
    ltm_d_phi_e: np.ndarray   # (n_items, n_e) LTMD phi_e
    res_items: tuple = ()     # interface resultants "V_X:res", "M_X:res"
    res_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # their rows


def build_flight_model(cfg, spec) -> FlightModel:
    n_modes = cfg.model.lateral_modes
    model = load_vehicle(cfg.model.vehicle, axis="lateral", condition="flight", n_modes=n_modes)
    if spec.modal_damping == "vehicle":  # the vehicle's table per elastic mode, in order
        vehicle = get_vehicle(cfg.model.vehicle)
        label = vehicle.damping_label("flight")
        model = with_damping_source(
            model.with_damping(vehicle.flight_damping("flight", model.n_modes, model.rigid)),
            ["rigid" if r else label for r in model.rigid])
    else:  # [model] damping per mode class
        model = cfg.model.damping.apply(model)
    nodes = tuple(spec.aero.nodes) + tuple(spec.control.nodes)
    forced = tuple(f"{n}:y" for n in nodes)
    rows = np.array([model.dof_index(n, "y") for n in nodes])
    rot = np.array([model.dof_index(n, "rz") for n in spec.aero.nodes])
    phi = np.asarray(model.phi)
    names = list(select_outputs(model, monitor_bases(cfg.outputs.monitor, PLANES),
                                LOAD_QUANTITIES))
    parts = tuple(n for n in names if n in interface_items(cfg.model.vehicle))
    idx = np.array([model.output_index(n) for n in names])
    e = ~model.rigid
    ltm_d_phi_e = np.asarray(model.ltm_d)[idx] @ phi[:, e]
    ltm_f = np.asarray(model.ltm_f)[idx][:, rows]
    ltm_q = mv.ltm_q(ltm_d_phi_e, model.omega[e])
    prow = np.array([names.index(n) for n in parts], dtype=int)
    mid = spec.t_start + 0.5 * spec.duration
    tr = spec.trajectory.at(np.array([mid]))
    q, v, thrust, cg = (float(tr[k][0]) for k in ("q", "velocity", "thrust", "cg"))
    qs = q * spec.aero.area
    am = mv.aero_matrices(phi[rows[:len(spec.aero.nodes)]], phi[rot], spec.aero.cn_alpha, qs, v)
    f_unit = mv.balanced_unit_forces(q, spec.aero.area, spec.aero.cn_alpha, thrust,
                                     spec.control.shares, cg - spec.aero.stations,
                                     cg - spec.control.stations)
    if spec.aeroelastic.stel_stiffness:
        n_ee = am.n[np.ix_(e, e)]
        c_stel = mv.ltm_f_modal(ltm_d_phi_e[prow], phi[rows][:, e], model.omega[e], n_ee) @ f_unit
    else:
        c_stel = ltm_f[prow] @ f_unit
    disc = None
    ae = spec.aeroelastic
    if ae.equations == "eq14":
        n = mv.apply_coupling(am.n, model.rigid, ae.coupling) if ae.stiffness else None
        nd = mv.apply_coupling(am.ndot, model.rigid, ae.coupling) if ae.damping else None
        disc = mv.discretize_foh(model.omega, model.damping, spec.dt, n, nd)
    res = [n for itf in selected_interfaces(cfg.model.vehicle, cfg.outputs.interfaces)
           for n in (itf.shear, itf.moment) if n in parts]
    return FlightModel(model, forced, phi[rows], np.asarray(model.rigid), model.omega,
                       np.asarray(model.damping), tuple(names), parts, ltm_f, ltm_q, prow,
                       c_stel, q, disc, am, f_unit, ltm_d_phi_e,
                       tuple(f"{n}:res" for n in res),
                       np.array([names.index(n) for n in res], dtype=int))


@dataclass
class CaseResult:
    """Histories of a batch (index = plane-case, pitch cases first then yaw)."""

    t: np.ndarray
    flight: object            # FlightResult over the window
    forces: np.ndarray        # (n, n_f, n_steps)
    ps: np.ndarray            # (n, n_items, n_steps)
    man: np.ndarray
    stel: np.ndarray          # (n, n_parts, n_steps)
    wind: np.ndarray          # (n, n_steps) normal wind component [velocity]


def _sim_grid(spec):
    n_pre = int(round(spec.pre_roll / spec.dt))
    t = spec.t_start - n_pre * spec.dt + np.arange(n_pre + spec.t.size) * spec.dt
    return t, n_pre


def _winds(spec, soundings, t):
    """Normal wind components (2 n, n_steps): pitch rows of every case, then yaw rows."""
    tr = spec.trajectory.at(t)
    rows_p, rows_y = [], []
    for s in soundings:
        s = s if s.units == spec.system.name else s.to_system(spec.system)
        u, v = s.at(tr["altitude"])
        wp, wy = wind_normal_components(u, v, tr["gamma"], spec.azimuth)
        rows_p.append(wp)
        rows_y.append(np.broadcast_to(wy, t.shape))
    return np.array(rows_p + rows_y, dtype=float)


def _gust(spec, t, n_cases):
    g = spec.gust
    if g is None:
        return None
    tr = spec.trajectory.at(t)
    t_on = spec.t_start + g.onset
    v = float(np.interp(t_on, t, tr["velocity"]))
    d = penetration_distance(t, t_on, v, 0.0, spec.aero.stations, float(np.min(spec.aero.stations)))
    alpha = one_minus_cosine_gust(d, g.amplitude, g.wavelength) / tr["velocity"][None, :]
    out = np.zeros((2 * n_cases, spec.aero.stations.size, t.size))
    for k, plane in enumerate(PLANES):
        if plane in g.planes:
            out[k * n_cases:(k + 1) * n_cases] = alpha[None]
    return out


def run_cases(spec, fm: FlightModel, soundings, factors: dict, keep_full=False) -> CaseResult:
    """Fly, solve and recover a batch of cases (both planes); see the module notes."""
    n = len(soundings)
    t_sim, n_pre = _sim_grid(spec)
    wind = _winds(spec, soundings, t_sim)
    gust = _gust(spec, t_sim, n)
    two = {k: np.tile(np.asarray(v, float), 2) for k, v in factors.items()}
    res = simulate(t_sim, spec.trajectory, spec.aero, spec.control, spec.autopilot, wind, gust,
                   thrust_scale=two.get("thrust_scale", 1.0), gain_scale=two.get("gain_scale", 1.0),
                   q_scale=two.get("q_scale", 1.0))
    res = _window(res, n_pre)
    f = np.concatenate([res.f_aero, res.f_control], axis=1)  # (2n, n_f, n_steps)
    p = np.matmul(fm.phi_f.T, f)  # one fixed-shape product per plane-case
    e = ~fm.rigid
    k_ee = np.diag(fm.omega[e] ** 2)
    d0 = np.zeros(p.shape[:-1])
    v0 = np.zeros(p.shape[:-1])
    if fm.disc is not None:
        k_ee = fm.disc.k[np.ix_(e, e)]
    d0[:, e], v0[:, e] = mv.quasi_static_start(k_ee, p[:, e, 0], p[:, e, 1], spec.dt)
    if fm.disc is None:
        _, _, qdd = solve_uncoupled(fm.omega, fm.zeta, p, spec.dt, d0, v0)
    else:
        _, _, qdd = mv.solve_state_space(fm.disc, p, d0, v0)
    ps = mv.pseudostatic_loads(fm.ltm_f, f)
    man = mv.maneuvering_loads(fm.ltm_q, qdd[:, e])
    qf = two["q_scale"] if "q_scale" in two else np.ones(2 * n)
    stel = mv.balanced_stel(fm.c_stel, res.q[None, :] * qf[:, None], fm.q_nom, res.alpha)
    return CaseResult(res.t, res, f, ps, man, stel, wind[:, n_pre:])


def _window(res, n_pre):
    """The FlightResult from step ``n_pre`` on (drop the pre-roll)."""
    out = {}
    for k, v in vars(res).items():
        v = np.asarray(v)
        out[k] = v[..., n_pre:] if v.ndim >= 1 else v
    return type(res)(**out)



def _extrema(x, t):
    """(n, n_items, n_steps) -> max, min, t_max, t_min (n, n_items)."""
    imax, imin = np.argmax(x, axis=-1), np.argmin(x, axis=-1)
    return (np.take_along_axis(x, imax[..., None], -1)[..., 0],
            np.take_along_axis(x, imin[..., None], -1)[..., 0], t[imax], t[imin])





@dataclass
class FlightContext(ContextOutputs):
    """Everything a worker needs for the cases of a flight-winds campaign (built once)."""

    cfg: object              # CampaignConfig
    spec: object
    fm: FlightModel
    items: pd.DataFrame
    fail_cases: frozenset = field(default_factory=frozenset)

    # ---- metadata --------------------------------------------------------------
    def model_tables(self) -> dict:
        return {"lateral-flight": self.fm.model}

    # ---- cases ----------------------------------------------------------------------
    def _draw(self, case_ids):
        df = draw_cases(self.spec.parameters, self.spec.plan, case_ids)
        by_id = self.spec.winds.by_id
        soundings = [by_id[s] for s in df[SOUNDING_PARAMETER]]
        factors = {k.split(".", 1)[1]: df[k].to_numpy(float) for k in df.columns
                   if k.startswith("flight.")}
        return soundings, factors

    def _solve(self, case_ids, timings):
        t0 = time.perf_counter()
        soundings, factors = self._draw(case_ids)
        res = run_cases(self.spec, self.fm, soundings, factors)
        t1 = time.perf_counter()
        timings["solve"] = timings.get("solve", 0.0) + t1 - t0
        frames, n, planes = [], len(case_ids), {}
        for k, plane in enumerate(PLANES):
            sl = slice(k * n, (k + 1) * n)
            total = res.ps[sl] + res.man[sl]
            frames.append(extrema_frame(case_ids, [f"{m}:{plane}" for m in self.fm.load_items],
                                 _extrema(total, res.t)))
            planes[plane] = total[:, self.fm.res_rows]
            pr = self.fm.parts_rows
            pn = [f"{m}:{plane}" for m in self.fm.parts_items]
            for part, x in (("ps", res.ps[sl][:, pr]), ("man", res.man[sl][:, pr]),
                            ("stel", res.stel[sl])):
                frames.append(extrema_frame(case_ids, [f"{m}:{part}" for m in pn], _extrema(x, res.t)))
        if self.fm.res_items:  # the interface resultants, pitch and yaw at the same instant
            frames.append(extrema_frame(case_ids, list(self.fm.res_items),
                                        _extrema(resultant(planes), res.t)))
        lags = control_lag(res.flight.aero_total, res.flight.control_total, self.spec.dt)
        events = [(int(c), "window_start", float(self.spec.t_start)) for c in case_ids]
        for k, plane in enumerate(PLANES):
            events += [(int(c), f"control_lag:{plane}", float(lags[k * n + i]))
                       for i, c in enumerate(case_ids)]
        timings["recovery"] = timings.get("recovery", 0.0) + time.perf_counter() - t1
        return frames, events, res

    def run_batch(self, case_ids: list[int]):
        timings: dict = {}

        def solve(ids):
            frames, events, _ = self._solve(ids, timings)
            return frames, events

        return run_batch(case_ids, solve, fail_cases=self.fail_cases, timings=timings)

    def run_case_histories(self, case_id: int):
        """One case rebuilt from (seed, case id) with full histories.

        Returns ``(histories, extrema, events)``: a DataFrame with ``t`` [s] (flight time),
        per plane ``alpha``, ``delta`` [rad], ``theta_ddot`` [rad/s^2], ``wind`` [velocity],
        ``F_aero``/``F_control`` (resultants [force]) and every recovered item.
        """
        timings: dict = {}
        frames, events, res = self._solve([int(case_id)], timings)
        cols = {"t": res.t}
        for k, plane in enumerate(PLANES):
            fr = res.flight
            cols.update({f"alpha:{plane}": fr.alpha[k], f"delta:{plane}": fr.delta[k],
                         f"theta_ddot:{plane}": fr.theta_ddot[k], f"wind:{plane}": res.wind[k],
                         f"F_aero:{plane}": fr.aero_total[k],
                         f"F_control:{plane}": fr.control_total[k]})
            total = res.ps[k] + res.man[k]
            cols.update({f"{m}:{plane}": total[i] for i, m in enumerate(self.fm.load_items)})
            for j, m in enumerate(self.fm.parts_items):
                r = self.fm.parts_rows[j]
                cols[f"{m}:{plane}:ps"] = res.ps[k, r]
                cols[f"{m}:{plane}:man"] = res.man[k, r]
                cols[f"{m}:{plane}:stel"] = res.stel[k, j]
        mag = resultant({p: res.ps[k][self.fm.res_rows] + res.man[k][self.fm.res_rows]
                         for k, p in enumerate(PLANES)})
        cols.update({m: mag[i] for i, m in enumerate(self.fm.res_items)})
        ext = pd.concat(frames, ignore_index=True).sort_values(["case_id", "item"],
                                                               kind="mergesort")
        return pd.DataFrame(cols), ext.reset_index(drop=True), events


def resultant(planes: dict) -> np.ndarray:
    """``sqrt(pitch^2 + yaw^2)`` of the ``{"pitch": x, "yaw": y}`` loads, step by step."""
    return np.hypot(planes["pitch"], planes["yaw"])


def _item_table(cfg, fm: FlightModel) -> pd.DataFrame:
    """Item metadata: totals per plane, then the interface items' parts, then the
    interface resultants; the interface items carry their interface and label."""
    rows = []

    def add(name, plane, part):
        rows.append(item_row(fm.model, name, cfg.system, axis="lateral", plane=plane,
                             part=part, item=f"{name}:{plane}"
                             + (f":{part}" if part != "total" else "")))

    for plane in PLANES:
        for name in fm.load_items:
            add(name, plane, "total")
    for plane in PLANES:
        for name in fm.parts_items:
            for part in PARTS:
                add(name, plane, part)
    for item in fm.res_items:
        base = item.rsplit(":", 1)[0]
        rows.append({**item_row(fm.model, base, cfg.system, axis="lateral",
                                plane="resultant", item=item),
                     "components": f"{base}:pitch;{base}:yaw"})
    table = item_table(rows)
    interfaces = selected_interfaces(cfg.model.vehicle, cfg.outputs.interfaces)
    label_interface_items(table, interfaces)
    for itf in interfaces:  # the resultants' labels say what they are
        for base, what in ((itf.shear, "shear"), (itf.moment, "moment")):
            table.loc[table["item"] == f"{base}:res", "label"] = (
                f"{itf.label} resultant {what} (pitch/yaw magnitude at the same instant)")
    return table


def build_context(cfg, fail_cases=()) -> FlightContext:
    """Build the flight model, recovery matrices and inputs of a flight-winds campaign."""
    spec = cfg.inputs
    if spec is None:
        raise ValueError("the campaign has no [winds]/[flight] inputs")
    model = load_vehicle(cfg.model.vehicle, axis="lateral", condition="flight")
    st = np.array([model.node_station[n] for n in spec.control.nodes], dtype=float)
    spec = replace(spec, control=replace(spec.control, stations=st))
    fm = build_flight_model(cfg, spec)
    return FlightContext(cfg, spec, fm, _item_table(cfg, fm),
                         frozenset(int(c) for c in fail_cases))



# ---- T96 App. A over a campaign ------------------------------------------------------------
def titan_station_combination(out_dir, p: float = 0.9973, confidence: float = 0.90,
                              write: bool = True) -> pd.DataFrame:
    """T96 Appendix A per interface station over a finished flight-winds campaign.

    Per station and plane: the maneuvering component's mean ``Mbar_m`` (mean over cases of
    each case's absolute maximum of the ``:man`` moment, T96's "mean") and its dispersed part
    ``k(N) sigma_m`` (two-sided p/confidence tolerance factor for N cases; 4.6 for N = 10);
    means add and dispersed parts RSS (Eqs A1-A4; the maneuver is the only dynamic component
    a flight-winds campaign computes). The STEL point is the mean over cases of the absolute
    maximum ``:stel`` moment (ASSUMPTION: it stands for the launch-day STEL, which replaces it
    on the day). ``M_T`` maximises ``|M_stel + Mhat|`` over the ellipse centred on the STEL
    point with semi-axes ``Mbar + Mtil`` (Eq A5, :func:`titan_total_moment`).

    Writes ``combination.parquet`` into ``out_dir`` (``write``) and returns it.
    """
    from ..statistics.combination import titan_combination, titan_total_moment
    from ..store import CampaignStore, write_table

    out_dir = Path(out_dir)
    items = pd.read_parquet(out_dir / FILES["items"])
    ext = CampaignStore(out_dir).read_extrema()
    ext = ext.assign(peak=np.maximum(ext["max"].abs(), ext["min"].abs()))
    peak = ext.pivot_table(index="case_id", columns="item", values="peak")
    sel = items[(items["part"] == "man") & (items["quantity"] == "moment")]
    rows = []
    for base in sorted(set(sel["base"])):
        meta = sel[sel["base"] == base].iloc[0]
        need = [f"{base}:{pl}:{pt}" for pl in ("yaw", "pitch") for pt in ("man", "stel")]
        if any(n not in peak.columns for n in need):
            continue
        man = peak[[f"{base}:yaw:man", f"{base}:pitch:man"]].dropna().to_numpy()
        stel = peak[[f"{base}:yaw:stel", f"{base}:pitch:stel"]].dropna().to_numpy()
        n = man.shape[0]
        if n < 2:
            continue
        comb = titan_combination(man.mean(0)[None], man.std(0, ddof=1)[None], n_cases=[n],
                                 p=p, confidence=confidence)
        m_stel = stel.mean(0)
        m_t, point = titan_total_moment(m_stel, comb.mean, comb.dispersed)
        rows.append({"item": base, "node": meta["node"], "station": float(meta["station"]),
                     "unit": meta["unit"], "n_cases": n, "factor": float(comb.factors[0]),
                     "mean_man_yaw": comb.mean[0], "mean_man_pitch": comb.mean[1],
                     "sigma_man_yaw": man.std(0, ddof=1)[0], "sigma_man_pitch": man.std(0, ddof=1)[1],
                     "dispersed_yaw": comb.dispersed[0], "dispersed_pitch": comb.dispersed[1],
                     "stel_yaw": m_stel[0], "stel_pitch": m_stel[1],
                     "point_yaw": float(point[0]), "point_pitch": float(point[1]),
                     "total_moment": float(m_t)})
    df = pd.DataFrame(rows)
    if write:
        write_table(df, out_dir / FILES["combination"],
                    {"method": "T96 App. A (maneuver component; STEL = campaign mean)",
                     "probability": p, "confidence": confidence})
    return df


# ---- the event ----------------------------------------------------------------------------

def event_items(vehicle: str, interfaces=None) -> EventItems:
    """Shear and moment items of the lateral flight model with the plane
    (``M_21-22_at21:pitch``); the interface items add ``:ps``, ``:man``, ``:stel``."""
    itf = set(interface_items(vehicle))
    model = load_vehicle(vehicle, axis="lateral", condition="flight")
    names = select_outputs(model, None, LOAD_QUANTITIES)
    bases = {f"{n}:{p}": ("lat", n) for p in PLANES for n in names}

    def expand(sel, recovery):
        out = [f"{n}:{p}" for p in PLANES for n in names if ("lat", n) in sel]
        return out + [f"{n}:{p}:{part}" for p in PLANES for n in names
                      if ("lat", n) in sel and n in itf for part in PARTS] \
            + [f"{n}:res" for n in names if ("lat", n) in sel and n in itf]

    pattern = ("shear and moment items of the lateral flight model with the plane "
               "(e.g. 'M_21-22_at21:pitch', 'V_21-22_at21:yaw')")
    return EventItems("flight-winds", tuple(bases), pattern, bases, expand)


def _write_combination(out_dir) -> Path:
    titan_station_combination(out_dir)
    return Path(out_dir) / FILES["combination"]


EVENT = Event(
    name="flight-winds",
    title="Flight winds",
    sections=("inputs", "winds", "flight"),
    parse_inputs=parse_flight_spec,
    models=(("lateral", "flight"),),
    time_models=(("lateral", "flight"),),
    items=event_items,
    build_context=build_context,
    products=(Product("combination", "load combination (T96 App. A)", _write_combination),),
    labels={"time": "Flight time [s]", "time_origin": "Times are flight times.",
            "events_origin": ", times are flight times or lags",
            "history": "the load history"},
)
