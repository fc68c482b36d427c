"""What an event is: the one declaration the config, the runner, the CLI and the report use.

An *event* (``[campaign] event``: liftoff, flight winds, pad ground winds, engine
shutdown) is one :class:`Event` value exported by one module of
:mod:`mcloads.campaign.events`, built from callables. Everything that differs between
events lives there; the config reads its input sections and model needs from it, the
runner builds its batch context with it, the CLI runs its directory products after the
statistics, and the report reads the labels it wrote into the campaign record. Nothing
outside ``campaign/events/`` names an event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass(frozen=True)
class EventItems:
    """The output items one event's model produces (what ``[outputs]`` may name).

    Attributes
    ----------
    event : str
        The event's name.
    monitorable : tuple of str
        The names ``[outputs] monitor`` may list, in model order.
    pattern : str
        How the names are made, for messages.
    derived : tuple of str
        Items computed from others and recorded whatever ``monitor`` says (liftoff: the
        interface resultants, equivalent axial loads, directional peaks and load factors of
        ``[outputs] interfaces``); ``monitor`` may list them.
    recorded_note : str
        What "the items the campaign records" are, for messages (``"the monitored items
        and their parts"``).
    """

    event: str
    monitorable: tuple
    pattern: str
    _bases: dict = field(repr=False)      # monitorable name -> (axis key, base name)
    _expand: object = field(repr=False)   # (selected {(axis, base)}, recovery) -> item names
    _required: frozenset = field(default=frozenset(), repr=False)  # always recovered bases
    derived: tuple = ()
    recorded_note: str = "the monitored items and their parts"

    def recorded(self, monitor: tuple, recovery: str = "acceleration") -> tuple:
        """Every item a campaign monitoring ``monitor`` records (totals and their parts,
        the interface outputs' component items and the derived interface items)."""
        if tuple(monitor) == ("all",):
            selected = set(self._bases.values())
        else:
            selected = {self._bases[m] for m in monitor if m in self._bases}
        return tuple(self._expand(selected | self._required, recovery)) + self.derived


@dataclass(frozen=True)
class Product:
    """A directory-level product an event adds after the statistics (flight winds: the
    T96 App. A load combination).

    ``write(out_dir) -> Path`` writes it (atomically) from the campaign directory's files
    and returns the path; ``label`` names it in the CLI's output.
    """

    name: str
    label: str
    write: Callable


@dataclass(frozen=True)
class Event:
    """One kind of campaign.

    Attributes
    ----------
    name : str
        ``[campaign] event`` value (``"liftoff"``).
    title : str
        Human name (``"Liftoff"``), for the report.
    sections : tuple of str
        Top-level campaign-file tables its inputs parser validates (liftoff: ``inputs``,
        ``engines``, ``release``).
    parse_inputs : callable
        ``(tables, where, system, *, model_nodes, base_dir, campaign, vehicle) -> spec``:
        the validated inputs, with ``.parameters`` and ``.plan`` (``docs/inputs.md``);
        ``campaign`` holds ``dt``, ``duration``, ``sampling``, ``seed``, ``n_cases`` of the
        campaign's own tables (the one owner of each).
    models : tuple of (axis, condition)
        The vehicle models it runs on (checked at validation).
    time_models : tuple of (axis, condition)
        Those integrated in time: ``[time] dt`` must resolve their highest kept mode.
    items : callable
        ``(vehicle, interfaces) -> EventItems``: the item names it produces.
    build_context : callable
        ``(cfg, fail_cases=()) -> context``: built once per campaign (``run_batch``,
        ``write_static_outputs``, ``run_case_histories``, ``extrema_units``, ``items``)
        and shipped to every worker; its pickled form may leave out what only the client
        uses (liftoff: the physical models' LTMs), and must keep ``run_batch`` and
        ``run_case_histories``. Optional ``batch_bytes(n)``: its estimate of a batch's
        memory [bytes], which caps the batch size on a local machine
        (:func:`mcloads.campaign.memory.memory_batch_size`).
    check_vehicle : callable, optional
        ``(vehicle, source) -> list of InputError``: what else it needs of a vehicle
        (liftoff: a launcher role with a contact stiffness).
    products : tuple of Product
        Directory-level products after the statistics.
    labels : dict
        Report labels written into the campaign record (``[mcloads.labels]``): ``time``
        (history axis label), ``time_origin`` (a sentence), ``events_origin`` (a clause for
        the events table), ``history_note`` (what a governing-case history shows, when it
        is not a time history of the liftoff kind).
    """

    name: str
    title: str
    sections: tuple
    parse_inputs: Callable
    models: tuple
    time_models: tuple
    items: Callable
    build_context: Callable
    check_vehicle: Callable | None = None
    products: tuple = ()
    labels: dict = field(default_factory=dict)


def registry(namespace: dict) -> dict:
    """``{name: Event}`` of the :class:`Event` values in ``namespace``, in definition order
    (a module's ``globals()``: importing an event's value is registering it)."""
    out = {}
    for value in namespace.values():
        if isinstance(value, Event):
            if value.name in out:
                raise ValueError(f"two events named {value.name!r}")
            out[value.name] = value
    return out
