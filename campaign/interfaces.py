"""The vehicle's structural interfaces as first-class outputs of a liftoff campaign.

Per interface ``X`` (``[roles.interfaces]`` of the vehicle; ``[outputs] interfaces``
selects them): the shear, moment and axial force of the element just aft of the interface
node are always recovered (their histories kept every case), and derived items are
computed from them at every step (:func:`derived_item_rows`): resultants ``V_X:res`` and
``M_X:res``, equivalent axial loads ``PEQ_X:comp`` / ``PEQ_X:tens`` (``P -+ 2 M_res/R``),
directional peaks ``M_X:dirNNN`` (:data:`DIRECTIONS_DEG`), and load factors ``N_n`` [g] at
the interface and payload nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd

from mcloads.models.errors import InputError
from mcloads.models.library import load_vehicle, vehicle_info
from mcloads.models.recovery import Extrema
from mcloads.models.units import to_system

from .items import PLANES

_PART_LABEL = {"total": "", "ps": ", pseudostatic part", "dyn": ", dynamic part"}
_QUANTITY_LABEL = {"shear": "shear", "moment": "moment", "axial": "axial force (tension positive)"}


def label_interface_items(table: pd.DataFrame, interfaces: tuple) -> None:
    """Fill ``interface`` and ``label`` of the model items at the vehicle's interfaces (the
    shear, moment and axial force of the interface element at the interface node, their
    parts), in place."""
    for itf in interfaces:
        mine = table["base"].isin([itf.shear, itf.moment, itf.axial])
        table.loc[mine, "interface"] = itf.name
        for idx in np.flatnonzero(mine.to_numpy()):
            r = table.iloc[idx]
            plane = "" if r["plane"] == "axial" else f"{r['plane']} "
            table.iat[idx, table.columns.get_loc("label")] = (
                f"{itf.label} {plane}{_QUANTITY_LABEL.get(r['quantity'], r['quantity'])}"
                f"{_PART_LABEL.get(r['part'], '')}")


def interface_items(vehicle: str) -> tuple:
    """Load items at the vehicle's structural interfaces (shear, moment, axial just aft)."""
    info = vehicle_info(vehicle)
    out = []
    for itf in info.interfaces.values():
        for q in ("V", "M", "P"):
            out.append(f"{q}_{itf.element_aft}_at{itf.node}")
    return tuple(out)


# ---- interfaces as first-class outputs ----------------------------------------------------

DIRECTIONS_DEG = tuple(range(0, 360, 5))
"""Directions theta [deg] of the directional interface peaks ``X:dirNNN``, measured from
the pitch axis toward yaw: ``pitch cos(theta) + yaw sin(theta)``. Their largest peak is
within a factor cos(2.5 deg) of the resultant's (the 5-deg discretisation)."""


@dataclass(frozen=True)
class InterfaceOutputs:
    """A selected interface of a liftoff campaign (``VehicleInfo.interfaces``).

    Attributes
    ----------
    name, label : str
        Interface name (``"atlas_centaur"``) and human label (``"Atlas/Centaur Sta 412"``).
    node, element : str
        Interface node and the element just aft of it; the loads are recovered at the node.
    station : float
        Station of the node [in, model station].
    radius : float
        Shell radius for the equivalent axial loads [length unit of the campaign system].
    """

    name: str
    label: str
    node: str
    element: str
    station: float
    radius: float

    @property
    def base(self) -> str:
        return f"{self.element}_at{self.node}"

    @property
    def shear(self) -> str:
        return f"V_{self.base}"

    @property
    def moment(self) -> str:
        return f"M_{self.base}"

    @property
    def axial(self) -> str:
        return f"P_{self.base}"


def selected_interfaces(vehicle: str, names=None, system=None) -> tuple:
    """:class:`InterfaceOutputs` of ``names`` (None: every interface of the vehicle).

    ``system``: the campaign unit system the radius is converted to (None: inches).
    """
    info = vehicle_info(vehicle)
    names = tuple(info.interfaces) if names is None else tuple(names)
    factor = 1.0 if system is None else to_system("in", system, "length")
    out = []
    for n in names:
        itf = info.interfaces[n]
        out.append(InterfaceOutputs(n, itf.label or n, itf.node, itf.element_aft,
                                    float(itf.station_in), float(itf.radius_in) * factor))
    return tuple(out)


