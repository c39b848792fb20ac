"""fmpy co-simulation harness: scenario files, declared wiring, a fixed-step master, metrics and reports.

``python -m harness run SCENARIO.toml -o DIR``; see :mod:`harness.run`.

The top layer: may import ``fmus``, ``design`` and ``models``; nothing imports it.
"""
