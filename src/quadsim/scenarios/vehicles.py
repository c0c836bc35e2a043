"""The vehicles the scenarios fly: rigid body, rotors, motor lag and aerodynamic terms.

=================  =======================================================================
vehicle            what it is
=================  =======================================================================
``spec``           the spec's 1.5 kg quadrotor (:func:`quadsim.default_parameters`, its
                   allocator, rotors 0..1000 rad/s, thrust-to-weight 2.04), 30 ms motor lag
                   (LITERATURE.md: "30 ms is a fair default"), no extra aerodynamics
``mueller``        the ``mueller_dandrea`` airframe preset (0.5 kg, yaw drag 2.75e-3 N m s,
                   15 ms motors), with rotational damping on; ``k_T`` is not in the source:
                   2.5e-6 N/(rad/s)^2 with 1000 rad/s (2.5 N a rotor, thrust-to-weight 2.04)
                   is chosen here, ``k_M = kappa k_T``
``lee``            Lee, Leok and McClamroch's vehicle (CDC 2010): m 4.34 kg, J diag(0.0820,
                   0.0845, 0.1377) kg m^2, arm 0.315 m, no drag; the commanded thrust and
                   moment are applied as they are (no rotors, no saturation), as in the
                   paper's simulation
=================  =======================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadsim.aero import AeroOptions, RotationalDamping
from quadsim.airframes import load_airframe
from quadsim.allocation import XConfigAllocator, default_allocator
from quadsim.params import QuadrotorParameters, default_parameters

__all__ = ["VEHICLES", "Vehicle", "lee_vehicle", "mueller_vehicle", "spec_vehicle"]


@dataclass(frozen=True)
class Vehicle:
    """A vehicle to fly: parameters, allocator, rotor range, motor lag and aerodynamics.

    Parameters
    ----------
    name : str
        Short name.
    params : QuadrotorParameters
        Rigid body and linear drag.
    allocator : XConfigAllocator
        Rotor geometry and coefficients.
    omega_max : float
        Largest rotor speed, rad/s.
    motor_tau : float or None
        First-order motor time constant, s; ``None`` for ideal rotors (speed = command).
    aero : AeroOptions
        Extra aerodynamic terms (rotational damping for the rotor-loss vehicle).
    ideal_wrench : bool
        Apply a controller's virtual command ``[T, tau]`` directly (no rotors, no limits).
    """

    name: str
    params: QuadrotorParameters
    allocator: XConfigAllocator
    omega_max: float
    motor_tau: float | None
    aero: AeroOptions
    ideal_wrench: bool = False

    @property
    def yaw_damping(self) -> float:
        """``gamma`` of ``tau_z = -gamma r``, N*m*s (0 without rotational damping)."""
        damping = self.aero.rotational_damping
        return 0.0 if damping is None else damping.c_r


def spec_vehicle() -> Vehicle:
    """Return the spec's vehicle with a 30 ms motor lag."""
    params = default_parameters()
    return Vehicle("spec", params, default_allocator(params), 1000.0, 0.03, AeroOptions())


def mueller_vehicle() -> Vehicle:
    """Return Mueller & D'Andrea's vehicle (airframe ``mueller_dandrea``) with its yaw drag."""
    frame = load_airframe("mueller_dandrea")
    k_t = 2.5e-6
    allocator = XConfigAllocator(
        k_T=k_t, k_M=frame.torque_to_thrust * k_t, arm_length=frame.params.arm_length
    )
    aero = AeroOptions(rotational_damping=RotationalDamping(c_r=frame.yaw_damping))
    return Vehicle("mueller", frame.params, allocator, 1000.0, frame.motor_tau, aero)


def lee_vehicle() -> Vehicle:
    """Return Lee, Leok and McClamroch's vehicle, the wrench applied as commanded."""
    params = QuadrotorParameters(
        m=4.34, Jx=0.0820, Jy=0.0845, Jz=0.1377, arm_length=0.315,
        kdx=0.0, kdy=0.0, kdz=0.0, thrust_max=2.0 * 4.34 * 9.81, torque_max=20.0,
    )  # fmt: skip
    allocator = XConfigAllocator(k_T=1e-5, k_M=8.004e-9, arm_length=0.315)
    # The paper applies the commanded wrench (no rotor limits). The rotor limit here only sets
    # the torque authority that the cascade and INDI gains are scaled to: that of a vehicle
    # with a thrust-to-weight ratio of 2, like the spec's (four rotors at omega_max give
    # thrust_max).
    omega_max = math.sqrt(params.thrust_max / (4.0 * allocator.k_T))
    return Vehicle("lee", params, allocator, omega_max, None, AeroOptions(), ideal_wrench=True)


VEHICLES = {"spec": spec_vehicle, "mueller": mueller_vehicle, "lee": lee_vehicle}
"""Vehicle factories by name."""
