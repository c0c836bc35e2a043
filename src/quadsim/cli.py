"""The ``quadsim`` command: ``demo``, ``simulate``, ``plot``, ``animate``, ``benchmark-ftc``.

See docs/cli.md, and docs/ftc-benchmark.md for ``benchmark-ftc``.

``quadsim simulate`` flies one scenario, given by options or by a TOML or YAML scenario file
(read with :mod:`tomllib` and ``yaml.safe_load``: data only, nothing executed), and writes a
flight log (:mod:`quadsim.logs`). A scenario file holds, all optional::

    name = "m1-loss"
    duration = 8.0            # s (default 10, or the rows of the action file times dt)
    dt = 0.01                 # s
    integrator = "rk4"        # or "euler"
    damage = "lanzon_m1_loss" # a preset (case-insensitive) or "none"
    [airframe]                # QuadrotorParameters fields, plus omega_min / omega_max (rad/s)
    m = 1.5
    [initial_state]           # state names of quadsim.STATE_NAMES (SI: m, m/s, rad, rad/s)
    z_e = -10.0
    [action]
    mode = "virtual"          # or "rotor"
    constant = "hover"        # or four numbers; or file = "commands.csv" (CSV or NPY, N x 4)
    [[events]]                # more damage events (quadsim.logs.event_from_record records)
    kind = "damage"
    trigger_time = 3.0
    rotor_id = 1
    mu = 0.7

Exit codes (:class:`ExitCode`): 0 success, 1 a run that could not finish (a missing optional
package or movie writer, an unwritable output), 2 bad input (arguments, scenario file or log
file; the message names the file, line and key).
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.allocation import default_allocator
from quadsim.damage import LANZON_M1_LOSS, LU_M1_50PCT_LOSS, WEAR_DEGRADATION_M3, DamageProfile
from quadsim.damage.profile import check_event_rotor
from quadsim.envs.quadrotor import ActionMode, NonlinearQuadrotorEnv
from quadsim.integrators import Integrator
from quadsim.logs import FlightLog, event_from_record, load_log
from quadsim.params import QuadrotorParameters
from quadsim.state import CONTROL_SIZE, STATE_NAMES

__all__ = [
    "DAMAGE_PRESETS",
    "DEMO_SCENARIOS",
    "ExitCode",
    "Scenario",
    "ScenarioError",
    "build_parser",
    "fly",
    "load_scenario",
    "main",
]

DAMAGE_PRESETS: dict[str, DamageProfile | None] = {
    "none": None,
    "lanzon_m1_loss": LANZON_M1_LOSS,
    "lu_m1_50pct_loss": LU_M1_50PCT_LOSS,
    "wear_degradation_m3": WEAR_DEGRADATION_M3,
}
"""Damage preset names accepted by ``--damage`` and a scenario file's ``damage`` key."""

DEMO_SCENARIOS: tuple[str, ...] = (
    "hover",
    "lanzon_m1_loss",
    "lu_m1_50pct_loss",
    "wear_degradation_m3",
)
"""What ``quadsim demo`` flies: level hover, then each damage preset, open loop."""

PLOT_KINDS: tuple[str, ...] = ("overview", "states", "effectiveness", "trajectory", "rotors")

_TOP_KEYS = (
    "name",
    "duration",
    "dt",
    "integrator",
    "damage",
    "airframe",
    "initial_state",
    "action",
    "events",
)
_ACTION_KEYS = ("mode", "constant", "file")
_PARAM_NAMES = tuple(f.name for f in fields(QuadrotorParameters))
_ROTOR_LIMITS = ("omega_min", "omega_max")
_DEFAULT_DURATION = 10.0  # s
_DEFAULT_DT = 0.01  # s
_DEMO_ALTITUDE = 10.0  # m: the demo starts 10 m up (z_e = -10)


class ExitCode(IntEnum):
    """Exit status of the ``quadsim`` command.

    Members
    -------
    OK
        Success.
    FAILURE
        A run could not finish: a missing optional package or movie writer, an output that
        cannot be written.
    USAGE
        Bad input: arguments, scenario file or flight log (the message says which and where).
    """

    OK = 0
    FAILURE = 1
    USAGE = 2


class ScenarioError(ValueError):
    """A scenario (file or options) that cannot be flown; the message names file, line, key.

    Parameters
    ----------
    message : str
        What is wrong, with the expected value and what came.
    key : str
        Dotted key (``"airframe.m"``, ``"events[1].rotor_id"``) or option (``"--dt"``).
    source : str, optional
        The scenario file.
    line : int, optional
        1-based line of ``key`` in ``source``.
    """

    def __init__(
        self, message: str, key: str, source: str | None = None, line: int | None = None
    ) -> None:
        where = "" if source is None else (f"{source}:{line}: " if line else f"{source}: ")
        super().__init__(f"{where}{key}: {message}")
        self.key = key
        self.source = source
        self.line = line


class _CommandFailedError(Exception):
    """A run that could not finish (exit code 1)."""


@dataclass(frozen=True)
class Scenario:
    """One flight to simulate: vehicle, start, timing, the command of every step, damage.

    Parameters
    ----------
    name : str
        Name of the flight (shown in plots and the log).
    params : QuadrotorParameters
        The vehicle.
    omega_min, omega_max : float
        Rotor speed bounds, rad/s.
    initial_state : numpy.ndarray
        (12,) start state (NED m, body m/s, ZYX rad, body rad/s).
    dt : float
        Step, s.
    integrator : str
        ``"rk4"`` or ``"euler"``.
    action_space : str
        ``"virtual"`` (``[T, tau]``, N and N*m) or ``"rotor"`` (``omega^2``, (rad/s)^2).
    actions : numpy.ndarray
        (n_steps, 4) the command of each step.
    damage_profile : DamageProfile, optional
        Damage events, or None.
    """

    name: str
    params: QuadrotorParameters
    omega_min: float
    omega_max: float
    initial_state: np.ndarray
    dt: float
    integrator: str
    action_space: str
    actions: np.ndarray
    damage_profile: DamageProfile | None

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return int(self.actions.shape[0])


