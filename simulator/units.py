"""The grid's scale, apart from the settings model so that the command line can show it cheaply."""

CELL_M = 0.0254
"""Side of one grid cell in metres (the paper's 2.54 cm, about 40 cells per metre)."""
