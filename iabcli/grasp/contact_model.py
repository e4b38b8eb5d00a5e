"""The contact models a contact can transmit forces by (paper eqs 32–33).

=====================  ===  ==========================
model                  m_c  components
=====================  ===  ==========================
``soft-finger``        4    (f_x, f_y, f_n, m_n)
``point-with-friction`` 3   (f_x, f_y, f_n)
``frictionless``       1    (f_n)
=====================  ===  ==========================
"""

from __future__ import annotations

from enum import StrEnum

from ..errors import IabError

__all__ = ["ContactModel", "UnknownContactModelError", "check_model"]


class ContactModel(StrEnum):
    """A closed set: compares equal to its YAML spelling (``"soft-finger"`` ...)."""

    SOFT_FINGER = "soft-finger"
    POINT_WITH_FRICTION = "point-with-friction"
    FRICTIONLESS = "frictionless"

    @property
    def dim(self) -> int:
        """Force components ``m_c`` one contact transmits."""
        return {"soft-finger": 4, "point-with-friction": 3, "frictionless": 1}[self.value]

    @property
    def normal_index(self) -> int:
        """Index of ``f_n`` inside one contact's force block."""
        return 0 if self is ContactModel.FRICTIONLESS else 2

    @property
    def has_friction(self) -> bool:
        return self is not ContactModel.FRICTIONLESS

    @property
    def has_torsion(self) -> bool:
        return self is ContactModel.SOFT_FINGER


class UnknownContactModelError(IabError, ValueError):
    """A contact model name that is not a :class:`ContactModel` (the layout boundary adds the
    file, line and key)."""


def check_model(model: str) -> ContactModel:
    """``model`` as a :class:`ContactModel`, or :class:`UnknownContactModelError`."""
    try:
        return ContactModel(model)
    except ValueError:
        names = ", ".join(m.value for m in ContactModel)
        raise UnknownContactModelError(
            f"unknown contact model (got {model!r}, expected one of {names})"
        ) from None
