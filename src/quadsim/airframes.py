"""Airframe presets, kept as data in ``airframes.toml`` beside this module.

:func:`load_airframe` reads one preset into an :class:`Airframe`: the vehicle's
:class:`~quadsim.params.QuadrotorParameters` plus the rotor constants the preset has (thrust and
torque coefficients, speed limit, motor time constant, rotor inertia, yaw damping), its source,
and the fields whose figure was not read in a primary source or is in doubt
(:attr:`Airframe.check`).
:func:`available_airframes` lists the names. The table is the one place the figures live; see
``docs/airframes.md`` for the table with sources.

Where a preset has ``k_T`` and ``omega_max`` but no ``thrust_max`` / ``torque_max``, they are
derived here: ``thrust_max = 4 * k_T * omega_max**2`` (every rotor at full speed) and
``torque_max = 2 * k_T * lever * omega_max**2`` (the roll/pitch authority: two rotors at full
speed, two stopped), with ``lever = arm_length / sqrt(2)`` on the symmetric X frame, or the
smallest ``|x|`` or ``|y|`` of the rotors where the preset gives their positions.

A preset whose rotors are not on a symmetric X gives them in ``[name.geometry]``:
``rotor_positions`` (one ``[x, y]`` per rotor, body FRD, m, PX4 Quad-X order: front right,
rear left, front left, rear right) and ``rotor_spin`` (+1 CCW seen from above, -1 CW); its
:meth:`Airframe.allocator` is then a :class:`~quadsim.allocation.frames.MultirotorAllocator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from typing import Any

from quadsim._validation import as_finite_array, check_positive
from quadsim.allocation.frames import MultirotorAllocator
from quadsim.allocation.xconfig import XConfigAllocator, default_allocator
from quadsim.params import QuadrotorParameters

__all__ = [
    "DEFAULT_OMEGA_MAX",
    "Airframe",
    "available_airframes",
    "load_airframe",
    "resolve_airframe",
    "resolve_params",
    "rotor_defaults",
]

DEFAULT_OMEGA_MAX = 1000.0
"""Rotor speed bound (rad/s) of the spec's vehicle, used where no airframe gives one."""

_DATA_FILE = "airframes.toml"
_ROTOR_FIELDS = (
    "k_T",
    "k_M",
    "torque_to_thrust",
    "omega_max",
    "motor_tau",
    "rotor_inertia",
    "yaw_damping",
)
_TEXT_FIELDS = ("description", "source", "notes")
_ROTOR_COUNT = XConfigAllocator.ROTOR_COUNT


