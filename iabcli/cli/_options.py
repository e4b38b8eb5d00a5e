"""Options and option parsing shared by the mechanics commands (``iab inflate``, ``iab calibrate``).

- the options of ``iab calibrate`` (module constants ``CAL_*``); the material options block of
  the inflate commands is :mod:`._material`;
- :func:`quantity`, :func:`positive_quantity`, :func:`optional_positive`, :func:`one_of`: option checks whose errors name the option;
- :func:`check_outputs`, :func:`write_plot`: output paths refused before any work, plots written
  atomically.

Heavy libraries are imported inside the functions (``iab --help`` stays fast).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ..errors import InputError
from ._app import option_quantity

__all__ = [
    "JSON",
    "PLOT",
    "check_outputs",
    "disc_geometry",
    "located_domain_error",
    "model_ok",
    "name_ok",
    "one_of",
    "optional_positive",
    "positive_quantity",
    "quantity",
    "write_plot",
]

PLOT = typer.Option(None, "--plot", help="write the pressure curve (PNG/PDF/SVG)")
JSON = typer.Option(False, "--json", help="machine-readable result on stdout")

_PLOT_FORMATS = (".png", ".pdf", ".svg")

# ``iab calibrate``
CAL_BENCH = typer.Argument(None, help="bench measurements CSV (bench mode)")
CAL_TYPE_NAME = typer.Option(
    None, "--type", help="name of the IAB type entry to write (bench mode)"
)
CAL_OUT = typer.Option(None, "-o", "--output", help="write the iab_types / materials entry (YAML)")
CAL_RADIUS = typer.Option("2.75 cm", "--radius", help="disc radius of the tested IAB")
CAL_THICKNESS = typer.Option("2.5 mm", "--thickness", help="wall thickness of the tested IAB")
CAL_MODEL = typer.Option(
    "ogden", "--model", help="matrix model to fit: neo-hookean | mooney-rivlin | yeoh | ogden"
)
CAL_RING_C4 = typer.Option("1 MPa", "--ring-c4", help="ring stiffness: start value (or fixed)")
CAL_FIX_RING = typer.Option(False, "--fix-ring", help="keep --ring-c4 fixed (fit the matrix only)")
CAL_DENSITY = typer.Option("1070 kg/m^3", "--density", help="elastomer density for the entry")
CAL_TENSILE = typer.Option(
    None,
    "--tensile",
    help="tensile mode: fit --model to this uniaxial curve (Soft Robotics "
    "Materials Database export or stretch,nominal_stress_kpa CSV)",
)
CAL_MAX_STRAIN = typer.Option(
    None,
    "--max-strain",
    help="tensile mode: fit points up to this engineering strain (default: all)",
)
CAL_TERMS = typer.Option(
    None, "--terms", help="tensile mode: number of Ogden terms, 1-3 [default: 1]"
)
CAL_NAME = typer.Option(
    None, "--name", help="tensile mode: material entry name [default: FILE-MODEL]"
)
CAL_PLOT = typer.Option(None, "--plot", help="data against model (PNG/PDF/SVG)")


def quantity(value: str, kind: str, option: str) -> float:
    """The option's (given) value in SI; errors name the option."""
    out = option_quantity(value, kind, option)
    assert out is not None  # a given value parses to a number or raises
    return out


def positive_quantity(value: str, kind: str, option: str, *, allow_zero: bool = False) -> float:
    """The option's value in SI, refused unless > 0 (>= 0 with ``allow_zero``)."""
    out = quantity(value, kind, option)
    if not (out >= 0.0 if allow_zero else out > 0.0):
        raise InputError(
            f"expected a value {'>=' if allow_zero else '>'} 0 (got {value})", key=option
        )
    return out


def optional_positive(value: str | None, kind: str, option: str) -> float | None:
    """As :func:`positive_quantity`, ``None`` when the option is absent."""
    return None if value is None else positive_quantity(value, kind, option)


def disc_geometry(radius: str, thickness: str) -> tuple[float, float]:
    """``(radius_m, thickness_m)`` of a disc IAB from ``--radius`` and ``--thickness``."""
    a = positive_quantity(radius, "length", "--radius")
    h = positive_quantity(thickness, "length", "--thickness")
    if h >= a:
        raise InputError(
            f"wall as thick as the disc is wide (got {thickness}, expected < radius {radius})",
            key="--thickness",
        )
    return a, h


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


def check_outputs(
    out: Path | None = None, plot: Path | None = None, inputs: tuple[Path | None, ...] = ()
) -> None:
    """Refuse output paths that cannot be written, before any work is done: not a file path,
    one of the command's ``inputs``, or both outputs on one file (``fileio.check_output_files``)."""
    from ..fileio import check_output_files

    check_output_files({"--output": out, "--plot": plot}, inputs)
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
