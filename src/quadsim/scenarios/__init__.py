"""Closed-loop scenarios: vehicles, the batch runner and the fault-tolerant-control suite."""

from quadsim.scenarios.runner import ControllerSpec, SimulationResult, motor_speeds, simulate
from quadsim.scenarios.suite import (
    CONTROLLERS,
    QUICK_SCENARIOS,
    SCENARIOS,
    Scenario,
    make_controller,
    run_benchmark,
)
from quadsim.scenarios.vehicles import VEHICLES, Vehicle, lee_vehicle, mueller_vehicle, spec_vehicle

__all__ = [
    "CONTROLLERS",
    "QUICK_SCENARIOS",
    "SCENARIOS",
    "VEHICLES",
    "ControllerSpec",
    "Scenario",
    "SimulationResult",
    "Vehicle",
    "lee_vehicle",
    "make_controller",
    "motor_speeds",
    "mueller_vehicle",
    "run_benchmark",
    "simulate",
    "spec_vehicle",
]