@dataclass(frozen=True)
class Airframe:
    """A named vehicle: rigid-body parameters plus the rotor constants its source gives.

    Parameters
    ----------
    name : str
        Preset name (a key of ``airframes.toml``).
    params : QuadrotorParameters
        Mass, inertia, arm length, linear drag and virtual-action bounds.
    description, source, notes : str
        What the vehicle is, where the figures come from, and caveats.
    check : tuple of str
        Fields whose figure was not read in a primary source, or that a check in
        ``docs/airframes.md`` puts in doubt: verify them before relying on them.
    k_T : float or None
        Rotor thrust coefficient, N/(rad/s)^2 (> 0): thrust ``k_T * omega**2``.
    k_M : float or None
        Rotor reaction-torque coefficient, N*m/(rad/s)^2 (> 0).
    torque_to_thrust : float or None
        ``k_M / k_T``, m (> 0); given alone where a source has only the ratio.
    omega_max : float or None
        Largest rotor speed, rad/s (> 0).
    motor_tau : float or None
        First-order motor time constant, s (> 0).
    rotor_inertia : float or None
        Moment of inertia of one rotor (propeller and motor bell) about its axis, kg*m^2 (> 0).
    yaw_damping : float or None
        Rotational drag about body z, ``gamma`` of ``tau_z,drag = -gamma * r``, N*m*s (> 0).
    rotor_positions : tuple or None
        Rotor hub positions ``(x, y, z)``, body FRD, m, one per rotor in PX4 Quad-X order,
        where the rotors are not on a symmetric X; ``None`` for the symmetric X of
        ``params.arm_length``.
    rotor_spin : tuple or None
        With ``rotor_positions``: +1 (CCW seen from above) or -1 per rotor.

    Raises
    ------
    ValueError
        If a rotor constant is not finite and > 0, ``k_T``, ``k_M`` and
        ``torque_to_thrust`` are all given and disagree, or the geometry is malformed (one of
        positions and spins without the other, not 4 rotors, spins other than +-1).
    """

    name: str
    params: QuadrotorParameters
    description: str = ""
    source: str = ""
    notes: str = ""
    check: tuple[str, ...] = ()
    k_T: float | None = None
    k_M: float | None = None
    torque_to_thrust: float | None = None
    omega_max: float | None = None
    motor_tau: float | None = None
    rotor_inertia: float | None = None
    yaw_damping: float | None = None
    rotor_positions: tuple[tuple[float, float, float], ...] | None = None
    rotor_spin: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, QuadrotorParameters):
            raise TypeError(
                f"params must be a QuadrotorParameters, got {type(self.params).__name__}"
            )
        for name in _ROTOR_FIELDS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check_positive(value, f"{self.name}.{name}"))
        if self.k_T is not None and self.k_M is not None:
            ratio = self.k_M / self.k_T
            if self.torque_to_thrust is None:
                object.__setattr__(self, "torque_to_thrust", ratio)
            elif not math.isclose(ratio, self.torque_to_thrust, rel_tol=1e-9):
                raise ValueError(
                    f"{self.name}: torque_to_thrust={self.torque_to_thrust!r} m disagrees with "
                    f"k_M / k_T = {ratio!r} m"
                )
        object.__setattr__(self, "check", tuple(self.check))
        self._check_geometry()

    def _check_geometry(self) -> None:
        if (self.rotor_positions is None) != (self.rotor_spin is None):
            raise ValueError(
                f"{self.name}: rotor_positions and rotor_spin go together (give both or neither)"
            )
        if self.rotor_positions is None:
            return
        rows = [tuple(row) for row in self.rotor_positions]
        rows = [(*row, 0.0) if len(row) == 2 else row for row in rows]
        positions = as_finite_array(rows, f"{self.name}.rotor_positions", 3)
        if positions.shape != (_ROTOR_COUNT, 3):
            raise ValueError(
                f"{self.name}.rotor_positions must be {_ROTOR_COUNT} rows of [x, y] or "
                f"[x, y, z], got shape {positions.shape}"
            )
        spin = as_finite_array(self.rotor_spin, f"{self.name}.rotor_spin", _ROTOR_COUNT)
        if spin.shape != (_ROTOR_COUNT,) or not (abs(spin) == 1.0).all():
            raise ValueError(
                f"{self.name}.rotor_spin must be {_ROTOR_COUNT} entries of +1 or -1, got "
                f"{list(self.rotor_spin)!r}"
            )
        object.__setattr__(self, "rotor_positions", tuple(tuple(map(float, r)) for r in positions))
        object.__setattr__(self, "rotor_spin", tuple(map(float, spin)))

    def allocator(self) -> XConfigAllocator | MultirotorAllocator:
        """Return the allocator of this airframe (needs ``k_T`` and ``k_M``).

        Returns
        -------
        XConfigAllocator or MultirotorAllocator
            With this preset's ``k_T``, ``k_M`` (N/(rad/s)^2, N*m/(rad/s)^2): the symmetric X of
            its arm length (m), or, where the preset gives its rotor positions, the
            :class:`~quadsim.allocation.frames.MultirotorAllocator` of those positions and spins.

        Raises
        ------
        ValueError
            If the preset has no thrust or torque coefficient.
        """
        if self.k_T is None or self.k_M is None:
            raise ValueError(
                f"airframe {self.name!r} has no k_T/k_M (its source gives only "
                "torque_to_thrust); build XConfigAllocator(k_T=..., k_M=..., arm_length=...) "
                "with your own thrust coefficient"
            )
        if self.rotor_positions is not None:
            return MultirotorAllocator(
                self.rotor_positions, self.rotor_spin, self.k_T, self.k_M, name=self.name
            )
        return XConfigAllocator(k_T=self.k_T, k_M=self.k_M, arm_length=self.params.arm_length)


def _read_table() -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the same parser, as the tomli package
        try:
            import tomli as tomllib
        except ModuleNotFoundError as exc:
            raise ImportError(
                "reading airframe presets on Python 3.10 needs the 'tomli' package "
                "(pip install tomli); Python >= 3.11 has it built in as tomllib"
            ) from exc
    text = resources.files("quadsim").joinpath(_DATA_FILE).read_text(encoding="utf-8")
    return tomllib.loads(text)


def available_airframes() -> tuple[str, ...]:
    """Names of the airframe presets, in the order of ``airframes.toml``.

    Returns
    -------
    tuple of str
        For example ``("spec_default", "crazyflie2", "bebop2", "f450", "mueller_dandrea")``.
    """
    return tuple(_read_table())


def _derived_bounds(
    params: dict[str, Any], rotor: dict[str, Any], geometry: dict[str, Any]
) -> dict[str, float]:
    """``thrust_max`` / ``torque_max`` from the rotor constants where the preset omits them."""
    if "k_T" not in rotor or "omega_max" not in rotor:
        return {}
    full = rotor["k_T"] * rotor["omega_max"] ** 2
    if "rotor_positions" in geometry:
        lever = min(min(abs(row[0]), abs(row[1])) for row in geometry["rotor_positions"])
    else:
        lever = params.get("arm_length", QuadrotorParameters.arm_length) / math.sqrt(2.0)
    derived = {
        "thrust_max": _ROTOR_COUNT * full,
        "torque_max": 2.0 * full * lever,
    }
    return {key: value for key, value in derived.items() if key not in params}


