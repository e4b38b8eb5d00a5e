"""Layout YAML written from a validated candidates file (``iab synth``'s ranked layouts).

The text is built from the validated model, never by re-reading the user's file: quantities are
written as bare SI numbers (the schema reads bare numbers as SI), mounts in millimetres.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["layout_yaml"]


def _mm(v: float) -> str:
    return f"{v * 1e3:.3f} mm"


def _section(model: Any) -> Any:
    return model.model_dump(by_alias=True, exclude_none=True, mode="json")


def _iab_entries(c: Any, sites: Any, sized: Any, standoff_m: Any, types: dict) -> list[dict]:
    first = next(iter(c.iab_types))
    iabs = []
    for j, i in enumerate(sites):
        site = c.sites[i]
        tname = site.types[0] if site.types else first
        mount = np.array(site.mount_m, dtype=float)
        axis = np.array(site.axis, dtype=float)
        if sized is not None:
            base = c.iab_types[tname]
            tname = f"{site.id}-sized"
            types[tname] = {
                "radius": _mm(sized.radius_m[j]),
                "thickness": f"{sized.thickness_m[j] * 1e3:.4f} mm",
                "material": base.material,
                "ring_c4": float(
                    base.ring_c4_pa
                    if getattr(sized, "ring_c4_pa", None) is None
                    else sized.ring_c4_pa[j]
                ),
            }
            # standoff s -> mount moved along the axis (towards the head for a smaller standoff)
            delta = float(standoff_m[j] - sized.standoff_m[j])
            if abs(delta) > 1e-9:
                mount = mount + delta * axis
        iabs.append(
            {
                "id": site.id,
                "type": tname,
                "mount": [_mm(v) for v in mount],
                "axis": [round(float(v), 6) for v in axis],
                "valve": j,
            }
        )
    return iabs


def layout_yaml(
    loaded: Any,
    name: str,
    sites: Any,
    sized: Any = None,
    description: str = "",
    standoff_m: Any = None,
) -> str:
    """YAML text of a layout: the candidates file's shared sections plus ``iabs``.

    Parameters
    ----------
    loaded : LoadedCandidates
    name : str
    sites : sequence of int
        Site positions in the candidates file.
    sized : SizedLayout, optional
        Gives each IAB its own type with the chosen radius, thickness and ring stiffness, moves
        its mount along its axis to the chosen standoff, and sets a chosen pressure range.
    description : str
    standoff_m : (len(sites),) array, optional
        The sites' standoffs at their file mounts (needed with ``sized``), m.
    """
    import yaml

    c = loaded.candidates
    head = _section(c.head)
    if c.head.shape == "mesh" and loaded.mesh_path is not None:
        head["mesh"] = str(Path(loaded.mesh_path).resolve())  # the layout lives elsewhere
    out: dict[str, Any] = {
        "name": name,
        "description": description or f"synthesised from {c.name}",
        "head": head,
    }
    if c.materials:
        out["materials"] = {k: _section(m) for k, m in c.materials.items()}
    types = {k: _section(t) for k, t in c.iab_types.items()}
    iabs = _iab_entries(c, sites, sized, standoff_m, types)
    out["iab_types"] = types
    for key in ("contact", "pressure", "correction_box"):
        out[key] = _section(getattr(c, key))
    # a pressure floor / ceiling chosen by size synthesis replaces the file's (bare SI numbers)
    for key, attr in (("min", "p_min_pa"), ("max", "p_max_pa")):
        value = getattr(sized, attr, None) if sized is not None else None
        if value is not None:
            out["pressure"][key] = float(value)
    out["iabs"] = iabs
    header = (
        f"# Layout synthesised by `iab synth` from {Path(loaded.path).name} "
        f"(sha256 {loaded.sha256[:12]}); bare numbers are SI\n"
    )
    return header + yaml.safe_dump(out, sort_keys=False, allow_unicode=True, width=100)
