"""State and control layouts of the 6-DoF Euler model, and the initial-state helper.

State, 12 entries (SI units, rad, rad/s)::

    index  name    meaning                                   frame
    0-2    x_e y_e z_e   position                           earth NED (z down), m
    3-5    u_b v_b w_b   velocity                           body FRD, m/s
    6-8    phi theta psi roll, pitch, yaw (ZYX / 3-2-1)     rad
    9-11   p q r         angular rate                       body FRD, rad/s

Control, 4 entries: ``thrust`` (N, along body -z, up when level) and ``tau_x, tau_y, tau_z``
(body-frame torques, N*m).
"""

from __future__ import annotations

import numpy as np

from quadsim._validation import check_finite_real

__all__ = [
    "CONTROL_INDEX",
    "CONTROL_NAMES",
    "CONTROL_SIZE",
    "STATE_INDEX",
    "STATE_NAMES",
    "STATE_SIZE",
    "set_initial_state",
]

STATE_NAMES: tuple[str, ...] = (
    "x_e",
    "y_e",
    "z_e",
    "u_b",
    "v_b",
    "w_b",
    "phi",
    "theta",
    "psi",
    "p",
    "q",
    "r",
)
"""Names of the 12 state entries, in state order."""

CONTROL_NAMES: tuple[str, ...] = ("thrust", "tau_x", "tau_y", "tau_z")
"""Names of the 4 virtual control entries, in control order."""

STATE_SIZE: int = len(STATE_NAMES)
CONTROL_SIZE: int = len(CONTROL_NAMES)
STATE_INDEX: dict[str, int] = {name: i for i, name in enumerate(STATE_NAMES)}
CONTROL_INDEX: dict[str, int] = {name: i for i, name in enumerate(CONTROL_NAMES)}


def set_initial_state(
    *,
    x_e: float = 0.0,
    y_e: float = 0.0,
    z_e: float = 0.0,
    u_b: float = 0.0,
    v_b: float = 0.0,
    w_b: float = 0.0,
    phi: float = 0.0,
    theta: float = 0.0,
    psi: float = 0.0,
    p: float = 0.0,
    q: float = 0.0,
    r: float = 0.0,
) -> np.ndarray:
    """Build a 12-element initial state from named entries (all default to 0).

    Parameters
    ----------
    x_e, y_e, z_e : float
        Earth-frame (NED) position, m. Altitude 5 m is ``z_e=-5.0``.
    u_b, v_b, w_b : float
        Body-frame (FRD) velocity, m/s.
    phi, theta, psi : float
        ZYX Euler angles roll, pitch, yaw, rad.
    p, q, r : float
        Body-frame angular rates, rad/s.

    Returns
    -------
    numpy.ndarray
        Flat float64 array of shape (12,), in the order of :data:`STATE_NAMES`.

    Examples
    --------
    >>> import numpy as np
    >>> x0 = set_initial_state(z_e=-5.0, theta=np.deg2rad(5.0))
    >>> x0.shape
    (12,)
    """
    values = locals()
    return np.array(
        [check_finite_real(values[name], name) for name in STATE_NAMES], dtype=np.float64
    )