def load_airframe(name: str) -> Airframe:
    """Load an airframe preset by name.

    Parameters
    ----------
    name : str
        One of :func:`available_airframes`.

    Returns
    -------
    Airframe
        Frozen, validated; ``load_airframe(name).params`` is what a model's ``params`` takes.

    Raises
    ------
    ValueError
        If ``name`` is not a preset (the message lists the names).

    Examples
    --------
    >>> frame = load_airframe("bebop2")
    >>> frame.params.m, frame.motor_tau
    (0.375, 0.03333333333333333)
    """
    table = _read_table()
    if not isinstance(name, str) or name not in table:
        listed = ", ".join(repr(key) for key in table)
        raise ValueError(f"airframe must be one of {listed}; got {name!r}")
    entry = table[name]
    params = dict(entry.get("params", {}))
    rotor = dict(entry.get("rotor", {}))
    geometry = dict(entry.get("geometry", {}))
    unknown = set(rotor) - set(_ROTOR_FIELDS)
    if unknown:
        raise ValueError(f"airframe {name!r}: unknown rotor fields {sorted(unknown)}")
    unknown = set(geometry) - {"rotor_positions", "rotor_spin"}
    if unknown:
        raise ValueError(f"airframe {name!r}: unknown geometry fields {sorted(unknown)}")
    params.update(_derived_bounds(params, rotor, geometry))
    return Airframe(
        name=name,
        params=QuadrotorParameters(**params),
        check=tuple(entry.get("check", ())),
        **{key: entry.get(key, "") for key in _TEXT_FIELDS},
        **rotor,
        **geometry,
    )


def resolve_airframe(
    params: QuadrotorParameters | None, airframe: str | None
) -> tuple[QuadrotorParameters, Airframe | None]:
    """Return the vehicle parameters and the preset, from ``params`` or a preset name (not both).

    Parameters
    ----------
    params : QuadrotorParameters or None
        Explicit parameters.
    airframe : str or None
        Name of a preset of :func:`quadsim.airframes.load_airframe`.

    Returns
    -------
    tuple
        ``(params, frame)``: ``params``, the preset's, or the spec's default when both are
        ``None``; ``frame`` the :class:`Airframe` (``None`` unless ``airframe`` was given).

    Raises
    ------
    TypeError
        If both are given, or ``params`` is not a :class:`QuadrotorParameters`.
    ValueError
        If ``airframe`` is not a preset name.
    """
    if params is not None and airframe is not None:
        raise TypeError(
            "params and airframe are mutually exclusive (give one, not both), got "
            f"params={type(params).__name__} and airframe={airframe!r}"
        )
    if airframe is not None:
        frame = load_airframe(airframe)
        return frame.params, frame
    if params is None:
        return QuadrotorParameters(), None
    if not isinstance(params, QuadrotorParameters):
        raise TypeError(f"params must be a QuadrotorParameters, got {type(params).__name__}")
    return params, None


def resolve_params(params: QuadrotorParameters | None, airframe: str | None) -> QuadrotorParameters:
    """Return the vehicle parameters from ``params`` or an airframe preset name (not both).

    The parameters of :func:`resolve_airframe` (same arguments and errors).

    Returns
    -------
    QuadrotorParameters
        ``params``, the preset's, or the spec's default when both are ``None``.
    """
    return resolve_airframe(params, airframe)[0]


def rotor_defaults(
    params: QuadrotorParameters, frame: Airframe | None
) -> tuple[XConfigAllocator | MultirotorAllocator, float]:
    """Return the allocator and rotor speed bound of a rotor-level model given none.

    Parameters
    ----------
    params : QuadrotorParameters
        The vehicle (its arm length, m).
    frame : Airframe or None
        The preset the vehicle came from, if any.

    Returns
    -------
    tuple
        ``(allocator, omega_max)``: the preset's :meth:`Airframe.allocator` where it has
        ``k_T`` and ``k_M``, else the spec's coefficients with ``params.arm_length``; the
        preset's ``omega_max`` (rad/s) where it has one, else :data:`DEFAULT_OMEGA_MAX`.
    """
    if frame is not None and frame.k_T is not None and frame.k_M is not None:
        allocator = frame.allocator()
    else:
        allocator = default_allocator(params)
    has_limit = frame is not None and frame.omega_max is not None
    return allocator, frame.omega_max if has_limit else DEFAULT_OMEGA_MAX