def load_factor_nodes(vehicle: str, interfaces: tuple) -> tuple:
    """``(node, interface name or "")`` of the load-factor items: the interface nodes, then
    the vehicle's payload nodes (``VehicleInfo.payload_nodes``); none without interfaces."""
    if not interfaces:
        return ()
    out = {}
    for itf in interfaces:
        out.setdefault(itf.node, itf.name)
    for n in vehicle_info(vehicle).payload_nodes:
        out.setdefault(str(n), "")
    return tuple(out.items())


def acceleration_item(model, node: str) -> str | None:
    """Name of ``model``'s acceleration output at ``node``, or None."""
    for o in model.outputs:
        if o.quantity == "acceleration" and str(o.node) == str(node):
            return o.name
    return None


def interface_required_items(vehicle: str, interfaces: tuple) -> dict:
    """Model items the interface outputs are computed from, per axis, always recovered.

    ``{"longitudinal": (P items, acceleration items), "lateral": (V, M items, acceleration
    items)}``. Raises InputError when a model lacks one of them.
    """
    out = {}
    for axis in ("longitudinal", "lateral"):
        model = load_vehicle(vehicle, axis=axis, condition="pad")
        names = []
        for itf in interfaces:
            names += [itf.axial] if axis == "longitudinal" else [itf.shear, itf.moment]
        for node, _ in load_factor_nodes(vehicle, interfaces):
            acc = acceleration_item(model, node)
            if acc is None:
                raise InputError(f"vehicle {vehicle!r} {axis} model", "an acceleration item at "
                                 f"node {node} (for its load factors)", None, detail="missing")
            names.append(acc)
        missing = [n for n in names if n not in set(model.output_names)]
        if missing:
            raise InputError(f"vehicle {vehicle!r} {axis} model", "the interface load items",
                             missing, detail="missing")
        out[axis] = tuple(dict.fromkeys(names))
    return out


def derived_item_rows(vehicle: str, interfaces: tuple) -> list:
    """Item-table rows of the derived interface items, in table order.

    Per interface ``X`` = ``{E}_at{N}``: ``V_X:res``, ``M_X:res`` (resultant magnitude at
    the same instant), ``PEQ_X:comp`` / ``PEQ_X:tens`` (``P -+ 2 M_res / R``), the
    directional peaks ``M_X:dirNNN`` and ``V_X:dirNNN`` (:data:`DIRECTIONS_DEG`); then per
    load-factor node ``n`` (:func:`load_factor_nodes`): ``N_n`` (axial, ``1 + a_x / g``),
    ``N_n:pitch``, ``N_n:yaw`` (``a / g``), ``N_n:lat`` (resultant). ``dimension`` is the
    unit dimension (``"g"`` for load factors).
    """
    lat = load_vehicle(vehicle, axis="lateral", condition="pad")
    rows = []

    def row(item, base, quantity, axis, plane, node, station, element, interface, label,
            dimension, components="", direction=float("nan")):
        rows.append({"item": item, "base": base, "quantity": quantity, "axis": axis,
                     "plane": plane, "part": "total", "node": str(node),
                     "station": float(station), "element": element, "dimension": dimension,
                     "interface": interface, "label": label, "components": components,
                     "direction_deg": float(direction)})

    for itf in interfaces:
        where = (itf.node, itf.station, itf.element, itf.name)
        for base, what, dim in ((itf.shear, "shear", "force"), (itf.moment, "moment", "moment")):
            row(f"{base}:res", base, what, "lateral", "resultant", *where,
                f"{itf.label} resultant {what} (pitch/yaw magnitude at the same instant)", dim,
                components=f"{base}:pitch;{base}:yaw")
        for side, sign, note in (("comp", "-", "compression side"), ("tens", "+", "tension side")):
            row(f"PEQ_{itf.base}:{side}", itf.axial, "equivalent_axial", "combined", "combined",
                *where, f"{itf.label} equivalent axial load, {note}: P {sign} 2 M_res/R, R = "
                f"{itf.radius:g} (P tension positive: compression is negative)", "force")
        for base, what, dim in ((itf.moment, "moment", "moment"), (itf.shear, "shear", "force")):
            for deg in DIRECTIONS_DEG:
                row(f"{base}:dir{deg:03d}", base, what, "lateral", "direction", *where,
                    f"{itf.label} {what} in direction {deg} deg (pitch toward yaw)", dim,
                    direction=deg)
    groups = vehicle_info(vehicle).node_groups
    for node, name in load_factor_nodes(vehicle, interfaces):
        st = lat.node_station[node]
        if name:
            where_lab = f"{next(i.label for i in interfaces if i.name == name)} node {node}"
        else:
            grp = next((g for g, ns in groups.items() if node in ns), "payload")
            where_lab = f"{grp} node {node}"
        n = f"N_{node}"
        row(n, n, "load_factor", "longitudinal", "axial", node, st, "", name,
            f"{where_lab} axial load factor 1 + a_x/g (includes gravity: 1.0 at rest on the "
            "pad, +x forward)", "g")
        for plane in PLANES:
            row(f"{n}:{plane}", n, "load_factor", "lateral", plane, node, st, "", name,
                f"{where_lab} {plane} load factor a/g", "g")
        row(f"{n}:lat", n, "load_factor", "lateral", "resultant", node, st, "", name,
            f"{where_lab} lateral load factor sqrt(pitch^2 + yaw^2) at the same instant", "g",
            components=f"{n}:pitch;{n}:yaw")
    return rows


