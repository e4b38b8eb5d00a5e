"""Command-line interface: ``iab``. See :mod:`iabcli.cli._app` for the conventions."""

from __future__ import annotations

import importlib
import pkgutil

from ._app import app

# Each command module registers itself on ``app``; importing them in name order keeps
# ``iab --help`` stable.
for _mod in sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")):
    importlib.import_module(f"{__name__}.{_mod}")


def main() -> None:
    """Console-script entry point.

    Library warnings (numpy's overflow notes and the like) are not shown: a failure is one line
    on stderr, and a result is what the command prints. ``IAB_DEBUG=1`` shows them.
    """
    import os
    import warnings

    from ._app import DEBUG_ENV

    if not os.environ.get(DEBUG_ENV):
        warnings.simplefilter("ignore")
    app()


__all__ = ["app", "main"]
