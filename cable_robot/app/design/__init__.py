"""``cable-robot design``: optimise the anchor geometry for the DLCC (docs/design.md)."""
