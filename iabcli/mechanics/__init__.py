"""IAB mechanics: strain energies, sphere and membrane inflation, the actuator force model.

Pure numeric core (numpy/scipy only, SI units, no I/O). See docs/model.md "The model".
"""
