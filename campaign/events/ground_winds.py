"""The pad ground-winds event, per batch of cases: draw -> drag, vortex, gust -> loads.

:func:`build_context` builds the lateral pad model (with the ground-wind damping of
``[ground_winds] damping``, S66 3.3.2: about 0.5 % critical, in place of the ``default`` of
``[model] damping``, whose mode classes keep their values), the aerodynamic geometry and
the recovery matrices once; :meth:`GroundWindContext.run_batch` computes, per case (all
frequency-domain, steady state; no time integration):

* ``steady``: quasi-static drag loads ``ltm_f @ F_bar`` (pad model flexibility), with
  ``F_bar = C_D V_R^2 drag_shape`` (:mod:`mcloads.models.ground_winds`);
* ``vortex``: amplitude of the harmonic lift response at the shedding frequency
  ``f_s = St V_e / D_ref``, by mode acceleration;
* ``gust``: near-resonance RMS drag-plane response (M21), ``sigma_D``.

Items (per monitored shear/moment/spring item ``X`` of the lateral model):

``X:drag``  max/min ``steady +- 3 sigma_D`` (drag plane)
``X:lift``  max/min ``+- vortex`` (lift plane)
``X:pitch``, ``X:yaw``  the vehicle planes for the case's wind direction psi, drag along
    ``(cos psi, sin psi)``: ``steady cos(a) +- 3 sqrt((sigma_D cos a)^2 + (sigma_L sin a)^2)``
``X:resultant``  combined probability (S66 3.3.3.2): farthest point from the origin of the
    probability-``p`` bivariate-normal ellipse centred on ``(|steady|, 0)`` with semi-axes
    ``r sigma_D``, ``r sigma_L``, ``r = sqrt(-2 ln(1-p))`` (3.44 at p = 0.9973)
``X:resultant_eq``  equal probability (S66 3.3.3.1): ``hypot(|steady| + 3 sigma_D, vortex)``

with ``sigma_L = vortex / 3`` (ASSUMPTION: the harmonic vortex amplitude is treated as the
3-sigma lift load). Resultant rows hold the magnitude in both ``max`` and ``min``. Every
``t_max``/``t_min`` is 0 (steady-state loads).
"""


from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mcloads.inputs.ground_winds import parse_ground_wind_spec
from mcloads.inputs.sampling import draw_cases
from mcloads.inputs.winds import SOUNDING_PARAMETER
from mcloads.models import ground_winds as gw
from mcloads.models.errors import InputError
from mcloads.models.library import load_vehicle, vehicle_info

from ..batch import extrema_frame, run_batch
from ..contexts import ContextOutputs
from ..event import Event, EventItems
from ..interfaces import label_interface_items, selected_interfaces
from ..items import item_row, item_table, monitor_bases, output_rows, select_outputs
from ..store import BASE_MOMENT_LABEL  # label of the launcher spring moment items
from ..statistics.bivariate import ellipse_radius, max_norm_on_ellipse

LOAD_QUANTITIES = {"shear": "force", "moment": "moment", "spring_force": "force",
                   "spring_moment": "moment"}
SUFFIXES = ("drag", "lift", "pitch", "yaw", "resultant", "resultant_eq")
_PART = {"drag": "total", "lift": "total", "pitch": "total", "yaw": "total",
         "resultant": "combined", "resultant_eq": "equal_probability"}


def combined_probability_resultant(steady, sigma_drag, sigma_lift, p=0.9973):
    """S66 3.3.3.2 with the bivariate-normal ellipse: max |v| over the probability-p ellipse
    centred at ``(|steady|, 0)`` with semi-axes ``r sigma_D``, ``r sigma_L`` [load unit].

    S66 reads ``K_o(a)`` from its Fig. 3.8 (3.44 at a = 1 toward 3.0 as a -> 0); the
    bivariate-normal ellipse holding p has ``r = sqrt(-2 ln(1 - p))`` for every a (3.44).
    """
    r = ellipse_radius(p)
    steady = np.abs(np.asarray(steady, float))
    center = np.stack([steady, np.zeros_like(steady)], axis=-1)
    A = np.zeros(steady.shape + (2, 2))
    A[..., 0, 0] = r * np.asarray(sigma_drag, float)
    A[..., 1, 1] = r * np.asarray(sigma_lift, float)
    return max_norm_on_ellipse(center, A, n_sweep=180)[1]


