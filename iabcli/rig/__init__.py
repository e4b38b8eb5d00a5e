"""The valve rig: protocol v1 (``protocol``), byte transports (``transport``), the host session
(``driver``), the simulated rig (``simrig``), schedule playback (``runner``), the run log
(``runlog``) and the beam-hold hook (``hold``). Normative spec: ``docs/rig-protocol.md``."""
