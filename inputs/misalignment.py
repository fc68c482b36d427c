"""Thrust misalignment, differential-thrust moments and their generalized forces (S66 4.3.3).

Axes and signs: x is the vehicle axis (up, thrust direction), y the pitch-plane lateral axis,
z the yaw-plane lateral axis, right-handed. The pitch plane is x-y; its moment DOF is ``rz``
(rotation about z). The yaw plane is x-z; its moment DOF is ``ry``. An engine (or launcher arm)
at lateral arm ``a`` and azimuth ``theta`` (measured from +y toward +z) sits at
``y = a cos(theta)``, ``z = a sin(theta)``; an axial force ``F_x`` there gives the moments
``r x F``: ``M_z = -y F_x`` and ``M_y = +z F_x``. Torsion (``rx``) from lateral forces is
neglected.

Misalignment models (per engine)
--------------------------------
``"rayleigh"``: angle ``delta`` (e.g. a Rayleigh magnitude) and azimuth ``psi`` (e.g. uniform
0-360 deg): thrust direction ``(cos delta, sin delta cos psi, sin delta sin psi)``.
``"components"``: independent pitch and yaw angles ``(d_p, d_y)``: lateral direction
components ``(sin d_p, sin d_y)``, axial ``sqrt(1 - sin^2 d_p - sin^2 d_y)``.
``"none"``: aligned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcloads.inputs.distributions import (Problems, check_keys, name_value, parse_distribution,
                                          subkey)

MISALIGNMENT_MODELS = {"none": (), "rayleigh": ("magnitude", "azimuth"),
                       "components": ("pitch", "yaw")}
"""Misalignment model registry: model name -> its random angle parameters."""


@dataclass(frozen=True)
class MisalignmentSpec:
    """Per-engine misalignment: ``model`` and its angle random variables [rad]."""

    model: str = "none"
    params: dict = field(default_factory=dict)


def parse_misalignment(table, where: str, system, problems: Problems) -> MisalignmentSpec:
    """Validate ``[engines.NAME.misalignment]`` (``model`` plus its angle variables)."""
    if table is None:
        return MisalignmentSpec()
    if not isinstance(table, dict):
        problems.add(where, "a table with model = 'none' | 'rayleigh' | 'components'", table)
        return MisalignmentSpec()
    model = name_value(table, "model", sorted(MISALIGNMENT_MODELS), where, problems,
                       missing_detail=None)
    if model is None:
        return MisalignmentSpec()
    names = MISALIGNMENT_MODELS[model]
    check_keys(table, {"model", *names}, where, problems, required=names)
    params = {}
    for n in names:
        if n in table:
            d = problems.capture(parse_distribution, table[n], subkey(where, n), system, "angle")
            if d is not None:
                params[n] = d
    return MisalignmentSpec(model, params)


def misalignment_direction(model: str, values: dict):
    """Thrust direction cosines ``(c_x, s_y, s_z)`` of one engine [-].

    Parameters
    ----------
    model : str
        ``"none"``, ``"rayleigh"`` or ``"components"``.
    values : dict
        Sampled angles [rad]: ``magnitude``/``azimuth`` or ``pitch``/``yaw`` (floats or arrays).
    """
    if model == "none":
        return 1.0, 0.0, 0.0
    if model == "rayleigh":
        d, psi = np.asarray(values["magnitude"]), np.asarray(values["azimuth"])
        return np.cos(d), np.sin(d) * np.cos(psi), np.sin(d) * np.sin(psi)
    s_y, s_z = np.sin(values["pitch"]), np.sin(values["yaw"])
    return np.sqrt(1.0 - s_y**2 - s_z**2), s_y, s_z


def engine_position(arm, azimuth):
    """Lateral position ``(y, z)`` of a point at ``arm`` [length] and ``azimuth`` [rad]."""
    return arm * np.cos(azimuth), arm * np.sin(azimuth)


def axial_force_moments(axial_force, y, z):
    """Pitch (``rz``) and yaw (``ry``) moments of an axial force at (y, z) [moment unit].

    ``M_z = -y F_x``, ``M_y = z F_x`` (r x F); sum over engines for differential thrust.
    """
    f = np.asarray(axial_force)
    return -y * f, z * f


def generalized_force_misalignment(phi_gimbal, lateral_thrust):
    """Generalized force of a lateral thrust component, Q_n(t) = phi_E,n F(t).

    Parameters
    ----------
    phi_gimbal : ndarray, shape (n_modes,)
        Modal lateral displacement at the thrust application point [-].
    lateral_thrust : ndarray, shape (..., n_steps)
        Lateral component of the thrust vector [force unit].

    Returns
    -------
    ndarray, shape (..., n_modes, n_steps) [force unit]

    Notes
    -----
    Seed 000 (S66), Sec. 4.3.3; digest M16.
    """
    phi = np.asarray(phi_gimbal, dtype=float)
    return phi[:, None] * np.asarray(lateral_thrust)[..., None, :]


def generalized_force_moment(sigma_engine, moment):
    """Generalized force of an applied moment, Q_n(t) = sigma_E,n M(t).

    Parameters
    ----------
    sigma_engine : ndarray, shape (n_modes,)
        Modal slope at the moment application point [rad per unit modal coordinate].
    moment : ndarray, shape (..., n_steps)
        Differential-thrust or unsymmetric-release moment [moment unit].

    Returns
    -------
    ndarray, shape (..., n_modes, n_steps) [moment unit]

    Notes
    -----
    Seed 000 (S66), Sec. 4.3.3; digest M16.
    """
    sigma = np.asarray(sigma_engine, dtype=float)
    return sigma[:, None] * np.asarray(moment)[..., None, :]
