"""Which kind of input file a path is, and the one-call validation behind ``iab check``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

KINDS = ("layout", "candidates", "trajectory", "schedule")


@dataclass(frozen=True)
class CheckResult:
    """What ``iab check`` learned about one valid file."""

    path: Path
    kind: str
    summary: str


def detect_kind(path: Path) -> str:
    """Guess a file's kind from its extension and first line/keys."""
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        from .yamlsource import load_yaml

        data, _ = load_yaml(path)
        if "sites" in data:
            return "candidates"
        return "layout"
    if suffix == ".csv":
        try:
            with path.open("r", encoding="utf-8", errors="replace") as fh:
                first = fh.readline()
        except FileNotFoundError:
            raise InputError("file not found", file=str(path)) from None
        except OSError as exc:
            raise InputError(f"cannot read file ({exc.strerror})", file=str(path)) from None
        return "schedule" if first.lstrip().startswith("# layout:") else "trajectory"
    if not path.exists():
        raise InputError("file not found", file=str(path))
    raise InputError(
        f"unknown file type {suffix or '(none)'!r} (expected .yaml/.yml for layouts and "
        f"candidates, .csv for trajectories and schedules)",
        file=str(path),
    )


def check_file(
    path: str | Path, *, kind: str | None = None, layout_path: str | Path | None = None
) -> CheckResult:
    """Validate one input file completely (schema, cross-references, geometry).

    Raises
    ------
    InputError
        The first problem, as ``FILE:LINE: key: message``.
    """
    path = Path(path)
    kind = kind or detect_kind(path)
    if kind == "layout":
        from .loader import load_layout
        from .model import build_contacts

        loaded = load_layout(path)
        contacts = build_contacts(loaded)
        L = loaded.layout
        return CheckResult(
            path,
            kind,
            f"layout {L.name!r}: {len(L.iabs)} IABs on a {L.head.shape} head, "
            f"standoffs {1000 * contacts.standoff_m.min():.1f}-"
            f"{1000 * contacts.standoff_m.max():.1f} mm",
        )
    if kind == "candidates":
        from .candidates import load_candidates

        loaded = load_candidates(path)
        return CheckResult(path, kind, loaded.summary())
    if kind == "trajectory":
        from .trajectory import load_trajectory

        traj = load_trajectory(path)
        return CheckResult(
            path, kind, f"trajectory: {len(traj.t_s)} poses over {traj.t_s[-1] - traj.t_s[0]:g} s"
        )
    if kind == "schedule":
        from .schedule import check_schedule_file

        return CheckResult(path, kind, check_schedule_file(path, layout_path))
    raise InputError(f"unknown kind {kind!r} (expected one of: {', '.join(KINDS)})", key="--kind")