# ---------------------------------------------------------------------- scenario files
class _Source:
    """Where scenario values came from, to name file, line and key in error messages."""

    def __init__(self, path: str | None = None, lines: Mapping[tuple, int] | None = None):
        self.path = path
        self.lines = dict(lines or {})

    def error(self, key: tuple, message: str) -> ScenarioError:
        line = None
        for n in range(len(key), 0, -1):
            if key[:n] in self.lines:
                line = self.lines[key[:n]]
                break
        return ScenarioError(message, _dotted(key), self.path, line)


def _dotted(key: tuple) -> str:
    text = ""
    for part in key:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _toml_lines(text: str) -> dict[tuple, int]:
    """Key path -> 1-based line, for the tables and ``key = value`` lines of a TOML file."""
    lines: dict[tuple, int] = {}
    prefix: tuple = ()
    counts: dict[tuple, int] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("[["):
            table = tuple(p.strip() for p in line.strip("[] ").split("."))
            counts[table] = counts.get(table, -1) + 1
            prefix = (*table, counts[table])
            lines[prefix] = number
        elif line.startswith("["):
            prefix = tuple(p.strip() for p in line.split("]")[0].strip("[ ").split("."))
            lines[prefix] = number
        elif "=" in line and not line.startswith("#"):
            key = line.split("=", 1)[0].strip().strip("\"'")
            lines[(*prefix, key)] = number
    return lines


def _yaml_lines(node: Any, prefix: tuple = ()) -> dict[tuple, int]:
    """Key path -> 1-based line, walking a composed YAML node tree."""
    import yaml

    lines: dict[tuple, int] = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = (*prefix, key_node.value)
            lines[path] = key_node.start_mark.line + 1
            lines.update(_yaml_lines(value_node, path))
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[(*prefix, i)] = item.start_mark.line + 1
            lines.update(_yaml_lines(item, (*prefix, i)))
    return lines


def _read_toml(path: Path, text: str) -> tuple[Any, dict[tuple, int]]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        tomllib = _optional("tomli", "TOML scenario files on Python 3.10 need tomli")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        # The message ends "(at line L, column C)".
        found = re.search(r"at line (\d+)", str(exc))
        line = int(found.group(1)) if found else None
        raise ScenarioError(f"not valid TOML: {exc}", "syntax", str(path), line) from exc
    return data, _toml_lines(text)


def _read_yaml(path: Path, text: str) -> tuple[Any, dict[tuple, int]]:
    yaml = _optional("yaml", "YAML scenario files need PyYAML")
    try:
        data = yaml.safe_load(text)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"not valid YAML: {problem}", "syntax", str(path), line) from exc
    return data, _yaml_lines(node)


def load_scenario(path: str | Path) -> tuple[dict[str, Any], _Source]:
    """Read a TOML (``.toml``) or YAML (``.yaml``/``.yml``) scenario file, safely.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    data : dict
        The file's top-level table.
    source : object
        Line numbers of its keys, for error messages (pass to :func:`build_scenario`).

    Raises
    ------
    ScenarioError
        If the file is missing, has another suffix, or is not valid TOML/YAML (the message
        names the line).
    ImportError
        If the YAML (or, on Python 3.10, TOML) reader is not installed (names the extra).
    """
    file = Path(path)
    suffix = file.suffix.lower()
    readers = {".toml": _read_toml, ".yaml": _read_yaml, ".yml": _read_yaml}
    if suffix not in readers:
        raise ScenarioError(
            f"expected a .toml, .yaml or .yml scenario file, got {str(file)!r}", "scenario"
        )
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read {str(file)!r} ({exc.strerror})", "scenario") from exc
    data, lines = readers[suffix](file, text)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(
            f"the file must hold a table of keys, got {type(data).__name__}", "scenario", str(file)
        )
    return data, _Source(str(file), lines)


def _optional(module: str, what: str) -> Any:
    try:
        return __import__(module)
    except ImportError as exc:
        raise ImportError(f"{what}: install the 'cli' extra (pip install 'quadsim[cli]')") from exc


def _check_keys(table: Any, allowed: Sequence[str], key: tuple, source: _Source) -> dict:
    if not isinstance(table, Mapping):
        raise source.error(key, f"must be a table, got {type(table).__name__} {table!r}")
    for name in table:
        if name not in allowed:
            hint = difflib.get_close_matches(str(name), allowed, n=1)
            maybe = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise source.error(
                (*key, name), f"unknown key{maybe}; expected one of {', '.join(allowed)}"
            )
    return dict(table)


