"""Engine thrust buildup and shutdown decay: a parametric family and measured test curves.

Parametric buildup (S66 4.3.1, Fig. 4.10 shapes; the family itself is [I])
-------------------------------------------------------------------------
With ``tau = t - t_ign`` (``t_ign`` = start signal + ignition delay), rise time ``t_r``,
steady thrust ``T_ss``, peak overshoot ``p`` (fraction of ``T_ss``), overshoot frequency
``f`` [Hz] and damping ratio ``zeta`` (0 <= zeta < 1)::

    r(tau) = 0                          tau < 0
           = (1 - cos(pi tau / t_r)) / 2 0 <= tau < t_r        (cosine ramp)
           = 1                          tau >= t_r
    o(s)   = exp(-zeta w s) sin(w_d s) / A   for s = tau - t_r >= 0, else 0
    T(t)   = T_ss [ r(tau) + p o(tau - t_r) ]

with ``w = 2 pi f``, ``w_d = w sqrt(1 - zeta^2)`` and ``A`` the first peak of
``exp(-zeta w s) sin(w_d s)``, so the first thrust peak is exactly ``T_ss (1 + p)``.
T is continuous; its slope jumps at the end of the ramp when ``p > 0``.

Parametric shutdown decay ([I])
-------------------------------
From ``T_0`` at ``t_off`` (shutdown signal + delay), fall time ``t_f``::

    T(t) = T_0 (1 - r(tau)) (1 + p o(tau))      tau = t - t_off

a ramp-down carrying a chamber-pressure oscillation proportional to the remaining thrust
(non-negative for p <= 1). On the pad apply ``T_0 - T(t)`` to the fixed model from rest
(:func:`pad_shutdown_force`, S66 4.3.1 / digest M13); in flight apply ``T(t)`` itself.

Measured curves
---------------
CSV files with a header naming columns and units (``time_s,thrust_lbf`` or
``time [s],thrust [kN]``); ``#`` lines before the header are comments. Read with
:func:`read_thrust_curve`; a folder of them is a :class:`ThrustLibrary`. Curve time 0 is
the engine's start signal; a curve may be scaled in time and amplitude. The package ships
synthetic curves made by :func:`write_synthetic_library` (``python -m
mcloads.inputs.thrust OUT_DIR``): they are *not* test data.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcloads.models.errors import InputError
from mcloads.models.units import IN_LBF_S, UnitSystem, to_system
from mcloads.inputs.distributions import Problems, unit_factor
from mcloads.inputs.winds import read_text_file

DATA_DIR = Path(__file__).parent / "data" / "thrust_curves"


# Parametric family ---------------------------------------------------------------------
def cosine_ramp(tau, duration):
    """Smooth 0 -> 1 ramp ``(1 - cos(pi tau / duration)) / 2`` on [0, duration] [-]."""
    tau = np.asarray(tau, dtype=float)
    duration = np.asarray(duration, dtype=float)
    x = np.clip(tau / duration, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def overshoot_oscillation(s, frequency, damping):
    """Decaying oscillation normalised to a first peak of 1, zero for s < 0 [-].

    ``exp(-zeta w s) sin(w_d s) / A`` with ``A = sqrt(1 - zeta^2) exp(-zeta w s_p)``,
    ``s_p = atan(sqrt(1 - zeta^2) / zeta) / w_d`` the time of the first peak.
    """
    s = np.asarray(s, dtype=float)
    zeta = np.asarray(damping, dtype=float)
    w = 2.0 * np.pi * np.asarray(frequency, dtype=float)
    root = np.sqrt(1.0 - zeta**2)
    wd = w * root
    s_peak = np.arctan2(root, zeta) / wd
    amp = root * np.exp(-zeta * w * s_peak)
    sp = np.maximum(s, 0.0)
    return np.where(s >= 0.0, np.exp(-zeta * w * sp) * np.sin(wd * sp) / amp, 0.0)


def parametric_buildup(t, ignition_time, rise_time, steady_thrust, overshoot=0.0,
                       frequency=10.0, damping=0.3):
    """Thrust buildup of the parametric family (module docstring) [force unit].

    Parameters
    ----------
    t : ndarray, shape (n_steps,)
        Time [s].
    ignition_time : float or ndarray (..., 1)
        Time thrust starts rising: start signal + ignition delay [s].
    rise_time : float or ndarray
        Duration of the cosine ramp [s].
    steady_thrust : float or ndarray
        Steady thrust [force unit].
    overshoot : float or ndarray
        First peak above steady, as a fraction of steady thrust [-].
    frequency : float or ndarray
        Overshoot oscillation frequency [Hz].
    damping : float or ndarray
        Overshoot damping ratio, 0 <= zeta < 1 [-].

    Returns
    -------
    ndarray, broadcast of the parameters against t [force unit]
    """
    tau = np.asarray(t, dtype=float) - ignition_time
    shape = cosine_ramp(tau, rise_time) + overshoot * overshoot_oscillation(
        tau - rise_time, frequency, damping)
    return steady_thrust * shape


def parametric_decay(t, shutdown_time, fall_time, initial_thrust, overshoot=0.0,
                     frequency=70.0, damping=0.1):
    """Thrust decay ``T_0 (1 - r) (1 + p o)`` from ``shutdown_time`` [force unit].

    Parameters as :func:`parametric_buildup`, with ``fall_time`` [s] the ramp-down
    duration and ``initial_thrust`` T_0 [force unit]; ``overshoot`` <= 1 keeps T >= 0.
    """
    tau = np.asarray(t, dtype=float) - shutdown_time
    return initial_thrust * (1.0 - cosine_ramp(tau, fall_time)) * (
        1.0 + overshoot * overshoot_oscillation(tau, frequency, damping))


def pad_shutdown_force(decay_thrust, initial_thrust):
    """Forcing for a shutdown on the pad from rest, ``T_0 - T(t)`` (S66 Fig. 4.3, M13)."""
    return initial_thrust - np.asarray(decay_thrust)


def full_thrust_time(t, thrust, steady_thrust, fraction=0.95):
    """First grid time the thrust reaches ``fraction`` of steady (``inf`` if never) [s]."""
    reached = np.asarray(thrust) >= fraction * np.asarray(steady_thrust)[..., None]
    first = np.argmax(reached, axis=-1)
    return np.where(reached.any(axis=-1), np.asarray(t)[first], np.inf)


# Measured curves -----------------------------------------------------------------------
@dataclass(frozen=True)
class ThrustCurve:
    """A thrust time history on its own time base (start signal at t = 0).

    Parameters
    ----------
    name : str
    time : ndarray
        Strictly increasing times [s].
    thrust : ndarray
        Thrust >= 0 [system force unit].
    source : str
        File it came from.
    """

    name: str
    time: np.ndarray
    thrust: np.ndarray
    source: str = ""

    @property
    def final_thrust(self) -> float:
        """Last value of the curve: the steady thrust of a buildup [force unit]."""
        return float(self.thrust[-1])

    def evaluate(self, t, start=0.0, time_scale=1.0, amplitude_scale=1.0):
        """Thrust at times ``t`` [force]: ``a T_c((t - start) / s)``, held at both ends.

        Before the curve's first time the first value is held (0 for a buildup), after its
        last time the last value.
        """
        tau = (np.asarray(t, dtype=float) - start) / time_scale
        return amplitude_scale * np.interp(tau, self.time, self.thrust)


_HEADER = re.compile(r"^\s*(?P<name>[A-Za-z]+)\s*(?:\[(?P<u1>[^\]]+)\]|_(?P<u2>\S+))\s*$")


def _parse_header(line: str, where: str):
    """Return (time factor to s, force unit) from a header line; InputError if malformed."""
    expected = ("a header 'time_s,thrust_lbf' or 'time [s],thrust [kN]' naming the two "
                "columns and their units")
    cells = [c.strip() for c in line.split(",")]
    if len(cells) != 2:
        raise InputError(where, expected, line.strip())
    units = []
    for cell, col in zip(cells, ("time", "thrust")):
        m = _HEADER.match(cell)
        if m is None or m["name"].lower() != col:
            raise InputError(where, expected, line.strip())
        units.append((m["u1"] or m["u2"]).strip())
    return units


def read_thrust_curve(path, system: UnitSystem = IN_LBF_S, name: str | None = None) -> ThrustCurve:
    """Read and validate a measured (or synthetic) thrust curve CSV.

    Parameters
    ----------
    path : str or Path
        CSV: optional ``#`` comment lines, a unit header, then ``time,thrust`` rows.
    system : UnitSystem
        Target unit system (time in its time unit, thrust in its force unit).
    name : str, optional
        Curve name; default the file stem.

    Returns
    -------
    ThrustCurve

    Raises
    ------
    InputError / InputErrors
        Naming the file and line: missing unit header, unknown units, a row without two
        numbers, NaN, unsorted or repeated times, negative thrust, fewer than 2 rows.
    """
    path = Path(path)
    fname = str(path)  # messages name the full path: a library folder holds many curves
    lines = read_text_file(path, "thrust-curve CSV file").splitlines()
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        k += 1
    if k == len(lines):
        raise InputError(f"{fname}", "a unit header and data rows", "an empty file")
    hdr_where = f"{fname} line {k + 1}"
    t_unit, f_unit = _parse_header(lines[k], hdr_where)
    p = Problems()
    ft = p.capture(unit_factor, t_unit, "time", system, hdr_where)
    ff = p.capture(unit_factor, f_unit, "force", system, hdr_where)
    p.raise_if_any()
    times, thrusts = [], []
    prev_t, prev_line = -math.inf, None
    for j in range(k + 1, len(lines)):
        line = lines[j]
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{fname} line {j + 1}"
        cells = line.split(",")
        try:
            tv, fv = (float(c) for c in cells) if len(cells) == 2 else (None, None)
        except ValueError:
            tv = None
        if tv is None:
            p.add(where, "two numbers 'time,thrust'", line.strip())
            continue
        if not (math.isfinite(tv) and math.isfinite(fv)):
            p.add(where, "finite numbers (no NaN or inf)", line.strip())
            continue
        if tv <= prev_t:
            what = "repeated" if tv == prev_t else "unsorted"
            p.add(f"{where}: column 1 (time)", f"a time greater than {prev_t!r} on line "
                  f"{prev_line}", tv, detail=f"{what} time; times must increase strictly")
        if fv < 0:
            p.add(f"{where}: column 2 (thrust)", "thrust >= 0", fv)
        times.append(tv)
        thrusts.append(fv)
        prev_t, prev_line = max(prev_t, tv), j + 1
    if not p.errors and len(times) < 2:
        p.add(hdr_where, "a unit header and at least 2 data rows", len(times),
              detail="header only" if not times else None)
    p.raise_if_any()
    return ThrustCurve(name or path.stem, np.array(times) * ft, np.array(thrusts) * ff, str(path))


@dataclass(frozen=True)
class ThrustLibrary:
    """Named thrust curves (e.g. every ``*.csv`` of a folder, name = file stem)."""

    curves: dict
    source: str = ""
    files: tuple = ()  # the CSV files read (full paths), for the campaign identity

    def __getitem__(self, name: str) -> ThrustCurve:
        return self.curves[name]

    def __contains__(self, name) -> bool:
        return name in self.curves

    @property
    def names(self) -> tuple:
        return tuple(sorted(self.curves))


def load_library(directory, system: UnitSystem = IN_LBF_S) -> ThrustLibrary:
    """Read every ``*.csv`` in ``directory`` as a curve named by its file stem."""
    directory = Path(directory)
    expected = "a folder holding thrust-curve *.csv files"
    if not directory.exists():
        raise InputError(str(directory), expected, None, detail="the folder does not exist")
    if not directory.is_dir():
        raise InputError(str(directory), expected, None, detail="a file, not a folder")
    files = sorted(directory.glob("*.csv"))
    if not files:
        raise InputError(str(directory), expected, None, detail="no *.csv file in it")
    p = Problems()
    curves = {}
    for f in files:
        c = p.capture(read_thrust_curve, f, system)
        if c is not None:
            curves[c.name] = c
    p.raise_if_any()
    return ThrustLibrary(curves, str(directory), tuple(str(f) for f in files))


def default_library(system: UnitSystem = IN_LBF_S) -> ThrustLibrary:
    """The shipped synthetic Atlas-like library (``inputs/data/thrust_curves``)."""
    return load_library(DATA_DIR, system)


# Synthetic library ---------------------------------------------------------------------
SYNTHETIC_CURVES = {
    # name: (ignition delay [s], rise time [s], steady [lbf], overshoot [-], f [Hz], zeta [-])
    "booster_a": (0.050, 0.30, 165_000.0, 0.060, 9.0, 0.30),
    "booster_b": (0.060, 0.35, 164_000.0, 0.045, 8.0, 0.35),
    "booster_c": (0.045, 0.40, 166_500.0, 0.080, 10.0, 0.25),
    "booster_d": (0.070, 0.45, 165_500.0, 0.030, 7.0, 0.40),
    "sustainer_a": (0.040, 0.35, 57_000.0, 0.050, 12.0, 0.30),
    "sustainer_b": (0.055, 0.40, 56_500.0, 0.070, 11.0, 0.25),
    "sustainer_c": (0.050, 0.45, 57_500.0, 0.040, 13.0, 0.35),
    "sustainer_d": (0.065, 0.50, 57_200.0, 0.060, 10.0, 0.30),
}
"""Parameters of the shipped synthetic curves: Atlas-like levels (2 x 165,000 lbf boosters,
57,000 lbf sustainer: public figures, atlas-centaur-surveyor README) and 0.3-0.5 s buildups
like S66 Fig. 4.10. Illustrative only; not engine test data."""


def write_synthetic_library(out_dir, dt=0.005, duration=1.5) -> list:
    """Write the :data:`SYNTHETIC_CURVES` as ``time_s,thrust_lbf`` CSVs; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 10)
    paths = []
    for name, (delay, rise, steady, p, f, z) in SYNTHETIC_CURVES.items():
        thrust = parametric_buildup(t, delay, rise, steady, p, f, z)
        path = out_dir / f"{name}.csv"
        with open(path, "w") as fh:
            fh.write(f"# SYNTHETIC curve '{name}' from mcloads.inputs.thrust.parametric_buildup:\n"
                     f"# ignition_delay={delay} s, rise_time={rise} s, steady={steady} lbf, "
                     f"overshoot={p}, frequency={f} Hz, damping={z}. Not test data.\n")
            fh.write("time_s,thrust_lbf\n")
            for ti, fi in zip(t, thrust):
                fh.write(f"{ti:.4f},{fi:.1f}\n")
        paths.append(path)
    return paths


if __name__ == "__main__":  # pragma: no cover
    write_synthetic_library(sys.argv[1] if len(sys.argv) > 1 else DATA_DIR)
