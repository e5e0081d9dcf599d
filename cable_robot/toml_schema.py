"""The layout of a robot's TOML file: its tables, their keys and the text-valued keys.

:func:`check_layout` runs on the parsed file before anything else is read from it
(README.md "Robot description"): every table may hold only its own keys, so a typo such
as ``paylod = 13`` in ``[task]`` or ``platfrom_frame`` at the top level is an error that
names the key, suggests the close match and lists the valid keys, instead of a silent
default. The numbers are checked where they are read (:mod:`cable_robot.config`).
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Iterable

from .errors import RobotDescriptionError

#: Keys of the ``[drives]`` table (docs/model.md sections 2-3, paper Table 2).
DRIVE_KEYS = ("pulley_radius", "pulley_inertia", "motor_inertia", "stiffness", "stall_torque", "no_load_speed")
#: Optional keys of the ``[drives]`` table: the cable tension bounds [N] (docs/model.md section 3).
TENSION_KEYS = ("min_tension", "max_tension")
#: Keys of the ``[task]`` table (docs/model.md section 7); ``payload`` is optional.
TASK_KEYS = ("x0", "xf", "tf", "payload")
#: Text-valued top-level keys and their defaults (None: the URDF of the TOML's stem).
TEXT_KEYS = {"urdf": None, "base_frame": "base", "platform_frame": "platform", "payload_frame": "payload"}
#: The tables of the file and their keys.
TABLES = {"drives": DRIVE_KEYS + TENSION_KEYS, "task": TASK_KEYS}
#: Frame keys, in the order of :data:`TEXT_KEYS`.
FRAME_KEYS = ("base_frame", "platform_frame", "payload_frame")


def _where(table: str | None) -> str:
    return "at the top level" if table is None else f"in [{table}]"


def unknown_keys_error(source: str, unknown: Iterable[str], valid: Iterable[str],
                       table: str | None) -> RobotDescriptionError:
    """The error for keys a table does not have: each key, its close match, the valid keys.

    Args:
        source: The file (and table) for the message.
        unknown: The unknown keys.
        valid: The keys the table accepts.
        table: The table's name, None for the top level.
    """
    unknown, valid = sorted(unknown), list(valid)
    parts = []
    for key in unknown:
        close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
        parts.append(f"'{key}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
    shown = ", ".join(f"[{k}]" if k in TABLES and table is None else k for k in valid)
    word = "key" if len(unknown) == 1 else "keys"
    return RobotDescriptionError(
        f"{source}: unknown {word} {', '.join(parts)} {_where(table)}; valid keys {_where(table)}: {shown}. "
        "Fix: correct the spelling or remove the key", value=unknown[0] if len(unknown) == 1 else unknown,
        name=table or "toml")


def check_keys(data: dict, valid: Iterable[str], source: str, table: str | None) -> None:
    """Raise :func:`unknown_keys_error` if ``data`` has a key outside ``valid``."""
    valid = list(valid)
    unknown = set(data) - set(valid)
    if unknown:
        raise unknown_keys_error(source, unknown, valid, table)


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "a number", float: "a number", str: "text", list: "a list",
            dict: "a table"}.get(type(value), type(value).__name__)


def check_layout(data: dict, toml_path: Path) -> None:
    """Check the tables, keys and text values of a parsed robot TOML file.

    Args:
        data: The parsed file.
        toml_path: The file, for the messages.

    Raises:
        RobotDescriptionError: An unknown key or table, a table given as a value, a missing
            table, or a text key (``urdf``, ``*_frame``) that is not a non-empty string,
            or two frame keys naming the same link.
    """
    check_keys(data, [*TEXT_KEYS, *TABLES], str(toml_path), None)
    for key in TEXT_KEYS:
        if key in data and not (isinstance(data[key], str) and data[key].strip()):
            raise RobotDescriptionError(
                f"{toml_path}: {key} must be a non-empty text in quotes, got {data[key]!r} "
                f"({_type_name(data[key])}). Fix: write {key} = \"...\" at the top of the file"
                + (" (a path relative to the TOML file)" if key == "urdf" else " (a link name of the URDF)"),
                value=data[key], name=key)
    frames = {k: data.get(k, TEXT_KEYS[k]) for k in FRAME_KEYS}
    if len(set(frames.values())) != len(frames):
        raise RobotDescriptionError(
            f"{toml_path}: base_frame, platform_frame and payload_frame must name three different links, "
            f"got {frames}. Fix: give each its own link of the URDF", value=frames, name="frames")
    for table, keys in TABLES.items():
        if table not in data:
            raise RobotDescriptionError(f"{toml_path}: missing [{table}] table; add it with the keys "
                                        f"{', '.join(keys)} (see urdf/default_robot.toml)", value=table,
                                        name="table")
        if not isinstance(data[table], dict):
            raise RobotDescriptionError(
                f"{toml_path}: {table} must be the table [{table}], got {table} = {data[table]!r}. Fix: write "
                f"a [{table}] section with the keys {', '.join(keys)} (see urdf/default_robot.toml)",
                value=data[table], name=table)
        check_keys(data[table], keys, str(toml_path), table)
