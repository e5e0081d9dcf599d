"""Design spaces of anchor geometries (model layer): the parameters, the map to the anchors,
the design file and the export of a design as a robot (docs/design.md)."""

from .export import design_texts, write_design
from .load import design_space, read_design_file
from .space import DesignSpace, Move, Parameter

__all__ = ["DesignSpace", "Move", "Parameter", "design_space", "design_texts", "read_design_file", "write_design"]
