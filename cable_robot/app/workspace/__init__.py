"""Capacity maps of the workspace (``cable-robot workspace``): the goals (:mod:`.grid`), the
command and its Python API (:mod:`.command`), the figures, table and recording (:mod:`.report`)."""

from .command import workspace

__all__ = ["workspace"]
