"""Structural models: FE assembly, modes, load transformation matrices, modal transients.

Lowest layer of mcloads: imports nothing else of the project, opens no files except in
:mod:`mcloads.models.io` (modal models, OP4) and the vehicle-file readers
(:mod:`mcloads.models.vehicle`, :mod:`mcloads.models.vehicle_modal`), and never imports dask.
"""
