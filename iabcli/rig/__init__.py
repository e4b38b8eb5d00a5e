"""The valve rig: protocol v2 framing and MACs (``protocol``), authentication (``auth``), the
shared key file (``keyfile``), byte transports (``transport``), the host session (``driver``),
the simulated rig (``simrig``) and attack scenarios against it (``attack``), the frames of a
run (``plan``), schedule playback
(``runner``), the run log (``runlog``) and the beam-hold hook (``hold``).
Normative spec: ``docs/rig-protocol.md``."""

__all__ = [
    "attack",
    "auth",
    "driver",
    "hold",
    "keyfile",
    "plan",
    "protocol",
    "runlog",
    "runner",
    "simrig",
    "transport",
]
