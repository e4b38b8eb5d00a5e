"""From a validated layout to the numeric core's objects: head model, contacts, actuators.

This is the boundary: errors the core raises about a particular IAB (its ray misses the head, its
mount is inside the head) are turned into ``FILE:LINE: iabs[i]: message`` here.
"""

from __future__ import annotations

import numpy as np

from .loader import LoadedLayout
from .supports import with_supports


def build_head(loaded: LoadedLayout):
    """The head model (ellipsoid or mesh) of a layout."""
    from ..geometry.head import EllipsoidHead, HeadModelError, MeshHead

    head = loaded.layout.head
    if head.shape == "ellipsoid":
        return EllipsoidHead(np.asarray(head.semi_axes_m), np.asarray(head.centre_m))
    try:
        return MeshHead(loaded.mesh_path, scale=head.mesh_scale)
    except HeadModelError as exc:
        raise loaded.error("head.mesh", str(exc)) from None


def iab_arrays(loaded: LoadedLayout):
    """IAB ids, mounts ``(n, 3)`` m and unit axes ``(n, 3)`` in layout order."""
    L = loaded.layout
    ids = [iab.id for iab in L.iabs]
    mounts = np.array([iab.mount_m for iab in L.iabs], dtype=float)
    axes = np.array([iab.axis for iab in L.iabs], dtype=float)
    return ids, mounts, axes


def build_contacts(loaded: LoadedLayout, head=None):
    """Cast every IAB's ray onto the head; a miss or an inside mount names the IAB's line."""
    from ..geometry.contacts import ContactError, contacts_from_rays

    head = build_head(loaded) if head is None else head
    ids, mounts, axes = iab_arrays(loaded)
    try:
        return contacts_from_rays(head, mounts, axes, ids)
    except ContactError as exc:
        # point at the key the user must change: the mount for an inside mount, else the axis
        field = "mount" if "mount" in exc.reason else "axis"
        raise loaded.error(f"iabs[{exc.index}].{field}", str(exc)) from None


def resolve_material(materials: dict, name: str):
    """The :class:`~iabcli.layout.schema.Material` called ``name``: the file's own, else the library's."""
    if name in materials:
        return materials[name]
    from .materials import library_material

    return library_material(name)


def make_actuator(iab_type, material, p_max_pa: float | None = None):
    """The tabulated actuator force model of one IAB type (built once per type, cached).

    The table covers the mechanics default range, widened to the layout's maximum pressure.
    """
    from ..cache import install_default_store
    from ..mechanics.actuator import DEFAULT_PRESSURE_RANGE_PA, tabulated_actuator
    from .materials import energy_of

    install_default_store()  # tables built from files are kept on disk across runs
    lo, hi = DEFAULT_PRESSURE_RANGE_PA
    if p_max_pa is not None and p_max_pa > hi:
        hi = 1.05 * p_max_pa
    return tabulated_actuator(
        energy_of(material), iab_type.radius_m, iab_type.thickness_m, iab_type.ring_c4_pa, (lo, hi)
    )


def _head_inertia(loaded_head, head_model):
    if loaded_head.inertia_kg_m2 is not None:
        return np.asarray(loaded_head.inertia_kg_m2, dtype=float)
    return head_model.inertia_tensor(loaded_head.mass_kg)


