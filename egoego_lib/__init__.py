"""EgoEgo reproduction workbook library (see README.md and egoego_lib/conventions.py)."""

__version__ = "0.1.0"
