"""The vehicles the scenarios fly: rigid body, rotors, motor lag, rotor inertia, aerodynamics.

=================  =======================================================================
vehicle            what it is
=================  =======================================================================
``spec``           the spec's 1.5 kg quadrotor (:func:`quadsim.default_parameters`, its
                   allocator, rotors 0..1000 rad/s, thrust-to-weight 2.04), 30 ms motor lag
                   (a typical figure, see ``docs/ftc-benchmark.md``); the spec gives no rotor
                   inertia and no aerodynamic terms, so none are on
``mueller``        the ``mueller_dandrea`` airframe preset (0.5 kg; its ``k_T``, ``k_M``,
                   ``omega_max``, 15 ms motors, propeller inertia 1.5e-5 kg m^2 and yaw drag
                   2.75e-3 N m s), all on
``lee``            Lee, Leok and McClamroch's vehicle (CDC 2010): m 4.34 kg, J diag(0.0820,
                   0.0845, 0.1377) kg m^2, arm 0.315 m, no drag; the commanded thrust and
                   moment are applied as they are (no motor lag, rotor limits far away), as
                   in the paper's simulation
=================  =======================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadsim.airframes import load_airframe
from quadsim.allocation.xconfig import XConfigAllocator, default_allocator
from quadsim.dynamics.aero import AeroOptions, RotationalDamping
from quadsim.dynamics.rotors import MotorLag
from quadsim.params import QuadrotorParameters, default_parameters
from quadsim.sim.vehicle import Vehicle

__all__ = ["VEHICLES", "BenchmarkVehicle", "lee_vehicle", "mueller_vehicle", "spec_vehicle"]


@dataclass(frozen=True)
class BenchmarkVehicle:
    """A vehicle of the benchmark: its name, physics and how the runner applies commands.

    :meth:`description` gives the physics as the library's :class:`~quadsim.Vehicle`, which
    the runner flies.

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
        First-order motor time constant, s; ``None`` for rotors that follow their commands at
        once.
    aero : AeroOptions
        Extra aerodynamic terms (rotational damping for the rotor-loss vehicle).
    ideal_wrench : bool
        Apply a controller's virtual command ``[T, tau]`` as it is (rotor limits far away).
    rotor_inertia : float
        Inertia of one rotor about its axis, kg*m^2 (>= 0; needs ``motor_tau``): the
        gyroscopic and rotor-acceleration torques.

    Raises
    ------
    ValueError
        For an allocator without 4 rotors.
    TypeError, ValueError
        For any other bad field, as the :class:`~quadsim.Vehicle` of :meth:`description`
        names it.
    """

    name: str
    params: QuadrotorParameters
    allocator: XConfigAllocator
    omega_max: float
    motor_tau: float | None
    aero: AeroOptions
    ideal_wrench: bool = False
    rotor_inertia: float = 0.0

    def __post_init__(self) -> None:
        rotors = getattr(self.allocator, "n_rotors", None)
        if rotors != 4:
            raise ValueError(
                f"allocator must be a quadrotor's (4 rotors: the runner and the benchmark's "
                f"controllers fly quadrotors), got {type(self.allocator).__name__} with "
                f"n_rotors={rotors!r}"
            )
        self.description(1e-3)  # every other field, checked as the runner's Vehicle

    def description(self, dt: float) -> Vehicle:
        """Return the physics flown, as the library's :class:`~quadsim.Vehicle` at step ``dt``."""
        return Vehicle(
            params=self.params, allocator=self.allocator, omega_max=self.omega_max, dt=dt,
            motor=self.motor, rotor_inertia=self.rotor_inertia,
            aero=self.aero if self.aero.any_on else None,
        )  # fmt: skip

    @property
    def yaw_damping(self) -> float:
        """``gamma`` of ``tau_z = -gamma r``, N*m*s (0 without rotational damping)."""
        damping = self.aero.rotational_damping
        return 0.0 if damping is None else damping.c_r

    @property
    def motor(self) -> MotorLag | None:
        """The motor lag (speed limits ``[0, omega_max]``), or ``None``."""
        if self.motor_tau is None:
            return None
        return MotorLag(tau=self.motor_tau, omega_max=self.omega_max)

    @property
    def terms(self) -> str:
        """The physics that is on, in words (a column of the benchmark table)."""
        if self.ideal_wrench:
            return "wrench as commanded"
        parts = []
        if self.motor_tau is not None:
            parts.append(f"motor lag {self.motor_tau * 1e3:g} ms")
        if self.rotor_inertia:
            parts.append(f"rotor inertia {self.rotor_inertia:g} kg m^2")
        if self.yaw_damping:
            parts.append(f"yaw drag {self.yaw_damping:g} N m s")
        if self.params.kdx or self.params.kdy or self.params.kdz:
            parts.append("linear drag")
        return ", ".join(parts) if parts else "rigid body, instant rotors"


def spec_vehicle() -> BenchmarkVehicle:
    """Return the spec's vehicle with a 30 ms motor lag."""
    params = default_parameters()
    return BenchmarkVehicle("spec", params, default_allocator(params), 1000.0, 0.03, AeroOptions())


def mueller_vehicle() -> BenchmarkVehicle:
    """Return Mueller & D'Andrea's vehicle (airframe ``mueller_dandrea``), every term on."""
    frame = load_airframe("mueller_dandrea")
    aero = AeroOptions(rotational_damping=RotationalDamping(c_r=frame.yaw_damping))
    return BenchmarkVehicle(
        "mueller", frame.params, frame.allocator(), frame.omega_max, frame.motor_tau, aero,
        rotor_inertia=frame.rotor_inertia,
    )  # fmt: skip


def lee_vehicle() -> BenchmarkVehicle:
    """Return Lee, Leok and McClamroch's vehicle, the wrench applied as commanded."""
    params = QuadrotorParameters(
        m=4.34, Jx=0.0820, Jy=0.0845, Jz=0.1377, arm_length=0.315,
        kdx=0.0, kdy=0.0, kdz=0.0, thrust_max=2.0 * 4.34 * 9.81, torque_max=20.0,
    )  # fmt: skip
    allocator = XConfigAllocator(k_T=1e-5, k_M=8.004e-9, arm_length=0.315)
    # The paper applies the commanded wrench (no rotor limits). The rotor limit here only sets
    # the torque authority that the cascade and INDI gains are scaled to: that of a vehicle
    # with a thrust-to-weight ratio of 2, like the spec's (four rotors at omega_max give
    # thrust_max). The plant's own limit is far away (see the runner).
    omega_max = math.sqrt(params.thrust_max / (4.0 * allocator.k_T))
    return BenchmarkVehicle(
        "lee", params, allocator, omega_max, None, AeroOptions(), ideal_wrench=True
    )


VEHICLES = {"spec": spec_vehicle, "mueller": mueller_vehicle, "lee": lee_vehicle}
"""Vehicle factories by name."""
