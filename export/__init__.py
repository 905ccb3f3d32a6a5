"""`faea export`: successful runs in, training data out (LeRobot v3, robomimic HDF5, ManiSkill trajectories).

Each qualifying run (`faea.export.sources`) is re-run in a fresh simulator worker
(`faea.export.trace`) and every control step is written to the chosen format (`faea.export.exporter`);
the rest are refused, each with its reason, and so is a run whose success does not reproduce. Output
under ``--out``: ``lerobot``: one dataset per benchmark, ``<out>/<benchmark>/``; ``hdf5``: one file
per task, ``<out>/<benchmark>/<task>.hdf5``; ``maniskill``: one trajectory pair per task,
``<out>/maniskill/<task>/``. ``<out>/export.json`` lists what went where and what was refused.
"""

from __future__ import annotations

from faea.export.exporter import (
    DEFAULT_SIZE,
    FORMATS,
    LAYOUTS,
    Exporter,
    ExportOptionError,
    ExportOptions,
    Progress,
    default_parallel,
    export_runs,
    faea_version,
    frame_step,
    image_size,
)

__all__ = [
    "DEFAULT_SIZE",
    "FORMATS",
    "LAYOUTS",
    "ExportOptionError",
    "ExportOptions",
    "Exporter",
    "Progress",
    "default_parallel",
    "export_runs",
    "faea_version",
    "frame_step",
    "image_size",
]
