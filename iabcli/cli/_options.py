"""Options and option parsing shared by the mechanics commands (``iab inflate``, ``iab calibrate``).

- the material options block (``--material`` or explicit constants) of both inflate commands and
  :func:`energy_from_options`, which turns them into a strain energy;
- :func:`positive_quantity`, :func:`one_of`: option checks whose errors name the option;
- :func:`check_outputs`, :func:`write_plot`: output paths refused before any work, plots written
  atomically.

Heavy libraries are imported inside the functions (``iab --help`` stays fast).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from ..errors import InputError
from ._app import option_quantity

if TYPE_CHECKING:
    from ..mechanics.energies import StrainEnergy

__all__ = [
    "C01",
    "C10",
    "C20",
    "C30",
    "JSON",
    "MATERIAL",
    "PLOT",
    "check_outputs",
    "energy_from_options",
    "located_domain_error",
    "model_ok",
    "name_ok",
    "one_of",
    "positive_quantity",
    "write_plot",
]

MATERIAL = typer.Option(None, "--material", help="bundled material name (e.g. dragon-skin-10)")
C10 = typer.Option(None, "--c10", help="C10 (Pa); with --c01: Mooney-Rivlin")
C01 = typer.Option(None, "--c01", help="Mooney-Rivlin C01 >= 0 (Pa)")
C20 = typer.Option(None, "--c20", help="Yeoh C20 (Pa)")
C30 = typer.Option(None, "--c30", help="Yeoh C30 (Pa)")
PLOT = typer.Option(None, "--plot", help="write the pressure curve (PNG/PDF/SVG)")
JSON = typer.Option(False, "--json", help="machine-readable result on stdout")

_PLOT_FORMATS = (".png", ".pdf", ".svg")


def positive_quantity(
    value: str | None, kind: str, option: str, *, required: bool = True
) -> float | None:
    """The option's value in SI, refused unless positive (``None`` when absent and optional)."""
    out = option_quantity(value, kind, option)
    if out is None:
        if required:
            raise InputError("missing (expected a value)", key=option)
        return None
    if not out > 0.0:
        raise InputError(f"must be positive (got {value})", key=option)
    return out


def one_of(options: dict[str, object]) -> str:
    """The one option given among ``options`` (name -> value or ``None``)."""
    given = [k for k, v in options.items() if v is not None]
    if len(given) != 1:
        names = " | ".join(options)
        raise InputError(
            f"give exactly one of {names} (got {', '.join(given) or 'none'})",
            key=given[1] if len(given) > 1 else next(iter(options)),
        )
    return given[0]


def check_outputs(out: Path | None = None, plot: Path | None = None) -> None:
    """Refuse output paths that cannot be written, before any work is done."""
    for p, opt in ((out, "--output"), (plot, "--plot")):
        if p is not None and p.exists() and p.is_dir():
            raise InputError("is a directory (expected a file path)", key=opt)
    if plot is not None and plot.suffix.lower() not in _PLOT_FORMATS:
        raise InputError(
            f"unsupported plot format {plot.suffix!r} (expected .png, .pdf or .svg)", key="--plot"
        )


def write_plot(path: Path, render: Any, result: Any) -> None:
    """Write ``render(result, fmt)`` (image bytes) to ``path`` atomically."""
    from ..fileio import atomic_write_bytes

    atomic_write_bytes(path, render(result, path.suffix.lstrip(".").lower() or "png"))


def located_domain_error(exc: Exception, options: dict[str, str], default: str) -> InputError:
    """A mechanics domain error as an :class:`InputError` naming the option that supplied the
    quantity at fault (``options``: quantity -> option; ``default`` when unknown)."""
    quantity = getattr(exc, "quantity", None)
    return InputError(str(exc), key=options.get(quantity or "", default))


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
    c4_pa = option_quantity(c4, "pressure", "--c4") if c4 is not None else 0.0
    if c4_pa < 0.0:
        raise InputError(f"must not be negative (got {c4})", key="--c4")
    angle = math.pi / 2
    if fibre_angle is not None:
        angle = option_quantity(fibre_angle, "angle", "--fibre-angle")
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
    vals = {k: option_quantity(v, "pressure", f"--{k}") for k, v in consts.items() if v is not None}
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


def name_ok(name: str, what: str, option: str) -> None:
    """Refuse an entry name the layout schema would not accept."""
    import re

    from ..layout.schema import NAME_PATTERN

    if not re.match(NAME_PATTERN, name):
        raise InputError(
            f"not a valid {what} name (got {name!r}, expected letters, digits, '_.+-')", key=option
        )


def model_ok(model: str) -> None:
    """Refuse a strain-energy model the fits do not know."""
    from ..mechanics.calibration import FIT_PARAMETERS

    if model not in FIT_PARAMETERS:
        raise InputError(
            f"unknown model {model!r} (expected one of {', '.join(FIT_PARAMETERS)})", key="--model"
        )
