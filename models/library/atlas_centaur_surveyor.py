"""Atlas/Centaur/Surveyor stick models (S66, seed 000, Tables 4.3-4.5).

Lateral model (S66 Sec. 4.3, Tables 4.3/4.4): 2 DOF per node, node 71 is ground, the
launcher is the rotational and translational springs 70-71 (2.738e9 lbf-in/rad,
2.222e5 lbf/in) in condition ``"pad"``; ``"free"`` removes every element that touches
node 71. Masses ``W*100/g``, inertias ``I/g`` (``units.weight_to_mass``); beams have shear
flexibility where Table 4.4 gives KAG [1e6 lbf]; the five spacecraft beams have none.
Condition ``"flight"`` (lateral only) is the free-free vehicle at t = 60 s of flight (S66
Table 5.1): the report does not give its masses, so the Atlas propellant is burned down by
:data:`FLIGHT_BURN_FRACTION` (ASSUMPTION, tuned so that the first bending mode lands on
Table 5.1's 2.47 cps; see :func:`flight_masses`).
Data corrections are recorded in ``data/atlas_centaur_surveyor_nodes.csv`` (``correction``
column) and in ``data/README.md``.

Longitudinal model (illustrative, not from the report): the same nodes and masses as an
axial spring-mass model; each Table 4.4 beam becomes an axial bar with EA = 2 EI / R^2
(thin shell, R = 60 in for the 120-in-diameter Atlas and Centaur, R = 30 in for the
spacecraft legs), gimbal and thrust-structure ties are stiff axial springs, the slosh masses
76-79 are merged into their attachment nodes 80-83, and the pad condition adds an axial
launcher spring 70-71 (1.0e6 lbf/in). See ``data/atlas_centaur_surveyor_longitudinal_elements.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np
import pandas as pd

from ..blas import blas_threads
from ..errors import InputError
from ..fem import AxialBar, Beam, Node, Spring, Structure
from ..modal_model import ModalModel
from ..modes import modal_model_from_structure
from ..units import IN_LBF_S, weight_to_mass

NAME = "atlas-centaur-surveyor"
AXES = ("lateral", "longitudinal")
CONDITIONS = ("pad", "free", "flight")
# Flight condition (S66 Table 5.1, t = 60 s). ASSUMPTION: the propellant of each Atlas tank
# node 26-46 is its Table 4.3 weight less the empty-tank station weight (the mean of the
# tank-top nodes 22-25, 2.327 hundred lb); that propellant and the Atlas slosh masses 78/79
# are scaled by (1 - FLIGHT_BURN_FRACTION). 0.2825 puts elastic mode 5 (first bending) at
# 2.470 Hz against Table 5.1's 2.47 cps (vehicle weight 235,000 lb).
FLIGHT_BURN_FRACTION = 0.2825
FLIGHT_PROPELLANT_NODES = tuple(str(n) for n in range(26, 47))
FLIGHT_SLOSH_NODES = ("78", "79")
FLIGHT_STRUCTURE_NODES = ("22", "23", "24", "25")
GROUND = "71"
SLOSH_ATTACHMENT = {"76": "80", "77": "81", "78": "82", "79": "83"}


@dataclass(frozen=True)
class Interface:
    """A structural interface: node, station [in], the element just aft of it, the shell
    radius [in] and a human label.

    Attributes
    ----------
    node : str
        Interface node (the loads are recovered at this end of ``element_aft``).
    station_in : float
        Station of the node [in].
    element_aft : str
        The element just aft of the node (``"21-22"``).
    radius_in : float
        Radius of the cylindrical shell at the interface [in], for the equivalent axial
        loads ``P -+ 2 M / R``.
    label : str
        Human name (``"Atlas/Centaur Sta 412"``).
    """

    node: str
    station_in: float
    element_aft: str
    radius_in: float = float("nan")
    label: str = ""


@dataclass(frozen=True)
class VehicleInfo:
    """Node roles and metadata of a library vehicle.

    Attributes
    ----------
    name, description : str
    axes, conditions : tuple of str
    units : str
    engine_nodes : dict
        Engine -> node where its mass is lumped (``{"booster": "65", "sustainer": "53"}``).
    gimbal_nodes : dict
        Engine -> gimbal node where thrust acts (``{"booster": "64", "sustainer": "52"}``).
    launcher_node : str
        Vehicle node held by the launcher springs (``"70"``, Sta 1190).
    ground_node : str
        Grounded launcher node (``"71"``).
    interfaces : dict
        Name -> :class:`Interface`.
    payload_nodes : tuple of str
        Nodes of the payload whose load factors a campaign reports (the spacecraft group).
    node_groups : dict
        Subsystem label -> node ids (used for mode descriptions).
    notes : str
    """

    name: str
    description: str
    axes: tuple
    conditions: tuple
    units: str
    engine_nodes: dict
    gimbal_nodes: dict
    launcher_node: str
    ground_node: str
    interfaces: dict
    payload_nodes: tuple = ()
    node_groups: dict = field(default_factory=dict)
    notes: str = ""


def _nodes(*ids) -> tuple:
    out = []
    for i in ids:
        if isinstance(i, range):
            out += [str(k) for k in i]
        else:
            out.append(str(i))
    return tuple(out)


NODE_GROUPS = {
    "spacecraft": _nodes(101, 102, 103, 104, 110),
    "LH2 slosh": _nodes(76),
    "Centaur LO2 slosh": _nodes(77),
    "Atlas LO2 slosh": _nodes(78),
    "Atlas fuel slosh": _nodes(79),
    "nose fairing": _nodes(range(1, 8)),
    "Centaur": _nodes(range(12, 22), range(66, 70), 80, 81),
    "Atlas": _nodes(range(22, 51), 82, 83),
    "sustainer engine": _nodes(51, 52, 53),
    "booster section": _nodes(range(54, 60)),
    "booster engines": _nodes(range(60, 66)),
    "launcher": _nodes(70, 71),
}

INFO = VehicleInfo(
    name=NAME,
    description="Atlas/Centaur/Surveyor at thrust buildup (S66 seed 000 Sec. 4.3, Tables 4.3-4.5)",
    axes=AXES,
    conditions=CONDITIONS,
    units=IN_LBF_S.name,
    engine_nodes={"booster": "65", "sustainer": "53"},
    gimbal_nodes={"booster": "64", "sustainer": "52"},
    launcher_node="70",
    ground_node=GROUND,
    # R = 60 in at both interfaces: data/README.md, "R = 60 in for the 120-in-diameter
    # Atlas, Centaur, interstage, adapter and fairing"
    interfaces={
        "atlas_centaur": Interface("21", 412.0, "21-22", 60.0, "Atlas/Centaur Sta 412"),
        "centaur_surveyor": Interface("12", 173.0, "12-13", 60.0, "Centaur/Surveyor Sta 173"),
    },
    payload_nodes=NODE_GROUPS["spacecraft"],
    node_groups=NODE_GROUPS,
    notes=("Lateral: S66 Tables 4.3/4.4 with recorded corrections; pad mode 1 is 0.41 Hz vs "
           "0.315 printed (open discrepancy). Longitudinal: illustrative, EA = 2 EI/R^2."),
)


# ------------------------------------------------------------------------------------
# Data
# ------------------------------------------------------------------------------------
def _read(name: str, **kw) -> pd.DataFrame:
    with resources.files(__package__).joinpath("data", name).open("r", encoding="utf-8") as f:
        return pd.read_csv(f, **kw)


@lru_cache(maxsize=None)
def node_table() -> pd.DataFrame:
    """Table 4.3 nodes as used (corrected weights/inertias, with reasons)."""
    return _read("atlas_centaur_surveyor_nodes.csv", dtype={"node": str})


@lru_cache(maxsize=None)
def lateral_element_table() -> pd.DataFrame:
    """Table 4.4 lateral stiffness elements, as re-typed."""
    return _read("atlas_centaur_surveyor_lateral_elements.csv", dtype={"beginning_node": str, "ending_node": str})


@lru_cache(maxsize=None)
def longitudinal_element_table() -> pd.DataFrame:
    """Illustrative longitudinal elements (derived; see data/README.md)."""
    return _read("atlas_centaur_surveyor_longitudinal_elements.csv", dtype={"n1": str, "n2": str})


@lru_cache(maxsize=None)
def table_4_5() -> pd.DataFrame:
    """S66 Table 4.5: pad lateral modes (frequency [cps], generalized mass [lbf-s^2/in])."""
    return _read("atlas_centaur_surveyor_table_4_5.csv")


@lru_cache(maxsize=None)
def table_5_1() -> pd.DataFrame:
    """S66 Table 5.1: flight lateral modes at t = 60 s (frequency [cps], generalized mass)."""
    return _read("atlas_centaur_surveyor_table_5_1.csv")


@lru_cache(maxsize=None)
def table_5_3() -> pd.DataFrame:
    """S66 Table 5.3: modal damping of the t = 60 s flight modes [% critical]."""
    return _read("atlas_centaur_surveyor_table_5_3.csv")


def flight_damping(n_modes: int, rigid) -> np.ndarray:
    """Damping per mode [fraction]: 0 for rigid modes, Table 5.3 (% / 100) for elastic mode
    1..15 in order, the last Table 5.3 value beyond."""
    pct = table_5_3()["damping_percent_critical"].to_numpy(float) / 100.0
    out = np.zeros(n_modes)
    k = 0
    for i in range(n_modes):
        if not rigid[i]:
            out[i] = pct[min(k, pct.size - 1)]
            k += 1
    return out


def flight_masses(nodes: pd.DataFrame, burn_fraction: float = FLIGHT_BURN_FRACTION) -> dict:
    """Node weights [lbf] of the flight condition (see :data:`FLIGHT_BURN_FRACTION`)."""
    w = {r.node: 100.0 * float(r.weight_hundreds_lb) for r in nodes.itertuples()}
    empty = float(np.mean([w[n] for n in FLIGHT_STRUCTURE_NODES]))
    for n in FLIGHT_PROPELLANT_NODES:
        w[n] -= burn_fraction * max(w[n] - empty, 0.0)
    for n in FLIGHT_SLOSH_NODES:
        w[n] *= 1.0 - burn_fraction
    return w


def _masses(nodes: pd.DataFrame) -> tuple[dict, dict]:
    m = {r.node: float(weight_to_mass(100.0 * r.weight_hundreds_lb)) for r in nodes.itertuples()}
    inertia = {r.node: float(weight_to_mass(r.moment_of_inertia_lb_in2))
               for r in nodes.itertuples() if np.isfinite(r.moment_of_inertia_lb_in2)}
    return m, inertia


def _keep(n1, n2, condition) -> bool:
    return condition == "pad" or GROUND not in (n1, n2)  # "free" and "flight": free-free


def _lateral_elements(condition: str) -> tuple[list, list]:
    beams, springs = [], []
    for r in lateral_element_table().itertuples():
        n1, n2, k1 = r.beginning_node, r.ending_node, float(r.EI_begin_or_spring_constant)
        if not _keep(n1, n2, condition):
            continue
        if r.type == "B":
            shear = np.isfinite(r.KAG_begin_millions_lb)
            kag = (1e6 * r.KAG_begin_millions_lb, 1e6 * r.KAG_end_millions_lb) if shear else (None, None)
            beams.append(Beam(n1, n2, k1, float(r.EI_end_lb_in2), *kag))
        else:
            springs.append(Spring(n1, n2, k1, "translational" if r.type == "TS" else "rotational"))
    return beams, springs


def lateral_structure(condition: str = "pad") -> Structure:
    """Lateral stick model of S66 Tables 4.3/4.4 (``"pad"``, ``"free"`` or ``"flight"``)."""
    nodes = node_table()
    m, inertia = _masses(nodes)
    if condition == "flight":
        m = {k: float(weight_to_mass(v)) for k, v in flight_masses(nodes).items()}
    beams, springs = _lateral_elements(condition)
    return Structure(
        name=f"{NAME} lateral {condition}", axis="lateral",
        nodes=tuple(Node(r.node, float(r.station_in)) for r in nodes.itertuples()),
        beams=tuple(beams), springs=tuple(springs), masses=m, inertias=inertia,
        grounded=(GROUND,), units=IN_LBF_S,
    )


def longitudinal_structure(condition: str = "pad") -> Structure:
    """Illustrative axial spring-mass model on the same nodes and masses."""
    nodes = node_table()
    m, _ = _masses(nodes)
    for slosh, host in SLOSH_ATTACHMENT.items():
        m[host] = m.get(host, 0.0) + m.pop(slosh)
    bars, springs = [], []
    for r in longitudinal_element_table().itertuples():
        if not _keep(r.n1, r.n2, condition):
            continue
        if r.type == "BAR":
            bars.append(AxialBar(r.n1, r.n2, float(r.ea1_lbf), float(r.ea2_lbf)))
        else:
            springs.append(Spring(r.n1, r.n2, float(r.k_lbf_per_in), "axial"))
    keep_nodes = tuple(Node(r.node, float(r.station_in)) for r in nodes.itertuples()
                       if r.node not in SLOSH_ATTACHMENT)
    return Structure(
        name=f"{NAME} longitudinal {condition}", axis="longitudinal", nodes=keep_nodes,
        bars=tuple(bars), springs=tuple(springs), masses=m, grounded=(GROUND,), units=IN_LBF_S,
    )


def _groups(axis: str) -> dict:
    if axis == "lateral":
        return dict(NODE_GROUPS)
    return {k: v for k, v in NODE_GROUPS.items() if "slosh" not in k}


@lru_cache(maxsize=None)
def build(axis: str, condition: str) -> ModalModel:
    """All-mode model (damping 0.01) for ``axis`` and ``condition``; cached.

    Built with one BLAS thread, so the cached modes are bitwise the same in every process
    whatever its ``OPENBLAS_NUM_THREADS`` (a campaign's client, its workers, a resumed run).
    """
    with blas_threads(1):
        return _build(axis, condition)


def _build(axis: str, condition: str) -> ModalModel:
    if axis == "lateral":
        structure = lateral_structure(condition)
        notes = ("S66 Tables 4.3/4.4 lateral model; pad mode 1 (launcher rocking) is ~0.41 Hz "
                 "vs 0.315 printed in Table 4.5: open discrepancy, not tuned.")
        if condition == "flight":
            notes = ("S66 Tables 4.3/4.4 lateral model, free-free, t = 60 s flight masses "
                     f"ASSUMED: Atlas propellant burned by {FLIGHT_BURN_FRACTION} (first "
                     "bending tuned to Table 5.1's 2.47 cps).")
        cond = "free" if condition == "flight" else condition  # flight: free-free
        model = modal_model_from_structure(structure, cond, 0.01, _groups(axis), notes)
        if condition == "flight":
            from dataclasses import replace
            model = replace(model, condition="flight")
        return model
    else:
        structure = longitudinal_structure(condition)
        notes = ("ILLUSTRATIVE longitudinal model: EA = 2 EI/R^2 (R = 60 in; spacecraft 30 in), "
                 "stiff gimbal/thrust ties, launcher 1.0e6 lbf/in; not from the report.")
    return modal_model_from_structure(structure, condition, 0.01, _groups(axis), notes)


def check_choice(axis: str, condition: str) -> None:
    """Raise :class:`InputError` for an unknown axis or condition."""
    if axis not in AXES:
        raise InputError(f"vehicle {NAME!r}: axis", f"one of {list(AXES)}", axis)
    if condition not in CONDITIONS:
        raise InputError(f"vehicle {NAME!r}: condition", f"one of {list(CONDITIONS)}", condition)
    if condition == "flight" and axis != "lateral":
        raise InputError(f"vehicle {NAME!r}: condition 'flight'", "axis 'lateral' (the flight "
                         "condition is lateral only)", axis)