@dataclass
class GroundWindContext(ContextOutputs):
    """Everything a worker needs for the cases of a ground-wind campaign (built once)."""

    cfg: object              # CampaignConfig
    spec: object
    model: object
    geometry: gw.PadGeometry
    load_items: tuple
    items: pd.DataFrame
    y_dofs: np.ndarray
    drag_shape: np.ndarray       # (n_nodes,) [force / velocity^2]
    ve_ratio: float
    d_ref: float
    fail_cases: frozenset = field(default_factory=frozenset)

    def __post_init__(self):
        m, rows = self.model, output_rows(self.model, self.load_items)
        self.ltm_f = np.asarray(m.ltm_f)[rows][:, self.y_dofs]
        self.ltm_q = np.asarray(m.ltm_q)[rows]
        self.ltm_md = np.asarray(m.ltm_md)[rows]
        self.phi_f = np.asarray(m.phi)[self.y_dofs]
        self.omega = np.asarray(m.omega, float)
        self.zeta = np.asarray(m.damping, float)

    # ---- metadata --------------------------------------------------------------
    def model_tables(self) -> dict:
        return {"lateral-pad": self.model}

    # ---- physics of a set of cases ---------------------------------------------------
    def case_inputs(self, case_ids) -> dict:
        """Sampled V_R [velocity], direction psi [rad], C_D, C_L per case (arrays)."""
        draws = draw_cases(self.spec.parameters, self.spec.plan, case_ids)
        out = {k: draws[f"ground_winds.{k}"].to_numpy(float)
               for k in ("reference_speed", "drag_coefficient", "lift_coefficient")}
        if self.spec.direction_from_sounding:
            by_id = self.spec.by_id
            h = self.spec.reference_height
            psi = []
            for sid in draws[SOUNDING_PARAMETER]:
                u, v = by_id[sid].at(h)   # toward east, north
                toward = math.atan2(float(u), float(v))  # azimuth of the motion from north
                psi.append(toward - self.spec.pitch_azimuth)
            out["direction"] = np.asarray(psi)
        else:
            out["direction"] = draws["ground_winds.direction"].to_numpy(float)
        return out

    def responses(self, inp: dict) -> dict:
        """steady, vortex (complex), sigma_gust per case and item; f_s [Hz] per case."""
        v, cd, cl = inp["reference_speed"], inp["drag_coefficient"], inp["lift_coefficient"]
        f_bar = (cd * v**2)[:, None] * self.drag_shape[None, :]
        steady = f_bar @ self.ltm_f.T
        lift = (cl * v**2)[:, None] * self.drag_shape[None, :]
        f_s = gw.shedding_frequency(v * self.ve_ratio, self.d_ref, self.spec.strouhal)
        w_s = 2 * math.pi * f_s
        q = gw.modal_harmonic_response(lift @ self.phi_f, self.omega, self.zeta, w_s)
        vortex = gw.harmonic_loads(self.ltm_f, self.ltm_q, self.omega, self.zeta, lift, q, w_s)
        vel_si = self.spec.system.si_factor("velocity")
        to_ft = vel_si / gw.FT_PER_S_M_S
        f_n = self.omega / (2 * math.pi)
        psd = gw.davenport_simplified_psd(f_n[None, :], (v * to_ft)[:, None]) / to_ft**2
        s_q = gw.gust_modal_sigma(self.phi_f, f_bar, v, psd, self.omega, self.zeta)
        sigma = gw.gust_load_sigma(self.ltm_md, s_q)
        return {"steady": steady, "vortex": vortex, "sigma_gust": sigma, "f_s": f_s,
                "force": f_bar, "lift_force": lift}

    def _extrema(self, case_ids, inp, res) -> pd.DataFrame:
        steady, sig_d = res["steady"], res["sigma_gust"]
        vortex = np.abs(res["vortex"])
        sig_l = vortex / 3.0
        psi = inp["direction"]
        cols = {"drag": (steady + 3 * sig_d, steady - 3 * sig_d), "lift": (vortex, -vortex)}
        cols["pitch"] = gw.projected_extremes(steady, sig_d, sig_l, psi)
        cols["yaw"] = gw.projected_extremes(steady, sig_d, sig_l, psi - math.pi / 2)
        r = combined_probability_resultant(steady, sig_d, sig_l, self.spec.probability)
        cols["resultant"] = (r, r)
        req = gw.equal_probability_resultant(steady, 3 * sig_d, vortex)
        cols["resultant_eq"] = (req, req)
        zeros = np.zeros(steady.shape)
        frames = [extrema_frame(case_ids, [f"{b}:{s}" for b in self.load_items],
                                (*cols[s], zeros, zeros)) for s in SUFFIXES]
        return pd.concat(frames, ignore_index=True)

    def _run(self, case_ids):
        inp = self.case_inputs(case_ids)
        return self._extrema(case_ids, inp, self.responses(inp))

    # ---- the batch ---------------------------------------------------------------
    def run_batch(self, case_ids: list[int]):
        timings: dict = {"ground-winds": 0.0}

        def solve(ids):
            t0 = time.perf_counter()
            frame = self._run(ids)
            timings["ground-winds"] += time.perf_counter() - t0
            return [frame], []

        return run_batch(case_ids, solve, fail_cases=self.fail_cases, timings=timings)

    def run_case_histories(self, case_id: int):
        """One case rebuilt from (seed, case id): steady drag plus the harmonic vortex lift.

        Returns ``(histories, extrema, events)``; the histories (``t`` [s] over the
        campaign's ``[time]`` grid) show ``X:drag`` (steady, no gust realisation),
        ``X:lift`` (``Re(l e^(i 2 pi f_s t))``) and their ``X:pitch`` / ``X:yaw``
        projections for every load item ``X`` (``mcloads rerun`` then keeps the columns
        of ``[outputs] histories`` and of the report's governing items, as for every
        event); the extrema are the campaign's.
        """
        cid = int(case_id)
        inp = self.case_inputs([cid])
        res = self.responses(inp)
        t = np.arange(self.cfg.time.n_steps) * self.cfg.time.dt
        lift = np.real(res["vortex"][0][:, None] * np.exp(2j * math.pi * res["f_s"][0] * t))
        drag = np.repeat(res["steady"][0][:, None], t.size, axis=1)
        psi = float(inp["direction"][0])
        cols = {"t": t}
        for j, b in enumerate(self.load_items):
            cols[f"{b}:drag"] = drag[j]
            cols[f"{b}:lift"] = lift[j]
            cols[f"{b}:pitch"] = drag[j] * math.cos(psi) - lift[j] * math.sin(psi)
            cols[f"{b}:yaw"] = drag[j] * math.sin(psi) + lift[j] * math.cos(psi)
        ext = self._extrema([cid], inp, res).sort_values(["case_id", "item"], kind="mergesort")
        events = [(cid, "shedding_frequency_hz", float(res["f_s"][0]))]
        return pd.DataFrame(cols), ext.reset_index(drop=True), events





