"""Launch release methods (S66 4.3.2, 4.5.2; digest M15, M17), chosen by an explicit registry.

``"free"``
    The vehicle sits on the launcher, which only pushes: no mechanism force is returned; the
    campaign's solver finds liftoff on the longitudinal model with a compression-only
    launcher spring. :func:`free_liftoff_time` estimates it (first time thrust >= weight).
``"instantaneous"``
    Held down until ``release_time = t_full + hold_time``; the launcher force vanishes as a
    step there (M15). No mechanism force: the campaign holds the launcher connection
    bilateral until ``clamp_until = release_time`` and then lets the clamp force go at
    once. ``motion_start`` = ``release``.
``"controlled"``
    The Fig. 4.13 net launcher force (S66 4.4.2.2, M17). With ``t0 = release_time``,
    ``t_m = t0 + motion_delay`` (motion start) and the axial force positive up on the
    vehicle::

        holddown  -P h(t)        h = 1 until t_m, then a linear bleed to residual_fraction
                                  at t0 + arm_disconnect, then 0
        aux arm   +F_aux         from the start ("initially all these forces are acting")
                                  until aux_arm_duration of motion, t_m + aux_arm_duration
        rise-off  +F_ro          likewise until t_m + riseoff_duration
        arm wt    -W_arm         until t0 + arm_weight_duration

    The pressure bleed starts at ``t0``, but the arms restrain the vehicle until the
    pressure drops below the restraining level at ``t_m`` ("the vehicle begins to move
    upward"): up to ``t_m`` the holddown is a clamp. The campaign therefore keeps the
    launcher connection bilateral until ``clamp_until = t_m`` and from there applies the
    clamp force the solver finds at that instant, ``F_r``, times ``holddown_shape = h(t)``
    (``mcloads.models.liftoff.solve_liftoff`` ``hold_release``): the launcher force is
    continuous at the release and the vehicle does not move before ``t_m``. The other
    parts (``other_force``: aux arm, rise-off, arm weight) are applied as given.

    ``P = thrust(t_m) - vehicle weight - W_arm + F_aux + F_ro`` (>= 0) is the static
    estimate of that clamp force (the tension that keeps a vehicle at steady thrust
    static); ``force`` is the whole composition with it, S66's approximation (the history
    applied to the free-free modes, exact for steady thrust). Timings and levels are random
    variables; defaults are the Fig. 4.13 timings (0.1 s, 0.102 s of motion, 0.164 s of
    motion, 0.6 s, 1.0 s). The linear bleed shape is [I].

``t_full`` is the first time every engine has reached ``full_thrust_fraction`` of its steady
thrust. An optional unsymmetric release splits the holddown into two arms at +/- ``arm``
along ``azimuth``; the second arm lets go ``delay`` later (``holddown_delayed``), which gives
the unsymmetric-release moment (M16) computed in :mod:`mcloads.inputs.forcing`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcloads.inputs.distributions import (Constant, Problems, check_keys, name_value,
                                          parse_distribution, subkey)
from mcloads.models.units import to_system


@dataclass(frozen=True)
class ReleaseHistory:
    """Launcher mechanism force on the vehicle over a case's time grid.

    Parameters
    ----------
    t : ndarray, shape (n_steps,)
        Time [s].
    force : ndarray, shape (..., n_steps)
        Whole axial launcher force on the vehicle with the static preload ``P``, positive
        up (+x) [force unit]: ``other_force - P holddown_shape`` (S66's approximation).
    events : dict
        Event name -> times [s], ndarray (n_cases,) (one entry per case of the batch).
    method : str
    holddown, holddown_delayed : ndarray, shape (..., n_steps)
        Fraction of the preload still held by the first / second holddown arm [-].
    preload : float or ndarray
        Static estimate P of the clamp (holddown) tension at ``clamp_until`` [force unit].
    other_force : ndarray, shape (..., n_steps) or None
        The launcher forces other than the holddown clamp (aux arm, rise-off, arm weight)
        [force unit]; ``force`` where None.
    holddown_shape : ndarray, shape (..., n_steps) or None
        Fraction of the clamp force at ``clamp_until`` the holddown keeps applying after it
        (1 at ``clamp_until``); None: the clamp force vanishes there at once.
    clamp_until : ndarray, shape (n_cases,) or None
        End of the bilateral launcher connection (the physical release of the vehicle)
        [s]; None for a free launch.
    """

    t: np.ndarray
    force: np.ndarray
    events: dict
    method: str
    holddown: np.ndarray
    holddown_delayed: np.ndarray
    preload: object = 0.0
    other_force: np.ndarray | None = None
    holddown_shape: np.ndarray | None = None
    clamp_until: np.ndarray | None = None

    @property
    def applied_force(self) -> np.ndarray:
        """The mechanism force applied as given when the clamp is solved for [force unit]."""
        return self.force if self.other_force is None else self.other_force


def free_liftoff_time(t, total_thrust, weight):
    """First time the total thrust reaches the weight, linearly interpolated [s].

    Parameters
    ----------
    t : ndarray, shape (n_steps,)
        Time [s].
    total_thrust : ndarray, shape (n_steps,)
        Sum of engine thrusts [force unit].
    weight : float
        Vehicle weight on the launcher [force unit].

    Returns
    -------
    float
        Liftoff estimate [s]; ``inf`` if thrust never reaches the weight.

    Notes
    -----
    S66 4.3.2: a free launch lifts off "when the thrust exceeds the weight". This is an
    estimate; the campaign's solver finds the actual liftoff with the launcher spring.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(total_thrust, dtype=float) - weight
    above = np.flatnonzero(f >= 0.0)
    if above.size == 0:
        return float("inf")
    k = above[0]
    if k == 0:
        return float(t[0])
    return float(t[k - 1] - f[k - 1] * (t[k] - t[k - 1]) / (f[k] - f[k - 1]))


def grid_step(t) -> float:
    """Step of a uniform time grid (0 for a single time: point values) [s]."""
    t = np.asarray(t, dtype=float).reshape(-1)
    return float(t[1] - t[0]) if t.size > 1 else 0.0


def step_window(t, t_on, t_off, dt=0.0):
    """1 on [t_on, t_off), else 0 [-] (broadcasts over batched times).

    ``dt > 0``: the exact average over each sample's cell ``[t - dt/2, t + dt/2]``, so a
    step between samples gets a fractional sample and the force, linear between samples
    (first-order hold), keeps the impulse of the step or pulse, even of a pulse shorter
    than ``dt``. Point values would move a step by up to ``dt`` and lose or inflate (by
    ``dt / duration``) a short pulse.
    """
    t = np.asarray(t, dtype=float)
    if dt <= 0:
        return ((t >= t_on) & (t < t_off)).astype(float)
    lo = np.maximum(t - 0.5 * dt, t_on)
    hi = np.minimum(t + 0.5 * dt, t_off)
    return np.clip((hi - lo) / dt, 0.0, 1.0)


def controlled_holddown_fraction(t, release_time, motion_delay, arm_disconnect, residual_fraction,
                                 dt=0.0):
    """Holddown fraction h(t): 1, linear bleed to ``residual_fraction``, then 0 [-].

    ``dt > 0``: exact cell averages (see :func:`step_window`).
    """
    t = np.asarray(t, dtype=float)
    t_m = release_time + motion_delay
    t_d = release_time + arm_disconnect
    if dt <= 0:
        x = np.clip((t - t_m) / (t_d - t_m), 0.0, 1.0)
        return np.where(t < t_d, 1.0 - (1.0 - residual_fraction) * x, 0.0)
    span = t_d - t_m

    def released(s):  # G(s): integral of 1 - h from -inf to s [s]
        bleed = (1.0 - residual_fraction) * np.clip(s - t_m, 0.0, span) ** 2 / (2.0 * span)
        return bleed + np.maximum(s - t_d, 0.0)  # 1 - h = 1 after the disconnect

    h = 1.0 - (released(t + 0.5 * dt) - released(t - 0.5 * dt)) / dt
    # exact values away from the kinks (no round-off from the differences)
    h = np.where(t + 0.5 * dt <= t_m, 1.0, np.where(t - 0.5 * dt >= t_d, 0.0, h))
    return np.clip(h, 0.0, 1.0)


def controlled_other_force(t, release_time, motion_delay, aux_arm_duration, riseoff_duration,
                           arm_weight_duration, aux_arm_force, riseoff_force, arm_weight, dt=0.0):
    """Fig. 4.13 launcher forces other than the holddown, +x up [force unit].

    Aux-arm and rise-off forces act from the start ("initially, all these forces are
    acting", S66 4.4.2.2) until ``aux_arm_duration`` / ``riseoff_duration`` of motion;
    the launcher-arm weight until ``release_time + arm_weight_duration``. ``dt > 0``: cell
    averages (:func:`step_window`).
    """
    t_m = release_time + motion_delay
    return (aux_arm_force * step_window(t, -np.inf, t_m + aux_arm_duration, dt)
            + riseoff_force * step_window(t, -np.inf, t_m + riseoff_duration, dt)
            - arm_weight * step_window(t, -np.inf, release_time + arm_weight_duration, dt))


def controlled_release_force(t, release_time, preload, holddown, motion_delay, aux_arm_duration,
                             riseoff_duration, arm_weight_duration, aux_arm_force, riseoff_force,
                             arm_weight, dt=0.0):
    """Fig. 4.13 composition of the launcher force on the vehicle, +x up [force unit].

    ``holddown`` is the mean holding fraction of the arms (h of
    :func:`controlled_holddown_fraction`); times [s] relative to ``release_time`` as in M17.
    With ``preload`` the clamp tension at motion start the net force is constant until
    motion start (the vehicle held static at steady thrust).
    """
    return (-preload * holddown
            + controlled_other_force(t, release_time, motion_delay, aux_arm_duration,
                                     riseoff_duration, arm_weight_duration, aux_arm_force,
                                     riseoff_force, arm_weight, dt))


def _preload(t, total_thrust, at_time, weight, other=0.0):
    """Static clamp tension at ``at_time``: thrust - weight + other launcher forces, >= 0,
    per case [force unit] (``other``: the other launcher forces there, +up)."""
    if weight is None:
        raise ValueError("vehicle_weight must be set on the LiftoffSpec (the campaign fills it "
                         "from the model) for holddown releases")
    tt = np.atleast_2d(total_thrust)
    rt = np.broadcast_to(np.asarray(at_time, dtype=float).reshape(-1), (tt.shape[0],))
    thrust_at = np.array([np.interp(r, t, row) for r, row in zip(rt, tt)])
    other = np.broadcast_to(np.asarray(other, dtype=float).reshape(-1), (tt.shape[0],))
    return np.maximum(thrust_at - weight + other, 0.0)


# Registry of release methods -----------------------------------------------------------
@dataclass(frozen=True)
class FreeRelease:
    """Free launch: no mechanism force."""

    name = "free"
    KEYS = frozenset()
    params: dict = field(default_factory=dict)

    def realize(self, t, values, total_thrust, weight, t_full, unsym_delay=0.0):
        zeros = np.zeros(np.shape(np.atleast_2d(total_thrust)))
        ev = {}
        if weight is not None:
            ev["liftoff_estimate"] = np.array(
                [free_liftoff_time(t, row, weight) for row in np.atleast_2d(total_thrust)])
        return ReleaseHistory(t, zeros, ev, self.name, zeros, zeros, np.zeros(zeros.shape[0]),
                              other_force=zeros)


@dataclass(frozen=True)
class InstantaneousRelease:
    """Held down, released as a step at ``t_full + hold_time``."""

    name = "instantaneous"
    KEYS = frozenset({"hold_time"})
    params: dict = field(default_factory=dict)

    def realize(self, t, values, total_thrust, weight, t_full, unsym_delay=0.0):
        t_rel = t_full + values["hold_time"]
        rel = np.asarray(t_rel).reshape(-1, 1)
        dt = grid_step(t)
        h_a = step_window(t, -np.inf, rel, dt)
        h_b = step_window(t, -np.inf, rel + np.asarray(unsym_delay).reshape(-1, 1), dt)
        p = _preload(t, total_thrust, rel[:, 0], weight)
        zero = np.zeros_like(h_a)
        ev = {"release": rel[:, 0], "motion_start": rel[:, 0],
              "full_thrust": np.asarray(t_full, dtype=float).reshape(-1)}
        return ReleaseHistory(t, zero, ev, self.name, h_a, h_b, p, other_force=zero,
                              holddown_shape=None, clamp_until=rel[:, 0])


@dataclass(frozen=True)
class ControlledRelease:
    """Held down, then the Fig. 4.13 release-force history (M17).

    The holddown is a clamp until motion start (``clamp_until``; the campaign keeps the
    launcher connection bilateral until then); from there it keeps ``holddown_shape`` times
    the clamp force it had at that instant. ``other_force`` (aux arm, rise-off, arm
    weight) acts as given; ``force`` is the whole composition with the static preload.
    """

    name = "controlled"
    KEYS = frozenset({"hold_time", "motion_delay", "aux_arm_duration", "riseoff_duration",
                      "arm_disconnect", "arm_weight_duration", "aux_arm_force", "riseoff_force",
                      "arm_weight", "residual_fraction"})
    params: dict = field(default_factory=dict)

    def realize(self, t, values, total_thrust, weight, t_full, unsym_delay=0.0):
        v = {k: np.asarray(x, dtype=float).reshape(-1, 1) for k, x in values.items()}
        rel = np.asarray(t_full, dtype=float).reshape(-1, 1) + v["hold_time"]
        d = np.asarray(unsym_delay, dtype=float).reshape(-1, 1)
        dt = grid_step(t)  # cell averages: steps and short pulses keep their impulse
        h_a = controlled_holddown_fraction(t, rel, v["motion_delay"], v["arm_disconnect"],
                                           v["residual_fraction"], dt)
        h_b = controlled_holddown_fraction(t, rel + d, v["motion_delay"], v["arm_disconnect"],
                                           v["residual_fraction"], dt)
        t_m = rel + v["motion_delay"]
        other = controlled_other_force(
            t, rel, v["motion_delay"], v["aux_arm_duration"], v["riseoff_duration"],
            v["arm_weight_duration"], v["aux_arm_force"], v["riseoff_force"], v["arm_weight"],
            dt)
        # the other launcher forces acting at motion start (aux arm, rise-off, arm weight)
        other_at = controlled_other_force(
            t_m, rel, v["motion_delay"], v["aux_arm_duration"], v["riseoff_duration"],
            v["arm_weight_duration"], v["aux_arm_force"], v["riseoff_force"],
            v["arm_weight"])[:, 0]
        p = _preload(t, total_thrust, t_m[:, 0], weight, other_at).reshape(-1, 1)
        shape = 0.5 * (h_a + h_b)
        force = other - p * shape
        ev = {"full_thrust": np.asarray(t_full).reshape(-1), "release": rel[:, 0],
              "motion_start": t_m[:, 0],
              "aux_arm_off": (t_m + v["aux_arm_duration"])[:, 0],
              "riseoff_off": (t_m + v["riseoff_duration"])[:, 0],
              "arm_disconnect": (rel + v["arm_disconnect"])[:, 0],
              "arm_weight_off": (rel + v["arm_weight_duration"])[:, 0]}
        return ReleaseHistory(t, force, ev, self.name, h_a, h_b, p[:, 0],
                              other_force=np.broadcast_to(other, force.shape).copy(),
                              holddown_shape=shape, clamp_until=t_m[:, 0])


RELEASE_METHODS = {"free": FreeRelease, "instantaneous": InstantaneousRelease,
                   "controlled": ControlledRelease}
"""Release method registry keyed by the config's ``[release] method`` string."""

# parameter -> (dimension, default or None when required)
RELEASE_PARAMETERS = {
    "hold_time": ("time", None),
    "motion_delay": ("time", ("s", 0.1)),
    "aux_arm_duration": ("time", ("s", 0.102)),
    "riseoff_duration": ("time", ("s", 0.164)),
    "arm_disconnect": ("time", ("s", 0.6)),
    "arm_weight_duration": ("time", ("s", 1.0)),
    "aux_arm_force": ("force", None),
    "riseoff_force": ("force", None),
    "arm_weight": ("force", None),
    "residual_fraction": ("dimensionless", None),
}
"""Release random variables: (dimension, default (unit, value) from Fig. 4.13 or None)."""


def parse_release_method(table: dict, where: str, system, problems: Problems):
    """Build the release method object of ``table["method"]`` with its parameter table."""
    method = name_value(table, "method", sorted(RELEASE_METHODS), where, problems)
    if method is None:
        return None
    cls = RELEASE_METHODS[method]
    params = {}
    for key in sorted(cls.KEYS):
        dim, default = RELEASE_PARAMETERS[key]
        if key not in table:
            if default is None:
                problems.add(f"{where} {key}", f"a random variable ({dim}) for method {method!r}",
                             None, detail="missing key")
                continue
            params[key] = Constant(default[1] * to_system(default[0], system, dim),
                                   system.label(dim))
            continue
        d = problems.capture(parse_distribution, table[key], subkey(where, key), system, dim)
        if d is not None:
            params[key] = d
    return cls(params)


def release_keys(method_name) -> frozenset:
    """Config keys of ``[release]`` specific to a method (empty if unknown)."""
    cls = RELEASE_METHODS.get(method_name) if isinstance(method_name, str) else None
    return cls.KEYS if cls is not None else frozenset()


__all__ = ["ReleaseHistory", "free_liftoff_time", "controlled_release_force",
           "controlled_other_force", "grid_step",
           "controlled_holddown_fraction", "step_window", "RELEASE_METHODS", "FreeRelease",
           "InstantaneousRelease", "ControlledRelease", "parse_release_method", "check_keys"]