def _number(value: Any, key: tuple, source: _Source, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise source.error(key, f"must be a number, got {type(value).__name__} {value!r}")
    out = float(value)
    if not math.isfinite(out) or (positive and out <= 0.0):
        raise source.error(key, f"must be {'> 0' if positive else 'finite'}, got {out!r}")
    return out


def _read_commands(file: Path, key: tuple, source: _Source) -> np.ndarray:
    """Rows of 4 commands from a CSV (an optional header row) or NPY file."""
    suffix = file.suffix.lower()
    try:
        if suffix == ".npy":
            rows = np.load(file, allow_pickle=False)
        elif suffix == ".csv":
            with file.open(encoding="utf-8") as handle:
                first = handle.readline()
            try:
                [float(v) for v in first.split(",")]
                header = 0
            except ValueError:
                header = 1
            rows = np.loadtxt(file, delimiter=",", skiprows=header, ndmin=2, dtype=np.float64)
        else:
            raise source.error(key, f"expected a .csv or .npy command file, got {str(file)!r}")
    except OSError as exc:
        raise source.error(key, f"cannot read {str(file)!r} ({exc})") from exc
    except ValueError as exc:
        raise source.error(key, f"{str(file)!r} is not a table of numbers ({exc})") from exc
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] != CONTROL_SIZE or rows.shape[0] < 1:
        raise source.error(
            key, f"{str(file)!r} must hold rows of 4 commands (N, 4), got shape {rows.shape}"
        )
    if not np.isfinite(rows).all():
        bad = int(np.argwhere(~np.isfinite(rows))[0][0])
        raise source.error(key, f"{str(file)!r}: row {bad} has a non-finite entry")
    return rows


def build_scenario(
    data: Mapping[str, Any], source: _Source | None = None, base: Path | None = None
) -> Scenario:
    """Validate scenario data (a file's table, options merged in) and build a :class:`Scenario`.

    Parameters
    ----------
    data : mapping
        Keys as in a scenario file (see :mod:`quadsim.cli`).
    source : object, optional
        From :func:`load_scenario`: file and line numbers for error messages.
    base : Path, optional
        Folder that a relative ``action.file`` is read from (default: the working folder).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On any bad key or value; the message names the key (and file and line).
    """
    source = source or _Source()
    top = _check_keys(data, _TOP_KEYS, (), source)
    name = str(top.get("name", "flight"))
    dt = _number(top.get("dt", _DEFAULT_DT), ("dt",), source, positive=True)
    integrator = top.get("integrator", Integrator.RK4.value)
    methods = [m.value for m in Integrator]
    if integrator not in methods:
        raise source.error(("integrator",), f"must be one of {methods}, got {integrator!r}")

    airframe = _check_keys(
        top.get("airframe", {}), (*_PARAM_NAMES, *_ROTOR_LIMITS), ("airframe",), source
    )
    for key, value in airframe.items():
        _number(value, ("airframe", key), source)
        if key in _PARAM_NAMES:
            try:
                QuadrotorParameters(**{key: value})
            except ValueError as exc:
                if "thrust_min must be < thrust_max" not in str(exc):
                    raise source.error(("airframe", key), str(exc)) from exc
    limits = {k: airframe.pop(k) for k in _ROTOR_LIMITS if k in airframe}
    try:
        params = QuadrotorParameters(**airframe)
    except (TypeError, ValueError) as exc:
        raise source.error(("airframe",), str(exc)) from exc
    omega_min = float(limits.get("omega_min", 0.0))
    omega_max = float(limits.get("omega_max", 1000.0))
    if not 0.0 <= omega_min < omega_max:
        raise source.error(
            ("airframe",),
            f"need 0 <= omega_min < omega_max (rad/s), got omega_min={omega_min!r}, "
            f"omega_max={omega_max!r}",
        )

    initial = _check_keys(top.get("initial_state", {}), STATE_NAMES, ("initial_state",), source)
    x0 = np.zeros(len(STATE_NAMES))
    for key, value in initial.items():
        x0[STATE_NAMES.index(key)] = _number(value, ("initial_state", key), source)

    action = _check_keys(top.get("action", {}), _ACTION_KEYS, ("action",), source)
    mode = action.get("mode", ActionMode.VIRTUAL.value)
    modes = [m.value for m in ActionMode]
    if mode not in modes:
        raise source.error(("action", "mode"), f"must be one of {modes}, got {mode!r}")
    if "constant" in action and "file" in action:
        raise source.error(("action",), "give either 'constant' or 'file', not both")
    if "file" in action:
        file = Path(str(action["file"]))
        if not file.is_absolute() and base is not None:
            file = base / file
        rows = _read_commands(file, ("action", "file"), source)
        if "duration" in top:
            duration = _number(top["duration"], ("duration",), source, positive=True)
            n_steps = max(1, round(duration / dt))
            if n_steps > rows.shape[0]:
                raise source.error(
                    ("duration",),
                    f"{duration!r} s is {n_steps} steps of dt={dt!r} s, but the command file "
                    f"has {rows.shape[0]} rows; shorten the duration or leave it out",
                )
            rows = rows[:n_steps]
    else:
        duration = _number(
            top.get("duration", _DEFAULT_DURATION), ("duration",), source, positive=True
        )
        n_steps = max(1, round(duration / dt))
        command = _constant_command(action.get("constant", "hover"), mode, params, source)
        rows = np.tile(command, (n_steps, 1))

    preset = str(top.get("damage", "none")).lower()
    if preset not in DAMAGE_PRESETS:
        raise source.error(("damage",), f"must be one of {list(DAMAGE_PRESETS)}, got {preset!r}")
    events = list(DAMAGE_PRESETS[preset] or ())
    records = top.get("events", [])
    if not isinstance(records, list):
        raise source.error(("events",), f"must be a list of event tables, got {records!r}")
    for i, record in enumerate(records):
        try:
            event = event_from_record(record, f"events[{i}]")
            check_event_rotor(event, default_allocator(params).n_rotors, f"events[{i}]")
        except (TypeError, ValueError) as exc:
            message = str(exc).removeprefix(f"events[{i}]: ").removeprefix(f"events[{i}].")
            field = message.split(" ", 1)[0]
            key = ("events", i, field) if isinstance(record, Mapping) and field in record else ()
            raise source.error(key or ("events", i), message) from exc
        events.append(event)
    try:
        profile = DamageProfile(events) if events else None
    except (TypeError, ValueError) as exc:
        raise source.error(("events",), str(exc)) from exc
    return Scenario(
        name=name,
        params=params,
        omega_min=omega_min,
        omega_max=omega_max,
        initial_state=x0,
        dt=dt,
        integrator=integrator,
        action_space=mode,
        actions=rows,
        damage_profile=profile,
    )


