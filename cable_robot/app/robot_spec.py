"""A robot file as a value that can travel to a worker: its path, its texts and their hash.

A Dask worker on another machine may not see the driver's files. A :class:`RobotSpec`
carries the TOML and URDF texts; :meth:`RobotSpec.local_path` gives the original file
where it exists with the same contents, else a copy in the temporary directory. The
digest is the robot's identity: a sweep's point names it, so editing a robot file makes
new points, and a worker loads each robot once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import tempfile
from pathlib import Path

from ..atomic import write_text_atomic
from ..config import default_robot_path, robot_files
from ..errors import RobotDescriptionError


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """A robot file and its contents.

    Attributes:
        path: The TOML file (absolute).
        name: Its stem (the robot's name).
        toml_text: The TOML file's text.
        urdf_text: The text of the URDF it names.
        digest: sha256 of both texts, hex (the robot's identity in the result table).
        tf: The task's move duration [s] (the sweep's default duration).
    """

    path: str
    name: str
    toml_text: str
    urdf_text: str
    digest: str
    tf: float

    @property
    def ident(self) -> str:
        """``<name>-<first 10 hex digits of the digest>``."""
        return f"{self.name}-{self.digest[:10]}"

    @classmethod
    def read(cls, path: str | Path | None = None) -> "RobotSpec":
        """Read a robot file.

        Args:
            path: The robot's TOML (or URDF with a TOML beside it); the bundled robot when None.

        Returns:
            The spec.

        Raises:
            RobotDescriptionError: The file or the URDF it names is missing or malformed.
        """
        toml_path, data, urdf = robot_files(Path(path) if path is not None else default_robot_path())
        toml_text, urdf_text = toml_path.read_text(), urdf.read_text()
        digest = hashlib.sha256(toml_text.encode() + b"\0" + urdf_text.encode()).hexdigest()
        raw = (data.get("task") or {}).get("tf") if isinstance(data.get("task"), dict) else None
        tf = float(raw) if isinstance(raw, (int, float)) and not isinstance(raw, bool) else float("nan")
        if not (math.isfinite(tf) and tf > 0):
            got = "none" if raw is None else repr(raw)
            raise RobotDescriptionError(f"{toml_path}: [task] needs tf = <move duration in s, > 0>, got {got}",
                                        value=str(toml_path), name="tf")
        return cls(path=str(toml_path), name=toml_path.stem, toml_text=toml_text, urdf_text=urdf_text,
                   digest=digest, tf=tf)

    def local_path(self) -> Path:
        """A path this process can load the robot from.

        The original file when it exists here with the same contents; otherwise (a worker
        on another machine) the two texts written to ``<tmp>/cable_robot-robots/<ident>/``
        with the TOML's ``urdf`` key pointing at the copy.

        Returns:
            The TOML file to load.

        Raises:
            OSError: The copy cannot be written.
        """
        p = Path(self.path)
        try:
            if p.is_file() and p.read_text() == self.toml_text:
                _, _, urdf = robot_files(p)
                if urdf.read_text() == self.urdf_text:
                    return p
        except (OSError, ValueError):
            pass
        folder = Path(tempfile.gettempdir()) / "cable_robot-robots" / self.ident
        folder.mkdir(parents=True, exist_ok=True)
        urdf_copy = folder / f"{self.name}.urdf"
        # the key bare or quoted (``"urdf" = ...`` is TOML too), on its own line
        toml, found = re.subn(r'(?m)^[ \t]*(?:urdf|"urdf"|\'urdf\')[ \t]*=.*$', f'urdf = "{urdf_copy.name}"',
                              self.toml_text)
        if not found:  # no urdf key: the URDF of the same stem
            toml = f'urdf = "{urdf_copy.name}"\n' + toml
        # atomic: worker processes on one machine may write the same copy at once
        write_text_atomic(urdf_copy, self.urdf_text)
        write_text_atomic(folder / f"{self.name}.toml", toml)
        return folder / f"{self.name}.toml"
