"""From a validated layout to the numeric core's objects: head model, contacts, actuators.

This is the boundary: errors the core raises about a particular IAB (its ray misses the head, its
mount is inside the head) are turned into ``FILE:LINE: iabs[i]: message`` here.
"""

from __future__ import annotations

import numpy as np

from .loader import LoadedLayout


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