RESULTANT_COMPONENTS = ("drag", "lift")
"""The components a ground-wind resultant ``X:resultant`` / ``X:resultant_eq`` combines:
the drag-plane and lift-plane loads (``items.parquet`` column ``components``)."""


def _item_table(cfg, model, load_items) -> pd.DataFrame:
    launcher = vehicle_info(cfg.model.vehicle).launcher
    base = f"MR_{launcher.node}-{launcher.ground}" if launcher is not None else None
    rows = []
    for s in SUFFIXES:
        for name in load_items:
            resultant = s.startswith("resultant")
            row = item_row(model, name, cfg.system, item=f"{name}:{s}", axis="lateral",
                           plane="resultant" if resultant else s, part=_PART[s])
            row["components"] = (";".join(f"{name}:{c}" for c in RESULTANT_COMPONENTS)
                                 if resultant else "")
            row["label"] = f"{BASE_MOMENT_LABEL} {name}:{s}" if name == base else ""
            rows.append(row)
    table = item_table(rows)
    label_interface_items(table, selected_interfaces(cfg.model.vehicle, cfg.outputs.interfaces))
    return table


def geometry_for(model, spec) -> gw.PadGeometry:
    """Pad geometry of ``spec.nodes`` from the model's stations; InputError if not sorted."""
    st = np.array([model.node_station[n] for n in spec.nodes], dtype=float)
    if np.any(np.diff(st) <= 0):
        k = int(np.flatnonzero(np.diff(st) <= 0)[0])
        raise InputError(f"{spec.where}: [ground_winds] nodes",
                         "nodes with strictly increasing stations (nose first)",
                         f"{spec.nodes[k]} (Sta {st[k]:g}) then {spec.nodes[k + 1]} (Sta {st[k + 1]:g})")
    d = np.array([spec.diameters[n] for n in spec.nodes], dtype=float)
    return gw.pad_geometry(spec.nodes, st, d, st[0], st[-1], spec.pad_height)