def _constant_command(
    value: Any, mode: str, params: QuadrotorParameters, source: _Source
) -> np.ndarray:
    """Return the held command: ``"hover"`` (thrust m g or its rotor speeds) or 4 numbers."""
    key = ("action", "constant")
    if value == "hover":
        hover = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
        return hover if mode == ActionMode.VIRTUAL.value else default_allocator(params).unmix(hover)
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != CONTROL_SIZE:
        raise source.error(key, f'must be "hover" or a list of 4 numbers, got {value!r}')
    return np.array([_number(v, (*key, i), source) for i, v in enumerate(value)])


def fly(scenario: Scenario, *, progress: Callable[[int], Any] | None = None) -> FlightLog:
    """Fly a scenario in :class:`~quadsim.NonlinearQuadrotorEnv` and return its flight log.

    Parameters
    ----------
    scenario : Scenario
        What to fly.
    progress : callable, optional
        ``progress(n)`` called with the number of steps done since the last call.

    Returns
    -------
    FlightLog
        The flight; ``log.termination`` is set when it ended early (gimbal lock, non-finite
        state).

    Raises
    ------
    ValueError
        If the env refuses the scenario (for example an initial state at gimbal lock).
    """
    env = NonlinearQuadrotorEnv(
        scenario.initial_state,
        scenario.n_steps,
        dt=scenario.dt,
        integrator=scenario.integrator,
        action_space=scenario.action_space,
        damage_profile=scenario.damage_profile,
        omega_min=scenario.omega_min,
        omega_max=scenario.omega_max,
        params=scenario.params,
    )
    env.reset()
    termination = None
    chunk = 0
    for action in scenario.actions:
        _, _, terminated, _, info = env.step(action)
        if terminated:
            termination = info["termination"]
            break
        chunk += 1
        if progress is not None and chunk == 100:
            progress(chunk)
            chunk = 0
    if progress is not None and chunk:
        progress(chunk)
    return FlightLog.from_env(
        env,
        scenario.actions[: env.step_count],
        integrator=scenario.integrator,
        action_space=scenario.action_space,
        damage_profile=scenario.damage_profile,
        termination=termination,
        name=scenario.name,
    )


# ---------------------------------------------------------------------- output helpers
@contextmanager
def _progress(total: int, description: str, quiet: bool) -> Iterator[Callable[[int], Any] | None]:
    """Yield a tqdm bar's ``update`` (stderr, terminals only), or None without tqdm or quiet."""
    if quiet:
        yield None
        return
    try:
        from tqdm import tqdm
    except ImportError:
        yield None
        return
    with tqdm(total=total, desc=description, unit="step", disable=None, leave=False) as bar:
        yield bar.update


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text)


def _figure_module() -> Any:
    try:
        import quadsim.viz as viz

        viz._mpl.require_matplotlib()
    except ImportError as exc:
        raise _CommandFailedError(str(exc)) from exc
    return viz


def _save_figure(figure: Any, path: Path, dpi: float) -> Path:
    try:
        figure.savefig(path, dpi=dpi)
    except OSError as exc:
        raise _CommandFailedError(f"cannot write {str(path)!r} ({exc.strerror or exc})") from exc
    return path


def _output_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _CommandFailedError(f"cannot create folder {str(path)!r} ({exc.strerror})") from exc
    return path


def _read_log(path: str) -> FlightLog:
    try:
        return load_log(path)
    except FileNotFoundError as exc:
        raise ScenarioError(f"no such file {path!r}", "LOG") from exc
    except ValueError as exc:
        raise ScenarioError(str(exc), "LOG") from exc


def _summary_row(log: FlightLog) -> dict[str, str]:
    phi, theta = log.state("phi"), log.state("theta")
    tilt = np.rad2deg(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0)))
    altitude = -log.state("z_e")
    profile = log.damage_profile
    return {
        "scenario": log.name,
        "damage": ", ".join(profile.names) if profile else "-",
        "flown (s)": f"{log.duration:.2f}",
        "ended": log.termination or "time limit",
        "altitude start/end (m)": f"{altitude[0]:.1f} / {altitude[-1]:.1f}",
        "max tilt (deg)": f"{tilt.max():.1f}",
        "mu at end": " ".join(f"{m:.2f}" for m in log.mu[-1]),
    }


def _format_table(rows: list[dict[str, str]]) -> str:
    headers = list(rows[0])
    widths = [max(len(h), *(len(r[h]) for r in rows)) for h in headers]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(r[h].ljust(w) for h, w in zip(headers, widths, strict=True)) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