def derived_item_names(vehicle: str, interfaces: tuple) -> tuple:
    """Names of the derived interface items (:func:`derived_item_rows`)."""
    return tuple(r["item"] for r in derived_item_rows(vehicle, interfaces))


def direction_cosines(degrees) -> tuple:
    """``cos``, ``sin`` of ``degrees`` in [0, 180), exact (0, 1) at 0 and 90 deg, so those
    peaks are bitwise the pitch / yaw extrema. (theta + 180 deg is the exact negative.)"""
    d = np.asarray(degrees, dtype=float)
    c, s = np.cos(np.deg2rad(d)), np.sin(np.deg2rad(d))
    c[d == 90.0], s[d == 0.0] = 0.0, 0.0
    c[d == 0.0], s[d == 90.0] = 1.0, 1.0
    return c, s


def project_directions(out: np.ndarray, cos: np.ndarray, sin: np.ndarray, a: np.ndarray,
                       b: np.ndarray) -> np.ndarray:
    """``out[j] = cos[j] a + sin[j] b`` for every direction ``j`` (``out`` (n_dir, n),
    ``a``, ``b`` (n,) the pitch and yaw histories): one compiled pass with numpy's element
    operations, ``fl(fl(cos a) + fl(sin b))`` (no fused multiply-add), so the bits of
    ``cos[:, None] * a + sin[:, None] * b``."""
    _project(out, np.ascontiguousarray(cos, dtype=float), np.ascontiguousarray(sin, dtype=float),
             a, b)
    return out


@numba.njit(cache=True, nogil=True)
def _project(out, cos, sin, a, b):  # pragma: no cover - compiled
    for j in range(cos.size):
        c, s = cos[j], sin[j]
        for k in range(a.size):
            out[j, k] = c * a[k] + s * b[k]


def half_turn(degrees) -> tuple:
    """For each direction, ``(index of theta - 180 deg, True)`` when it is in the list,
    else ``(own index, False)``: the second half turn is the first negated,
    ``pitch cos(theta + pi) + yaw sin(theta + pi) = -(pitch cos(theta) + yaw sin(theta))``."""
    index = {d: i for i, d in enumerate(degrees)}
    return tuple((index[d - 180], True) if d >= 180 and d - 180 in index else (i, False)
                 for i, d in enumerate(degrees))


def mirrored(ext: Extrema, src: np.ndarray, neg: np.ndarray) -> Extrema:
    """Extrema of rows ``src`` of ``ext``, negated where ``neg``: the max of ``-x`` is
    ``-min(x)`` at the first occurrence of the min (bitwise the direct reduction)."""
    mx, mn, tmx, tmn = (a[:, src] for a in (ext.max, ext.min, ext.t_max, ext.t_min))
    return Extrema(np.where(neg, -mn, mx), np.where(neg, -mx, mn), np.where(neg, tmn, tmx),
                   np.where(neg, tmx, tmn))


def history_extrema(x: np.ndarray, t: np.ndarray) -> Extrema:
    """First-occurrence extrema over time of ``x`` (n_items, n_steps) at times ``t`` [s],
    as one case's :class:`Extrema` (shape (1, n_items))."""
    i_max, i_min = np.argmax(x, axis=1), np.argmin(x, axis=1)
    r = np.arange(x.shape[0])
    return Extrema(x[r, i_max][None], x[r, i_min][None], t[i_max][None], t[i_min][None])
