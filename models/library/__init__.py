"""Vehicle library: the embedded vehicles, each a vehicle folder (docs/vehicle.md) shipped
as package data, and the door to vehicles on disk.

Every function takes a library name (a folder here holding a ``vehicle.toml``) or a path to
a ``vehicle.toml`` or to a folder containing one.

>>> from mcloads.models.library import list_vehicles, load_vehicle, vehicle_info
>>> model = load_vehicle("atlas-centaur-surveyor", axis="lateral", condition="pad", n_modes=15)
>>> model = load_vehicle("my-vehicle/vehicle.toml", axis="longitudinal", condition="free")
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

from ..errors import InputError
from ..modal_model import ModalModel
from ..vehicle import Vehicle, VehicleInfo, file_digest, read_vehicle

_HERE = Path(__file__).resolve().parent
_CACHE: dict = {}  # resolved vehicle.toml -> (Vehicle, file stamps); re-read on a new digest
_LOCK = threading.Lock()


def list_vehicles() -> list[str]:
    """Names of the library vehicles (the folders here that hold a ``vehicle.toml``)."""
    return sorted(p.parent.name for p in _HERE.glob("*/vehicle.toml"))


def is_vehicle_path(s) -> bool:
    """True when ``s`` names a file rather than a library vehicle: a path object, or a
    string ending in ``.toml`` or containing a path separator."""
    if isinstance(s, os.PathLike):
        return True
    if not isinstance(s, str):
        return False
    seps = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    return s.endswith(".toml") or any(c in s for c in seps)


def vehicle_file(path, base_dir=None) -> Path:
    """The absolute path of the ``vehicle.toml`` that ``path`` names: ``~`` expanded, a
    relative path taken from ``base_dir`` (default: the working folder), a folder meaning
    its ``vehicle.toml``. Not checked for existence."""
    path = Path(path).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if path.is_dir():
        path = path / "vehicle.toml"
    return path.resolve()


def _resolve(name_or_path) -> tuple[Path, str | None]:
    """(vehicle.toml path, library source label or None)."""
    if is_vehicle_path(name_or_path):
        return vehicle_file(name_or_path), None
    if name_or_path not in list_vehicles():
        raise InputError("vehicle library: name", f"one of {list_vehicles()}", name_or_path)
    return _HERE / name_or_path / "vehicle.toml", f"library:{name_or_path}"


def get_vehicle(name_or_path) -> Vehicle:
    """The :class:`~mcloads.models.vehicle.Vehicle` of a library name or a path.

    Cached per resolved path and digest: a vehicle whose files changed on disk is read
    again; an unchanged one keeps its cached models. Its files are hashed again only when
    their size or modification time changed (every call of a validation pass asks).
    """
    path, source = _resolve(name_or_path)
    key = (path.resolve(), source)
    with _LOCK:
        cached, stamp = _CACHE.get(key, (None, None))
    if cached is not None:
        try:
            now = _stamp(cached.files)
            if now == stamp or file_digest(cached.files, cached.path.parent) == cached.digest:
                with _LOCK:
                    _CACHE[key] = (cached, now)
                return cached
        except OSError:
            pass
    vehicle = read_vehicle(path, source=source)
    try:
        stamp = _stamp(vehicle.files)
    except OSError:
        stamp = None
    with _LOCK:
        _CACHE[key] = (vehicle, stamp)
    return vehicle


def _stamp(paths) -> tuple:
    """(size, modification time [ns], inode) of each file: unchanged files keep theirs."""
    out = []
    for p in paths:
        st = os.stat(p)
        out.append((st.st_size, st.st_mtime_ns, st.st_ino))
    return tuple(out)


def vehicle_info(name_or_path) -> VehicleInfo:
    """Node roles and metadata (:class:`~mcloads.models.vehicle.VehicleInfo`)."""
    return get_vehicle(name_or_path).info


def load_vehicle(name_or_path, axis: str = "lateral", condition: str = "pad", n_modes: int | None = None,
                 damping=0.01) -> ModalModel:
    """Build a vehicle's modal model.

    Parameters
    ----------
    name_or_path : str or Path
        One of :func:`list_vehicles`, or a ``vehicle.toml`` (or its folder).
    axis : {"lateral", "longitudinal"}
    condition : str
        ``"pad"`` (on the launcher, fixed), ``"free"`` (free-free), or a condition of the
        vehicle's ``[conditions]`` (the embedded vehicle's ``"flight"``: free-free with the
        t = 60 s masses, lateral only).
    n_modes : int, optional
        Keep the first ``n_modes`` modes (rigid ones first); ``flex_f`` stays exact.
        Default: all modes.
    damping : float or array_like
        Fraction of critical damping, scalar or one per kept mode [-].

    Returns
    -------
    ModalModel
    """
    model = get_vehicle(name_or_path).model(axis, condition)
    if n_modes is not None:
        model = model.truncate(n_modes)
    return model.with_damping(damping)


__all__ = ["vehicle_file", "get_vehicle", "is_vehicle_path", "list_vehicles", "load_vehicle", "vehicle_info"]
