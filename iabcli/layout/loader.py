"""Load and validate a layout file: schema, cross-references, head mesh, line numbers in errors."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError, raise_all
from .schema import Layout, Material, MechanismSections
from .textfile import InputKind, decode_text, read_input_bytes
from .validation import validate_model
from .yamlsource import SourceMap, load_yaml

#: Most IAB types and materials a layout or candidate set may define.
MAX_IAB_TYPES = 64
MAX_MATERIALS = 64


@dataclass(frozen=True)
class LoadedLayout:
    """A validated layout with where it came from.

    Attributes
    ----------
    layout
        The validated model (SI floats).
    path
        The layout file.
    sha256
        Hex SHA-256 of the file's bytes: the hash a schedule carries to tie it to its layout.
    source
        Line numbers of the file's keys.
    mesh_path
        Absolute path of the head mesh, for a mesh head.
    """

    layout: Layout
    path: Path
    sha256: str
    source: SourceMap
    mesh_path: Path | None = None

    def line_of(self, key: str) -> int | None:
        return self.source.line_of(key)

    def error(self, key: str, message: str) -> InputError:
        return self.source.error(key, message)


def file_sha256(path: str | Path, kind: InputKind = InputKind.LAYOUT) -> str:
    """Hex SHA-256 of an input file's bytes (read through the bounded reader)."""
    return hashlib.sha256(read_input_bytes(path, kind)).hexdigest()


def read_yaml_input(path: Path, kind: InputKind) -> tuple[dict[str, Any], SourceMap, str]:
    """Data, line map and SHA-256 of a YAML input, from one bounded read of its bytes."""
    raw = read_input_bytes(path, kind)
    text = decode_text(raw, str(path), kind.article)
    data, source = load_yaml(path, text=text, kind=kind)
    return data, source, hashlib.sha256(raw).hexdigest()


def load_layout(path: str | Path) -> LoadedLayout:
    """Read, validate and cross-check a layout YAML file.

    Raises
    ------
    InputError
        ``FILE:LINE: key.path: message`` for the first problem found.
    """
    path = Path(path)
    data, source, sha256 = read_yaml_input(path, InputKind.LAYOUT)
    layout = validate_model(Layout, data, source)
    mesh_path = _check(layout, source, path)
    return LoadedLayout(layout=layout, path=path, sha256=sha256, source=source, mesh_path=mesh_path)


def known_material_names(layout: MechanismSections) -> list[str]:
    from .materials import library_names

    return sorted(set(layout.materials) | set(library_names()))


def _check(layout: MechanismSections, src: SourceMap, path: Path) -> Path | None:
    """Checks that span fields; every problem is collected and raised together."""
    errs: list[InputError] = []
    for key, items, most in (
        ("iab_types", layout.iab_types, MAX_IAB_TYPES),
        ("materials", layout.materials, MAX_MATERIALS),
    ):
        if len(items) > most:
            # each type used needs an actuator table: bound the work a file can ask for
            errs.append(
                src.error(key, f"too many entries (got {len(items)}, expected at most {most})")
            )
    mesh_path = _check_head(layout, src, path, errs)
    if layout.pressure.min_pa > layout.pressure.max_pa:
        errs.append(
            src.error(
                "pressure.min",
                f"minimum pressure above maximum (got {layout.pressure.min_pa:g} Pa > "
                f"{layout.pressure.max_pa:g} Pa, expected min <= max)",
            )
        )
    names = known_material_names(layout)
    for tname, t in layout.iab_types.items():
        if t.material not in names:
            errs.append(
                src.error(
                    f"iab_types.{tname}.material",
                    f"unknown material {t.material!r} (expected one of: {', '.join(names)})",
                )
            )
        if t.thickness_m >= t.radius_m:
            errs.append(
                src.error(
                    f"iab_types.{tname}.thickness",
                    f"wall as thick as the disc is wide (got H = {t.thickness_m:g} m, "
                    f"expected H < radius {t.radius_m:g} m)",
                )
            )
    for mname, m in layout.materials.items():
        _check_material(mname, m, src, errs)
    _check_iabs(layout, src, errs)
    raise_all(errs)
    return mesh_path