# ---------------------------------------------------------------------- commands
def _merge_options(data: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """Lay the command-line options over the scenario file's values."""
    merged = dict(data)
    for option in ("name", "duration", "dt", "integrator", "damage"):
        value = getattr(args, option)
        if value is not None:
            merged[option] = value
    for option, table in (("param", "airframe"), ("init", "initial_state")):
        pairs = getattr(args, option) or []
        if pairs:
            merged[table] = {**merged.get(table, {}), **dict(pairs)}
    action = dict(merged.get("action", {}))
    if args.action_mode is not None:
        action["mode"] = args.action_mode
    if args.constant is not None:
        action.pop("file", None)
        action["constant"] = args.constant
    if args.commands is not None:
        action.pop("constant", None)
        action["file"] = str(Path(args.commands).resolve())
    if action:
        merged["action"] = action
    if args.event:
        merged["events"] = [*merged.get("events", []), *args.event]
    return merged


def _cmd_simulate(args: argparse.Namespace) -> int:
    data: dict[str, Any] = {}
    source = _Source()
    base = None
    if args.scenario is not None:
        data, source = load_scenario(args.scenario)
        base = Path(args.scenario).resolve().parent
    scenario = build_scenario(_merge_options(data, args), source, base)
    with _progress(scenario.n_steps, scenario.name, args.quiet) as progress:
        try:
            log = fly(scenario, progress=progress)
        except ValueError as exc:
            message = str(exc).removeprefix("initial_state: ")
            raise source.error(("initial_state",), message) from exc
    output = Path(args.output or f"{scenario.name}.npz")
    try:
        written = log.save(output)
        csv_file = log.to_csv(args.csv) if args.csv else None
    except OSError as exc:
        raise _CommandFailedError(f"cannot write the log ({exc})") from exc
    ended = f", ended early: {log.termination}" if log.termination else ""
    _say(args, f"{scenario.name}: {log.n_steps} steps, {log.duration:.2f} s{ended} -> {written}")
    if csv_file is not None:
        _say(args, f"CSV -> {csv_file}")
    return ExitCode.OK


def _closed_loop_demo(args: argparse.Namespace, viz: Any, out: Path) -> int:
    """Hover, complete loss of M1 at 2 s, recovery by the fault-tolerant controller."""
    from quadsim.control import hover_reference
    from quadsim.damage import RotorLossEvent
    from quadsim.scenarios import make_controller, mueller_vehicle, simulate

    vehicle = mueller_vehicle()
    x0 = np.zeros((1, 12))
    x0[0, 2] = -_DEMO_ALTITUDE
    result = simulate(
        vehicle, make_controller("ftc", vehicle),
        lambda t: hover_reference(t, (0.0, 0.0, -_DEMO_ALTITUDE)), x0, args.duration, 0.002,
        profiles=[DamageProfile([RotorLossEvent(2.0, 0, label="m1_full_loss")])],
        detection_delay=0.05,
    )  # fmt: skip
    states = result.states[:, 0]
    altitude = -states[:, 2]
    tilt = np.rad2deg(np.arccos(np.clip(np.cos(states[:, 6]) * np.cos(states[:, 7]), -1, 1)))
    drop = max(0.0, _DEMO_ALTITUDE - altitude.min())
    summary = (
        f"Closed loop (fault-tolerant controller), Mueller & D'Andrea's vehicle from "
        f"{_DEMO_ALTITUDE:g} m: M1 lost at 2 s, declared 50 ms later; altitude loss "
        f"{drop:.2f} m, final altitude {altitude[-1]:.2f} m, final yaw rate "
        f"{states[-1, 11]:.1f} rad/s, max tilt {tilt.max():.1f} deg"
    )
    (out / "closed_loop.txt").write_text(summary + "\n", encoding="utf-8")
    _say(args, summary)
    if viz is not None:
        figure = viz._mpl.new_figure(7.0, 6.0, dpi=args.dpi)
        panels = figure.subplots(3, 1, sharex=True)
        for axes, values, label in zip(
            panels, (altitude, tilt, states[:, 11]),
            ("altitude (m)", "tilt (deg)", "yaw rate r (rad/s)"), strict=True,
        ):  # fmt: skip
            axes.plot(result.time, values)
            axes.axvline(2.0, linestyle="--", color="k", label="M1 lost")
            axes.axvline(2.05, linestyle=":", color="r", label="declared")
            axes.set_ylabel(label)
        panels[0].legend()
        panels[-1].set_xlabel("time (s)")
        figure.suptitle("Closed loop: M1 lost at 2 s, fault-tolerant controller recovers")
        _save_figure(figure, out / f"closed_loop.{args.format}", args.dpi)
    return ExitCode.OK


def _cmd_demo(args: argparse.Namespace) -> int:
    viz = None if args.no_figures else _figure_module()
    out = _output_dir(Path(args.out))
    _open_loop_demo(args, viz, out)
    if args.open_loop_only:
        return ExitCode.OK
    return _closed_loop_demo(args, viz, out)


def _open_loop_demo(args: argparse.Namespace, viz: Any, out: Path) -> None:
    """Fly the spec's scenarios open loop (hover, the three presets): a log and figure each."""
    rows = []
    for name in DEMO_SCENARIOS:
        data = {
            "name": name,
            "duration": args.duration,
            "dt": args.dt,
            "damage": "none" if name == "hover" else name,
            "initial_state": {"z_e": -_DEMO_ALTITUDE},
        }
        scenario = build_scenario(data)
        with _progress(scenario.n_steps, name, args.quiet) as progress:
            log = fly(scenario, progress=progress)
        log.save(out / f"{name}.npz")
        if viz is not None:
            _save_figure(viz.plot_overview(log), out / f"{name}.{args.format}", args.dpi)
        rows.append(_summary_row(log))
    table = _format_table(rows)
    (out / "summary.txt").write_text(
        "Open-loop flights (hover thrust held, no controller), "
        f"starting {_DEMO_ALTITUDE:g} m up.\n\n{table}\n",
        encoding="utf-8",
    )
    _say(
        args, f"Open-loop flights (hover thrust held, no controller), from {_DEMO_ALTITUDE:g} m up:"
    )
    _say(args, table)
    figures = "" if viz is None else f" and {args.format.upper()} figures"
    _say(args, f"logs{figures} in {out}/, table in {out / 'summary.txt'}")


_TABLE_START = "<!-- benchmark-ftc table: start -->"
_TABLE_END = "<!-- benchmark-ftc table: end -->"


def _markdown_table(rows: list[dict[str, str]]) -> str:
    headers = list(rows[0])
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(r[h] for h in headers) + " |" for r in rows]
    return "\n".join(lines)


