"""Design: trim, linearisation, mode analysis and (later) LPV models,
controllers and FDI filters, each writing JSON design artifacts.

Command line: ``python -m design --help``.
"""
