"""Which kind of input file a path is, and the one-call validation behind ``iab check``.

``check_file`` runs the same loaders the commands run, so ``iab check`` accepts exactly what the
commands accept: a layout is loaded and built into a mechanism as ``iab analyze`` builds it, a
candidate set loaded and built into its site mechanism as ``iab synth`` starts, a schedule read against its layout as ``iab
run-schedule`` reads it, a trajectory as ``iab schedule`` reads it, bench and tensile CSVs as
``iab calibrate`` reads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .kinds import sniff_csv, sniff_yaml
from .textfile import InputKind, read_input_text

__all__ = ["KINDS", "CheckResult", "check_file", "detect_kind"]

KINDS = tuple(
    k for k in InputKind if k not in (InputKind.MATERIALS, InputKind.MESH, InputKind.TEXT)
)


@dataclass(frozen=True)
class CheckResult:
    """What ``iab check`` learned about one valid file."""

    path: Path
    kind: InputKind
    summary: str

    def as_record(self) -> dict[str, object]:
        return {"file": str(self.path), "ok": True, "kind": str(self.kind), "summary": self.summary}


def detect_kind(path: Path, *, with_layout: bool = False) -> InputKind:
    """A file's kind from its extension and its top-level keys (YAML) or header (CSV).

    A CSV whose kind cannot be told (an empty file, a missing header) is taken as a schedule
    when ``with_layout`` (``iab check --layout``: schedules are what a layout is given for), so
    check refuses it with the line ``iab run-schedule`` gives; else as a trajectory.
    """
    from .yamlsource import load_yaml

    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        # sniff only; the real load below reads the file again as its kind
        text = read_input_text(path, InputKind.LAYOUT, "a layout or a candidate set")
        data, _ = load_yaml(path, text=text, kind=InputKind.TEXT)
        return sniff_yaml(data) or InputKind.LAYOUT
    if suffix == ".csv":
        text = read_input_text(path, InputKind.SCHEDULE, "a CSV file")
        found = sniff_csv(text)
        if found is None and (not text.strip() or text.lstrip().lower().startswith("t")):
            # its reader names what the header lacks
            found = InputKind.SCHEDULE if with_layout else InputKind.TRAJECTORY
        if found is None:
            raise InputError(
                "cannot tell what kind of CSV this is (expected a schedule starting "
                "'# layout: NAME sha256:HASH', a trajectory with header t_s,x_mm,..., a bench "
                "CSV with pressure_kpa, or a tensile CSV with stretch,nominal_stress_kpa)",
                file=str(path),
                line=1,
            )
        return found
    # another extension: the commands read it by content, so check does too
    text = read_input_text(path, InputKind.LAYOUT, "a layout, candidate set or CSV file")
    found = sniff_csv(text)
    if found is not None:
        return found
    try:
        data, _ = load_yaml(path, text=text, kind=InputKind.TEXT)
    except InputError:
        data = {}
    found = sniff_yaml(data)
    if found is not None:
        return found
    raise InputError(
        f"cannot tell what kind of file this is (extension {suffix or '(none)'!r}; expected a "
        f"layout or candidate set in YAML, or a schedule, trajectory, bench or tensile CSV)",
        file=str(path),
        line=1,
    )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _article(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _check_layout(path: Path) -> str:
    from .loader import load_layout
    from .model import build_mechanism

    loaded = load_layout(path)
    mech = build_mechanism(loaded)
    L = loaded.layout
    return (
        f"layout {L.name!r}: {_count(len(L.iabs), 'IAB')} on {_article(L.head.shape)} head, "
        f"standoffs {1000 * mech.standoff_m.min():.1f}-{1000 * mech.standoff_m.max():.1f} mm"
    )


def _check_bench(path: Path) -> str:
    from .bench_csv import read_bench_csv

    data = read_bench_csv(path)
    return f"bench CSV: {_count(len(data.pressure_pa), 'row')}"


def check_file(
    path: str | Path, *, kind: InputKind | None = None, layout_path: str | Path | None = None
) -> CheckResult:
    """Validate one input file completely, through the loaders the commands use.

    Raises
    ------
    InputError
        Every problem found, as ``FILE:LINE: key: message`` lines.
    """
    path = Path(path)
    kind = kind or detect_kind(path, with_layout=layout_path is not None)
    if kind == InputKind.LAYOUT:
        return CheckResult(path, kind, _check_layout(path))
    if kind == InputKind.CANDIDATES:
        from .candidates import load_candidates
        from .model import build_site_mechanism

        loaded = load_candidates(path)
        build_site_mechanism(loaded)  # synthesis starts here: every site's ray and actuator
        return CheckResult(path, kind, loaded.summary())
    if kind == InputKind.TRAJECTORY:
        from .trajectory import load_trajectory

        traj = load_trajectory(path)
        return CheckResult(
            path,
            kind,
            f"trajectory: {_count(len(traj.t_s), 'pose')} over {traj.t_s[-1] - traj.t_s[0]:g} s",
        )
    if kind == InputKind.SCHEDULE:
        from .schedule import check_schedule_file

        return CheckResult(path, kind, check_schedule_file(path, layout_path))
    if kind == InputKind.TENSILE_CSV:
        from .tensile import read_tensile_csv

        curve = read_tensile_csv(path)
        return CheckResult(path, kind, f"tensile curve: {_count(len(curve.stretch), 'point')}")
    if kind == InputKind.BENCH_CSV:
        return CheckResult(path, kind, _check_bench(path))
    raise InputError(
        f"unknown kind {kind!r} (expected one of: {', '.join(map(str, KINDS))})", key="--kind"
    )
