"""Oracles for the robolab.arm tests: analytic error dynamics and the sampled-data loop."""

from __future__ import annotations

import math

import control
import numpy as np

from robolab import Gains, Motor


def second_order_error(t: np.ndarray, e0: np.ndarray, de0: np.ndarray, zeta: float, wn: float):
    """Analytic solution of e'' + 2 zeta wn e' + wn^2 e = 0 (0 < zeta < 1), columns per axis."""
    t = np.asarray(t)[:, None]
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    a = zeta * wn
    return np.exp(-a * t) * (e0 * np.cos(wd * t) + (de0 + a * e0) / wd * np.sin(wd * t))


def discrete_loop(motor: Motor, gains: Gains, dt: float):
    """(T(z), S(z)) of the sampled-data loop the simulator implements at rate 1/dt.

    Plant: the motor's reduced position plant (176.8) behind a zero-order hold; controller:
    K_p + K_D (1 - z^-1)/dt (+ K_I dt z/(z - 1)), as in the independent-joint law.
    """
    G = control.sample_system(motor.tf(full=False), dt, method="zoh")
    z = control.tf([1, 0], [1], dt)
    C = gains.Kp + gains.Kd * (z - 1) / (dt * z)
    if gains.Ki:
        C = C + gains.Ki * dt * z / (z - 1)
    L = C * G
    return control.feedback(L, 1), control.feedback(1, L)
