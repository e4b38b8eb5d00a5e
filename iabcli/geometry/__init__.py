"""Head geometry: head models (ellipsoid, triangle mesh), ray casting, contact frames, curvature.

Pure numeric core (numpy / scipy / trimesh); SI units; batch axes lead.
"""

from .contacts import (
    ON_SURFACE_TOLERANCE_M,
    ContactError,
    Contacts,
    SiteContacts,
    SiteStatus,
    contact_frames,
    contacts_from_rays,
    site_contacts,
)
from .head import (
    DEFAULT_HEAD_CENTRE_M,
    DEFAULT_HEAD_SEMI_AXES_M,
    Curvatures,
    EllipsoidHead,
    HeadModel,
    HeadModelError,
    MeshHead,
    RayHits,
)

__all__ = [
    "DEFAULT_HEAD_CENTRE_M",
    "DEFAULT_HEAD_SEMI_AXES_M",
    "ON_SURFACE_TOLERANCE_M",
    "ContactError",
    "Contacts",
    "Curvatures",
    "EllipsoidHead",
    "HeadModel",
    "HeadModelError",
    "MeshHead",
    "RayHits",
    "SiteContacts",
    "SiteStatus",
    "contact_frames",
    "contacts_from_rays",
    "site_contacts",
]