def _mechanism_from(
    name, ids, mounts, axes, contacts, types, type_names, file_like, head_model, valves, source
):
    from ..grasp.contact_model import ContactModel
    from ..mechanics.errors import SolverError
    from ..mechanics.sphere import InflationDomainError
    from ..mechanism import Mechanism

    cache: dict[str, object] = {}
    materials = {}
    for tname in sorted(set(type_names)):
        t = types[tname]
        materials[tname] = resolve_material(file_like.materials, t.material)
        try:
            cache[tname] = make_actuator(t, materials[tname], file_like.pressure.max_pa)
        except (InflationDomainError, SolverError) as exc:
            # the type's own values (a material far too soft for its rings): name the type, so
            # check and every command refuse the file alike, at the type's line (exit 2)
            raise source.error(f"iab_types.{tname}", f"IAB type {tname!r}: {exc}") from None
    box = file_like.correction_box
    return Mechanism(
        name=name,
        ids=tuple(ids),
        mounts_m=mounts,
        axes=axes / np.linalg.norm(axes, axis=1, keepdims=True),
        points_m=contacts.points_m,
        frames=contacts.frames,
        standoff_m=contacts.standoff_m,
        curvatures_per_m=np.column_stack([contacts.k1, contacts.k2]),
        actuators=tuple(cache[t] for t in type_names),
        disc_radius_m=np.array([types[t].radius_m for t in type_names]),
        thickness_m=np.array([types[t].thickness_m for t in type_names]),
        contact_model=ContactModel(file_like.contact.model),
        friction=file_like.contact.friction,
        torsional_friction_m=file_like.contact.torsional_friction_m,
        p_min_pa=file_like.pressure.min_pa,
        p_max_pa=file_like.pressure.max_pa,
        max_rate_pa_s=file_like.pressure.max_rate_pa_s,
        time_constant_s=file_like.pressure.time_constant_s,
        head_mass_kg=file_like.head.mass_kg,
        head_inertia_kg_m2=_head_inertia(file_like.head, head_model),
        head_com_m=np.asarray(head_model.centre_of_volume_m, dtype=float),
        correction_box=np.array([box.translation_m] * 3 + [box.rotation_rad] * 3),
        valves=np.asarray(valves, dtype=int),
        iab_density_kg_m3=np.array([materials[t].density_kg_m3 for t in type_names]),
        requirements=file_like.requirements.to_core(),
    )


def build_mechanism(loaded: LoadedLayout):
    """The :class:`~iabcli.mechanism.Mechanism` of a layout file (contacts, actuators, limits)."""
    head = build_head(loaded)
    contacts = build_contacts(loaded, head)
    L = loaded.layout
    ids, mounts, axes = iab_arrays(loaded)
    mech = _mechanism_from(
        L.name,
        ids,
        mounts,
        axes,
        contacts,
        L.iab_types,
        [i.type for i in L.iabs],
        L,
        head,
        [i.valve for i in L.iabs],
        loaded.source,
    )
    return with_supports(mech, L.supports, head, loaded.source)


def build_site_mechanism(loaded_candidates, type_name: str | None = None):
    """A mechanism with one IAB at every candidate site (synthesis takes subsets of it).

    Each site gets ``type_name`` (default: the site's first allowed type, else the file's first type).
    A site whose ray misses the head or whose mount is inside it names its line.
    """
    from ..geometry.contacts import ContactError, contacts_from_rays
    from ..geometry.head import EllipsoidHead, MeshHead

    c = loaded_candidates.candidates
    head = (
        EllipsoidHead(np.asarray(c.head.semi_axes_m), np.asarray(c.head.centre_m))
        if c.head.shape == "ellipsoid"
        else MeshHead(loaded_candidates.mesh_path, scale=c.head.mesh_scale)
    )
    ids = [s.id for s in c.sites]
    mounts = np.array([s.mount_m for s in c.sites], dtype=float)
    axes = np.array([s.axis for s in c.sites], dtype=float)
    try:
        contacts = contacts_from_rays(head, mounts, axes, ids)
    except ContactError as exc:
        field = "mount" if "mount" in exc.reason else "axis"
        raise loaded_candidates.error(
            f"sites[{exc.index}].{field}", str(exc).replace("IAB", "site", 1)
        ) from None
    first = next(iter(c.iab_types))
    type_names = [type_name or (s.types[0] if s.types else first) for s in c.sites]
    return _mechanism_from(
        c.name,
        ids,
        mounts,
        axes,
        contacts,
        c.iab_types,
        type_names,
        c,
        head,
        list(range(len(ids))),
        loaded_candidates.source,
    )
