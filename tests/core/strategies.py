"""Hypothesis strategies shared by the core tests (imported as ``strategies``: pytest puts
this folder on ``sys.path`` for the test modules in it)."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from robolab import Gains, Plant


def decade(lo: float, hi: float):
    """Floats spread evenly over decades between lo and hi."""
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


plants = st.builds(Plant, K_m=decade(1e-2, 1e3), T_m=decade(1e-3, 10.0))
"""Position plants K_m/(s(T_m s + 1)) over five and four decades."""


@st.composite
def manual_gains(draw):
    """P, PD or PID gains over decades (stable or not)."""
    kind = draw(st.sampled_from(["P", "PD", "PID"]))
    kp = draw(decade(1e-2, 1e3))
    kd = draw(decade(1e-3, 10.0)) if kind != "P" else 0.0
    ki = draw(decade(1e-2, 1e3)) if kind == "PID" else 0.0
    return Gains(kp, kd, ki, controller=kind)
