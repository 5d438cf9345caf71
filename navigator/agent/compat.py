"""Whether an export fits a navigator: `check_export_fits`.

An export's inputs were maps of one cell size and window, made from frames of one camera
(model/export.py records them); a navigator configured otherwise would feed the network
maps it was never trained on. `model.export.load_export` already refuses an export that
differs from the running spec (datagen.spec); this compares it with the navigator's own
configuration, which may differ from the spec (NavigatorConfig.mapper).
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from datagen.explore.mapper import MapperConfig
    from model.export import ExportConfig


def export_differences(export: ExportConfig, mapper: MapperConfig) -> list[str]:
    """Each field where the export and the navigator's mapper (and its camera) differ, as
    "name: export X, navigator Y"; empty when they agree."""
    out = []
    if not math.isclose(export.cell_size_m, mapper.cell_size_m):
        out.append(f"cell_size_m: export {export.cell_size_m}, navigator {mapper.cell_size_m}")
    if export.local_size_cells != mapper.local_size_cells:
        out.append(f"local_size_cells: export {export.local_size_cells}, navigator {mapper.local_size_cells}")
    theirs, ours = export.camera, asdict(mapper.camera)
    for k in sorted(set(theirs) | set(ours)):
        a, b = theirs.get(k, "(not recorded)"), ours.get(k, "(none)")
        if a != b:
            out.append(f"camera.{k}: export {a!r}, navigator {b!r}")
    return out


def check_export_fits(export: ExportConfig, mapper: MapperConfig, folder: str | Path) -> None:
    """ValueError naming the export folder and every field where it and the navigator's
    mapper configuration (NavigatorConfig.mapper, with its camera) differ."""
    diffs = export_differences(export, mapper)
    if diffs:
        raise ValueError(
            f"export {folder} was made for other maps or another camera than this navigator's "
            f"(NavigatorConfig.mapper): {'; '.join(diffs)}"
        )
