"""What every event's batch context shares: item metadata and the static outputs.

A context (see ``docs/architecture.md``) has ``cfg`` (CampaignConfig), ``spec`` (the
validated inputs, with ``.parameters`` and ``.plan``) and ``items`` (the item table), and
names the modal models it uses in :meth:`ContextOutputs.model_tables`.
"""

from __future__ import annotations


class ContextOutputs:
    """Mixin: ``extrema_units`` and ``write_static_outputs``."""

    def extrema_units(self) -> dict:
        """``{item: unit}`` of the item table (every batch's extrema part carries it). Built
        once per context: the item table does not change, and building it from the table's
        string columns took ~3 ms a batch."""
        cached = self.__dict__.get("_extrema_units")
        if cached is None:
            cached = self.__dict__["_extrema_units"] = dict(zip(self.items["item"],
                                                                self.items["unit"]))
        return dict(cached)

    def model_tables(self) -> dict:
        """``{name: ModalModel}`` of the models whose tables go to ``DIR/model/``."""
        raise NotImplementedError

    def write_static_outputs(self, store) -> None:
        """``items.parquet`` (with the units and sign conventions in its metadata),
        ``manifest.parquet`` (with declared distributions), ``model/``."""
        from mcloads.inputs.manifest import declared_distributions, manifest_units, write_manifest
        from mcloads.inputs.sampling import draw_all

        from .items import sign_conventions
        from .modeltables import write_model_tables
        from .store import FILES, METADATA_KEYS, write_table

        write_table(self.items, store.root / FILES["items"],
                    {"units": self.cfg.units, METADATA_KEYS["conventions"].decode():
                     sign_conventions(self.cfg.units)})
        params = self.spec.parameters
        write_manifest(draw_all(params, self.spec.plan), store.root / FILES["manifest"],
                       manifest_units(params), declared_distributions(params))
        write_model_tables(store.root / "model", self.model_tables())