def build_context(cfg, fail_cases=()) -> GroundWindContext:
    """Build the pad model, geometry and recovery matrices of a ground-wind campaign."""
    spec = cfg.inputs
    if spec is None:
        raise ValueError("the campaign has no [ground_winds] inputs")
    # [ground_winds] damping (S66 3.3.2) takes the place of [model] damping's default; its
    # mode classes (slosh, node groups) keep their values
    model = cfg.model.damping.apply(
        load_vehicle(cfg.model.vehicle, axis="lateral", condition="pad",
                     n_modes=cfg.model.lateral_modes),
        default=spec.damping, default_label="[ground_winds] damping")
    geom = geometry_for(model, spec)
    y = np.array([model.dof_index(n, "y") for n in spec.nodes], dtype=int)
    items = select_outputs(model, monitor_bases(cfg.outputs.monitor, SUFFIXES), LOAD_QUANTITIES)
    shape = gw.drag_shape(geom, spec.air_density, spec.reference_height, spec.profile_exponent)
    ratio = gw.equivalent_wind_ratio(geom, spec.reference_height, spec.profile_exponent)
    return GroundWindContext(cfg=cfg, spec=spec, model=model, geometry=geom, load_items=items,
                             items=_item_table(cfg, model, items), y_dofs=y, drag_shape=shape,
                             ve_ratio=ratio, d_ref=float(np.max(geom.diameter)),
                             fail_cases=frozenset(int(c) for c in fail_cases))


def combine_with_liftoff(ground_dir, liftoff_dir, items, p=None, n_sigma=3.0) -> pd.DataFrame:
    """Combine a ground-wind and a liftoff campaign statistically (S66 4.5.3, Eqs 4.9-4.11).

    For each ``(ground item, liftoff item)`` pair, the per-case maxima of each campaign give
    a mean and a standard deviation; the components are independent normal loads, so
    :func:`mcloads.campaign.statistics.combination.combine_independent` adds the means and
    RSSes the sigmas: ``design = mean + n_sigma sigma``. Use matching planes (e.g.
    ``("M_55-70_at70:pitch", "M_55-70_at70:pitch")``); the ground-wind ``:pitch`` item is the
    wind load in the vehicle's pitch plane for the sampled wind direction.

    Returns a DataFrame with ``ground_item, liftoff_item, mean, sigma, design`` and the
    components' means and sigmas.
    """
    from ..statistics.combination import combine_independent
    from ..store import CampaignStore

    rows = []
    g, lo = CampaignStore(ground_dir), CampaignStore(liftoff_dir)
    for gi, li in items:
        xs = []
        for store, item in ((g, gi), (lo, li)):
            ext = store.read_extrema(items=[item])
            x = ext["max"].to_numpy(float)
            if x.size < 2:
                raise InputError(f"{store.root}", f"at least 2 cases of item {item!r}", x.size)
            xs.append((float(np.mean(x)), float(np.std(x, ddof=1))))
        m, s, d = combine_independent([xs[0][0], xs[1][0]], [xs[0][1], xs[1][1]], n_sigma)
        rows.append({"ground_item": gi, "liftoff_item": li, "mean": float(m), "sigma": float(s),
                     "design": float(d), "ground_mean": xs[0][0], "ground_sigma": xs[0][1],
                     "liftoff_mean": xs[1][0], "liftoff_sigma": xs[1][1]})
    return pd.DataFrame(rows)


# ---- the event ----------------------------------------------------------------------------

def event_items(vehicle: str, interfaces=None) -> EventItems:
    """Shear, moment and launcher-spring items of the lateral pad model with a suffix
    ``:drag``, ``:lift``, ``:pitch``, ``:yaw``, ``:resultant``, ``:resultant_eq`` (one
    selects them all)."""
    model = load_vehicle(vehicle, axis="lateral", condition="pad")
    names = select_outputs(model, None, LOAD_QUANTITIES)
    bases = {f"{n}:{s}": ("lat", n) for s in SUFFIXES for n in names}

    def expand(sel, recovery):
        return [f"{n}:{s}" for s in SUFFIXES for n in names if ("lat", n) in sel]

    pattern = ("shear, moment and launcher-spring items of the lateral pad model with "
               "a suffix " + ", ".join(f":{s}" for s in SUFFIXES)
               + " (e.g. 'MR_70-71:drag', 'M_21-22_at21:pitch')")
    return EventItems("ground-winds", tuple(bases), pattern, bases, expand,
                      recorded_note="the monitored items")


EVENT = Event(
    name="ground-winds",
    title="Pad ground winds",
    sections=("inputs", "winds", "ground_winds"),
    parse_inputs=parse_ground_wind_spec,
    models=(("lateral", "pad"),),
    time_models=(),  # steady and harmonic responses: no time integration
    items=event_items,
    build_context=build_context,
    labels={"time": "Time [s]", "time_origin": "Times in the case's time grid.",
            "events_origin": "",
            "history": "the load over the case's time grid (the steady drag, or the harmonic "
                       "vortex-shedding lift); dotted line: the extreme, which also holds the "
                       "3-sigma gust response (a sigma, not a history) and so can exceed the "
                       "plotted history"},
)
