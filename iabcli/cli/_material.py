"""The material options block of ``iab inflate sphere|membrane`` (``--material`` or explicit
constants) and :func:`energy_from_options`, which turns it into a strain energy."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import typer

from ..errors import InputError
from ._options import quantity

if TYPE_CHECKING:
    from ..mechanics.energies import StrainEnergy

__all__ = ["C01", "C10", "C20", "C30", "MATERIAL", "energy_from_options"]

MATERIAL = typer.Option(None, "--material", help="bundled material name (e.g. dragon-skin-10)")
C10 = typer.Option(None, "--c10", help="C10 (Pa); with --c01: Mooney-Rivlin")
C01 = typer.Option(None, "--c01", help="Mooney-Rivlin C01 >= 0 (Pa)")
C20 = typer.Option(None, "--c20", help="Yeoh C20 (Pa)")
C30 = typer.Option(None, "--c30", help="Yeoh C30 (Pa)")


def energy_from_options(
    material: str | None,
    c10: str | None,
    c01: str | None,
    c20: str | None,
    c30: str | None,
    c4: str | None,
    fibre_angle: str | None,
) -> StrainEnergy:
    """The strain energy from ``--material`` or the explicit constants (InputError if invalid)."""
    from ..layout.materials import library_material
    from ..mechanics.energies import make_energy

    consts = {"c10": c10, "c01": c01, "c20": c20, "c30": c30}
    explicit = [f"--{k}" for k, v in consts.items() if v is not None]
    c4_pa = quantity(c4, "pressure", "--c4") if c4 is not None else 0.0
    if c4_pa < 0.0:
        raise InputError(f"must not be negative (got {c4})", key="--c4")
    angle = math.pi / 2
    if fibre_angle is not None:
        angle = quantity(fibre_angle, "angle", "--fibre-angle")
        if not 0.0 <= angle <= math.pi:
            raise InputError(
                f"fibre angle {fibre_angle} is outside [0, pi] rad (bare numbers are "
                f"radians; write e.g. '90 deg')",
                key="--fibre-angle",
            )
    if material is not None:
        if explicit:
            raise InputError(
                f"give either --material or constants, not both (got {explicit[0]})",
                key="--material",
            )
        try:
            mat = library_material(material)
        except InputError as exc:
            raise exc.located(key="--material") from None
        try:
            return make_energy(mat.model, mat.params(), c4_pa=c4_pa, fibre_angle_rad=angle)
        except ValueError as exc:  # a StrainEnergyError
            raise InputError(str(exc), key="--material") from None
    if c10 is None:
        raise InputError(
            "give --material NAME or the constants --c10 [--c01 | --c20 --c30]",
            key="--c10" if explicit else "--material",
        )
    vals = {k: quantity(v, "pressure", f"--{k}") for k, v in consts.items() if v is not None}
    if ("c20" in vals or "c30" in vals) and "c01" in vals:
        raise InputError(
            "--c01 (Mooney-Rivlin) and --c20/--c30 (Yeoh) cannot be combined", key="--c01"
        )
    model = "yeoh" if ("c20" in vals or "c30" in vals) else "mooney-rivlin"
    try:
        return make_energy(model, vals, c4_pa=c4_pa, fibre_angle_rad=angle)
    except ValueError as exc:  # a StrainEnergyError
        msg = str(exc)
        key = next(
            (f"--{k}" for k in ("c01", "c20", "c30") if k.upper() in msg and k in vals), "--c10"
        )
        raise InputError(msg, key=key) from None
