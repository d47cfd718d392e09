"""The simulated beamline's physics, shared by the IOC and the tests: the beam signal behind an
aperture as two steering magnets move the beam across it."""

import math

#: The magnet currents (A) that centre the beam on the aperture: the optimum.
OPTIMUM = (0.8, -0.5)
#: The signal with the beam centred (arbitrary units).
PEAK = 10.0
#: The beam's width at the aperture, in units of magnet current (A).
WIDTH = 1.0


def signal(h: float, v: float) -> float:
    """The noise-free signal at horizontal and vertical corrector currents h, v (A)."""
    dh, dv = h - OPTIMUM[0], v - OPTIMUM[1]
    return PEAK * math.exp(-(dh * dh + dv * dv) / (2.0 * WIDTH * WIDTH))