def _record_table(path: Path, command: str, table: str) -> None:
    try:
        text = path.read_text(encoding="utf-8") if path.exists() else ""
    except OSError as exc:
        raise _CommandFailedError(f"cannot read {str(path)!r} ({exc.strerror})") from exc
    block = f"{_TABLE_START}\nMade by `{command}`:\n\n{table}\n{_TABLE_END}"
    if _TABLE_START in text and _TABLE_END in text:
        head, rest = text.split(_TABLE_START, 1)
        text = head + block + rest.split(_TABLE_END, 1)[1]
    else:
        text = f"{text.rstrip()}\n\n{block}\n" if text else f"{block}\n"
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise _CommandFailedError(f"cannot write {str(path)!r} ({exc.strerror})") from exc


def _cmd_benchmark_ftc(args: argparse.Namespace) -> int:
    from quadsim.scenarios import CONTROLLERS, QUICK_SCENARIOS, SCENARIOS, run_benchmark

    names = tuple(n.strip() for n in args.controllers.split(",")) if args.controllers else None
    known = (*CONTROLLERS, "nmpc")
    for name in names or ():
        if name not in known:
            raise ScenarioError(
                f"unknown controller {name!r}, expected one of {known}", "--controllers"
            )
    viz = None if args.no_figures else _figure_module()
    out = _output_dir(Path(args.out))
    errors: dict[str, list[tuple[str, Any]]] = {}

    def keep(scenario: Any, controller: str, result: Any) -> None:
        err = np.linalg.norm(result.states[:, 0, 0:3] - result.reference.pos[:, 0], axis=-1)
        errors.setdefault(scenario.name, []).append((controller, result.time, err))

    rows = run_benchmark(
        names or CONTROLLERS,
        QUICK_SCENARIOS if args.quick else SCENARIOS,
        duration_scale=0.25 if args.quick else 1.0,
        on_result=keep,
        jobs=args.jobs,
    )
    table = _markdown_table(rows)
    _say(args, table)
    if viz is not None:
        for scenario, curves in errors.items():
            figure = viz._mpl.new_figure(7.0, 3.5, dpi=args.dpi)
            axes = figure.add_subplot()
            for controller, time, err in curves:
                axes.semilogy(time, np.maximum(err, 1e-6), label=controller)
            axes.set_xlabel("time (s)")
            axes.set_ylabel("position error (m)")
            axes.set_title(f"{scenario} (vehicle 0)")
            axes.legend()
            _save_figure(figure, out / f"{scenario}.png", args.dpi)
    (out / "table.md").write_text(table + "\n", encoding="utf-8")
    if args.record:
        command = "quadsim benchmark-ftc" + (" --quick" if args.quick else "")
        if args.controllers:
            command += f" --controllers {args.controllers}"
        _record_table(Path(args.record), command, table)
        _say(args, f"table recorded in {args.record}")
    _say(args, f"table and figures in {out}/")
    return ExitCode.OK


def _cmd_plot(args: argparse.Namespace) -> int:
    log = _read_log(args.log)
    viz = _figure_module()
    out = _output_dir(Path(args.out) if args.out else Path(args.log).resolve().parent)
    stem = Path(args.log).stem
    makers = {
        "overview": viz.plot_overview,
        "states": viz.plot_states,
        "effectiveness": viz.plot_effectiveness,
        "trajectory": viz.plot_trajectory,
        "rotors": viz.plot_rotor_commands,
    }
    kinds = PLOT_KINDS if args.kind == "all" else (args.kind,)
    for kind in kinds:
        path = _save_figure(makers[kind](log), out / f"{stem}_{kind}.{args.format}", args.dpi)
        _say(args, str(path))
    return ExitCode.OK


def _cmd_animate(args: argparse.Namespace) -> int:
    log = _read_log(args.log)
    viz = _figure_module()
    output = Path(args.output) if args.output else Path(args.log).with_suffix(".gif")
    if output.suffix.lower() not in viz.animation.ANIMATION_FORMATS:
        raise ScenarioError(f"must end in .gif or .mp4, got {str(output)!r}", "--output")
    n_frames = len(viz.animation.frame_indices(log, args.fps, args.speed))
    with _progress(n_frames, "frames", args.quiet) as progress:
        step = None if progress is None else (lambda _i, _n: progress(1))
        try:
            written = viz.animate_flight(
                log, output, fps=args.fps, speed=args.speed, dpi=args.dpi, progress=step
            )
        except RuntimeError as exc:
            raise _CommandFailedError(str(exc)) from exc
        except OSError as exc:
            raise _CommandFailedError(f"cannot write {str(output)!r} ({exc})") from exc
    _say(args, f"{n_frames} frames -> {written}")
    return ExitCode.OK