def _check_head(
    layout: MechanismSections, src: SourceMap, path: Path, errs: list[InputError]
) -> Path | None:
    head = layout.head
    if head.shape == "ellipsoid":
        if head.semi_axes_m is None:
            errs.append(src.error("head", "missing required key semi_axes (for shape: ellipsoid)"))
        elif min(head.semi_axes_m) <= 0:
            errs.append(
                src.error(
                    "head.semi_axes",
                    f"semi-axes must be positive (got "
                    f"{list(head.semi_axes_m)} m, expected three lengths > 0)",
                )
            )
        if head.mesh_path is not None:
            errs.append(
                src.error(
                    "head.mesh", "a mesh is given but shape is ellipsoid (expected shape: mesh)"
                )
            )
        mesh_path = None
    else:
        mesh_path = None
        if head.mesh_path is None:
            errs.append(src.error("head", "missing required key mesh (for shape: mesh)"))
        else:
            mesh_path = (path.parent / head.mesh_path).resolve()
            problem = _check_mesh(mesh_path, head.mesh_path, src)
            if problem is not None:
                errs.append(problem)
        if head.semi_axes_m is not None:
            errs.append(
                src.error(
                    "head.semi_axes",
                    "semi_axes is given but shape is mesh (expected shape: ellipsoid)",
                )
            )
    if head.inertia_kg_m2 is not None:
        problem = _check_inertia(head.inertia_kg_m2, src)
        if problem is not None:
            errs.append(problem)
    return mesh_path


def _check_iabs(layout: MechanismSections, src: SourceMap, errs: list[InputError]) -> None:
    seen_ids: dict[str, int] = {}
    seen_valves: dict[int, str] = {}
    for i, iab in enumerate(getattr(layout, "iabs", ())):  # a candidates file has sites instead
        if iab.id in seen_ids:
            errs.append(
                src.error(
                    f"iabs[{i}].id",
                    f"duplicate IAB id {iab.id!r} (first at iabs[{seen_ids[iab.id]}])",
                )
            )
        seen_ids.setdefault(iab.id, i)
        if iab.type not in layout.iab_types:
            known = ", ".join(layout.iab_types) or "none defined"
            errs.append(
                src.error(
                    f"iabs[{i}].type", f"unknown IAB type {iab.type!r} (expected one of: {known})"
                )
            )
        if iab.valve in seen_valves:
            errs.append(
                src.error(
                    f"iabs[{i}].valve",
                    f"valve {iab.valve} already drives IAB "
                    f"{seen_valves[iab.valve]!r} (expected one valve per IAB)",
                )
            )
        seen_valves.setdefault(iab.valve, iab.id)
    seen_supports: dict[str, int] = {}
    for j, sup in enumerate(layout.supports):
        # a support is a contact like an IAB, and results name contacts by id
        if sup.id in seen_ids:
            first = f"iabs[{seen_ids[sup.id]}]"
        elif sup.id in seen_supports:
            first = f"supports[{seen_supports[sup.id]}]"
        else:
            seen_supports[sup.id] = j
            continue
        errs.append(
            src.error(f"supports[{j}].id", f"duplicate contact id {sup.id!r} (first at {first})")
        )


def _check_material(name: str, m: Material, src: SourceMap, errs: list[InputError]) -> None:
    from ..mechanics.energies import make_energy

    try:
        make_energy(m.model, m.params())
    except ValueError as exc:
        errs.append(src.error(f"materials.{name}", str(exc)))


def _check_inertia(inertia: object, src: SourceMap) -> InputError | None:
    import numpy as np

    mat = np.asarray(inertia, dtype=float)
    if not np.all(np.isfinite(mat)):
        return src.error("head.inertia", "inertia must be finite")
    if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12):
        return src.error("head.inertia", "inertia must be symmetric")
    eig = np.linalg.eigvalsh(mat)
    if eig.min() <= 0:
        return src.error(
            "head.inertia",
            f"inertia must be positive definite (got eigenvalues "
            f"{', '.join(f'{e:.3g}' for e in eig)} kg m^2)",
        )
    # triangle inequality of principal moments: a real body has I1 + I2 >= I3
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        return src.error(
            "head.inertia", "principal moments violate I1 + I2 >= I3 (not a physical body)"
        )
    return None


def _check_mesh(mesh_path: Path, written: str, src: SourceMap) -> InputError | None:
    import os

    from ..geometry.head import HeadModelError, MeshHead
    from .textfile import SIZE_CAPS, InputKind, describe_non_regular

    try:
        st = os.stat(mesh_path)
    except FileNotFoundError:
        return src.error(
            "head.mesh", f"mesh file not found (got {written!r}, looked for {mesh_path})"
        )
    except OSError as exc:
        return src.error("head.mesh", f"cannot read mesh file {written!r} ({exc.strerror})")
    what = describe_non_regular(st.st_mode)
    if what is not None:
        return src.error(
            "head.mesh", f"mesh path is {what}, not a file (got {written!r}: {mesh_path})"
        )
    if st.st_size > SIZE_CAPS[InputKind.MESH]:
        return src.error(
            "head.mesh",
            f"mesh file too large (got {st.st_size / 2**20:.1f} MiB, expected at most "
            f"{SIZE_CAPS[InputKind.MESH] >> 20} MiB)",
        )
    try:
        MeshHead(mesh_path)
    except HeadModelError as exc:
        return src.error("head.mesh", str(exc))
    return None