def _cmd_view(args: argparse.Namespace) -> int:
    log = _read_log(args.log)
    from quadsim.viz import rerun_view

    if args.save is not None and Path(args.save).suffix.lower() != ".rrd":
        raise ScenarioError(f"must end in .rrd, got {args.save!r}", "--save")
    try:
        rerun_view.require_rerun()
        if args.save is None:
            rerun_view.view_log(log)
            _say(args, f"{log.name}: {log.n_steps} steps sent to the Rerun viewer")
        else:
            written = rerun_view.save_rrd(log, args.save)
            _say(args, f"{log.name}: {log.n_steps} steps -> {written}")
    except ImportError as exc:
        raise _CommandFailedError(str(exc)) from exc
    except ValueError as exc:
        raise ScenarioError(str(exc), "LOG") from exc
    except (OSError, RuntimeError) as exc:
        raise _CommandFailedError(f"cannot write or open the viewer ({exc})") from exc
    return ExitCode.OK


def _cmd_report(args: argparse.Namespace) -> int:
    log = _read_log(args.log)
    from quadsim.viz import report

    output = Path(args.output) if args.output else Path(args.log).with_suffix(".html")
    if output.suffix.lower() not in (".html", ".htm"):
        raise ScenarioError(f"must end in .html, got {str(output)!r}", "--output")
    if args.frames < 2:
        raise ScenarioError(f"must be >= 2, got {args.frames}", "--frames")
    try:
        report.require_plotly()
        written = report.write_report(log, output, max_frames=args.frames)
    except ImportError as exc:
        raise _CommandFailedError(str(exc)) from exc
    except ValueError as exc:
        raise ScenarioError(str(exc), "LOG") from exc
    except OSError as exc:
        raise _CommandFailedError(f"cannot write {str(output)!r} ({exc})") from exc
    _say(args, f"{log.name}: report -> {written}")
    return ExitCode.OK


# ---------------------------------------------------------------------- argument parsing
def _pair(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name.strip()}: expected a number, got {value!r}"
        ) from None


def _constant(text: str) -> str | list[float]:
    if text == "hover":
        return text
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected "hover" or 4 numbers A,B,C,D, got {text!r}'
        ) from None
    if len(values) != CONTROL_SIZE:
        raise argparse.ArgumentTypeError(f"expected 4 numbers A,B,C,D, got {len(values)}")
    return values


def _event(text: str) -> dict[str, Any]:
    kind, _, rest = text.partition(":")
    record: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"expected KIND:key=value,..., got {text!r}")
        key = key.strip()
        if key == "label":
            record[key] = value
        elif key == "rotor_id":
            try:
                record[key] = int(value)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"rotor_id: expected an int, got {value!r}"
                ) from None
        else:
            try:
                record[key] = float(value)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{key}: expected a number, got {value!r}"
                ) from None
    return record


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def _available_cpus() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def build_parser() -> argparse.ArgumentParser:
    """Return the ``quadsim`` argument parser (demo, simulate, plot, animate, view, report, ...)."""
    from quadsim import __version__

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-q", "--quiet", action="store_true", help="print nothing but errors; no progress bars"
    )
    parser = argparse.ArgumentParser(
        prog="quadsim",
        description="Quadrotor flight dynamics with rotor damage: fly scenarios, write flight "
        "logs, plot and animate them.",
        epilog="Exit codes: 0 success, 1 a run that could not finish (missing optional package "
        "or movie writer, unwritable output), 2 bad input. See docs/cli.md.",
    )
    parser.add_argument("--version", action="version", version=f"quadsim {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    demo = commands.add_parser(
        "demo",
        parents=[common],
        help="fly the damage presets open loop, then a rotor loss recovered in closed loop",
        description="Fly level hover and the damage presets LANZON_M1_LOSS, LU_M1_50PCT_LOSS "
        "and WEAR_DEGRADATION_M3 from 10 m up, open loop (hover thrust held, no controller), "
        "writing a log and a figure per flight and a summary table; then fly a hover in which "
        "M1 is lost and the fault-tolerant controller recovers (a summary and a figure).",
    )
    demo.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    demo.add_argument(
        "--duration",
        type=_positive,
        default=_DEFAULT_DURATION,
        help="seconds per flight (default 10)",
    )
    demo.add_argument("--dt", type=_positive, default=_DEFAULT_DT, help="step, s (default 0.01)")
    demo.add_argument(
        "--format", default="png", choices=("png", "svg", "pdf"), help="figure format (default png)"
    )
    demo.add_argument("--dpi", type=_positive, default=100.0, help="figure resolution")
    demo.add_argument("--no-figures", action="store_true", help="write logs and table only")
    demo.add_argument(
        "--open-loop-only",
        action="store_true",
        help="skip the closed-loop flight (hover, loss of M1, recovery by the fault-tolerant "
        "controller, a figure) that follows the open-loop ones",
    )
    demo.set_defaults(run=_cmd_demo)

    sim = commands.add_parser(
        "simulate",
        parents=[common],
        help="fly one scenario and write its flight log",
        description="Fly one scenario, from a TOML/YAML scenario file and/or options (options "
        "override the file), and write a flight log (.npz). Units are SI: m, s, rad, N.",
    )
    sim.add_argument("scenario", nargs="?", help="scenario file (.toml, .yaml or .yml)")
    sim.add_argument("-o", "--output", help="log file (default NAME.npz)")
    sim.add_argument("--csv", help="also export the log as CSV to this file")
    sim.add_argument("--name", help="flight name (default 'flight')")
    sim.add_argument("--duration", type=float, help="seconds (default 10)")
    sim.add_argument("--dt", type=float, help="step, s (default 0.01)")
    sim.add_argument("--integrator", choices=[m.value for m in Integrator])
    sim.add_argument(
        "--param",
        type=_pair,
        action="append",
        metavar="NAME=VALUE",
        help="airframe value, e.g. m=1.8 or omega_max=900 (repeatable)",
    )
    sim.add_argument(
        "--init",
        type=_pair,
        action="append",
        metavar="NAME=VALUE",
        help="initial state entry, e.g. z_e=-10 or phi=0.1 (repeatable)",
    )
    sim.add_argument(
        "--action-mode",
        choices=[m.value for m in ActionMode],
        help="virtual: [T, tau_x, tau_y, tau_z] in N, N*m; rotor: omega^2",
    )
    source = sim.add_mutually_exclusive_group()
    source.add_argument(
        "--constant",
        type=_constant,
        metavar="A,B,C,D",
        help='command held every step, or "hover" (the default)',
    )
    source.add_argument(
        "--commands", metavar="FILE", help="recorded commands, one row of 4 per step (.csv or .npy)"
    )
    sim.add_argument(
        "--damage",
        type=str.lower,
        choices=list(DAMAGE_PRESETS),
        help="damage preset (default none)",
    )
    sim.add_argument(
        "--event",
        type=_event,
        action="append",
        metavar="KIND:KEY=VALUE,...",
        help="damage event, e.g. loss:trigger_time=5,rotor_id=0 or "
        "decay:trigger_time=2,rotor_id=2,tau=8,mu_floor=0.3 (repeatable)",
    )
    sim.set_defaults(run=_cmd_simulate)

    plot = commands.add_parser(
        "plot",
        parents=[common],
        help="draw the figures of a flight log",
        description="Draw figures of a flight log: overview, states (with units), rotor "
        "effectiveness mu(t) with the events, 3-D trajectory, rotor commands.",
    )
    plot.add_argument("log", help="flight log (.npz)")
    plot.add_argument("-o", "--out", help="output folder (default: the log's folder)")
    plot.add_argument(
        "--kind", default="all", choices=("all", *PLOT_KINDS), help="which figure (default all)"
    )
    plot.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    plot.add_argument("--dpi", type=_positive, default=100.0, help="figure resolution")
    plot.set_defaults(run=_cmd_plot)

    anim = commands.add_parser(
        "animate",
        parents=[common],
        help="write a GIF or MP4 of a flight log",
        description="Animate a flight log: the vehicle in 3-D (rotor discs coloured by "
        "effectiveness) beside altitude and mu(t). GIF via Pillow; MP4 needs ffmpeg.",
    )
    anim.add_argument("log", help="flight log (.npz)")
    anim.add_argument("-o", "--output", help="movie file, .gif or .mp4 (default LOG.gif)")
    anim.add_argument("--fps", type=_positive, default=20.0, help="frames per second")
    anim.add_argument("--speed", type=_positive, default=1.0, help="playback speed (1 = real time)")
    anim.add_argument("--dpi", type=_positive, default=80.0, help="frame resolution")
    anim.set_defaults(run=_cmd_animate)

    view = commands.add_parser(
        "view",
        parents=[common],
        help="show a flight log in the Rerun viewer, or save it as .rrd",
        description="Stream a flight log to Rerun (the 'view' extra): the vehicle in 3-D with "
        "its rotors coloured by effectiveness, the path, the time series and the damage "
        "events. Opens the Rerun viewer, or writes a .rrd file with --save. See docs/viewer.md.",
    )
    view.add_argument("log", help="flight log (.npz)")
    view.add_argument("--save", metavar="FILE.rrd", help="write a .rrd file instead of viewing")
    view.set_defaults(run=_cmd_view)

    rep = commands.add_parser(
        "report",
        parents=[common],
        help="write a self-contained HTML report of a flight log",
        description="Write one HTML file (the 'report' extra; it opens without a network): a "
        "3-D replay with a time slider, the time series, the damage events and the metadata. "
        "See docs/viewer.md.",
    )
    rep.add_argument("log", help="flight log (.npz)")
    rep.add_argument("-o", "--output", help="the .html file (default LOG.html)")
    rep.add_argument(
        "--frames", type=_count, default=150, help="replay frames, at most (default 150, >= 2)"
    )
    rep.set_defaults(run=_cmd_report)

    bench = commands.add_parser(
        "benchmark-ftc",
        parents=[common],
        help="fly controllers x fault scenarios and print the table",
        description="Fly the fault-tolerant-control suite (quadsim.scenarios) with each "
        "controller, print a markdown table, write a position-error figure per scenario and, "
        "with --record, put the table into a markdown file. See docs/ftc-benchmark.md.",
    )
    bench.add_argument("--quick", action="store_true", help="4 scenarios at 1/4 duration")
    bench.add_argument(
        "--controllers", help="comma-separated, e.g. cascade,indi,ftc,nmpc (default all but nmpc)"
    )
    bench.add_argument("--out", default="out/ftc-benchmark", help="folder for table and figures")
    bench.add_argument("--record", metavar="FILE", help="markdown file to record the table in")
    bench.add_argument("--dpi", type=_positive, default=100.0, help="figure resolution")
    bench.add_argument("--no-figures", action="store_true", help="table only")
    bench.add_argument(
        "--jobs",
        type=_count,
        default=_available_cpus(),
        help="worker processes for the flights (default: the CPUs available; 1 = this process)",
    )
    bench.set_defaults(run=_cmd_benchmark_ftc)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``quadsim`` command; return its exit code (see :class:`ExitCode`).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 1 when a run could not finish, 2 on bad input.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    prog = f"quadsim {args.command}"
    try:
        return int(args.run(args))
    except ScenarioError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    except (_CommandFailedError, ImportError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return ExitCode.FAILURE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
