"""Design: from the nonlinear aircraft model to LPV models, controllers and FDI filters.

Each capability is a subpackage; each writes JSON design artifacts. Command
line: ``python -m design --help`` (:mod:`design.__main__` wires the commands).

==================  ===========================================================
``common/``         command-line types, JSON reading, progress bars
``numerics/``       linear-systems numerics used by more than one capability:
                    nu-gap and stability margin, common Lyapunov LMIs,
                    Routh-Hurwitz conditions
``flight/``         trim, linearisation, modes, locus, extended local
                    stability, nondimensional stability derivatives
``qlpv/``           Shin's quasi-LPV models over the non-trim region
``polytopic/``      Fujimori's descriptor polytopic model, LMI gain scheduling,
                    nu-gap and margin maps
``fdi/``            geometric LPV fault detection and isolation: subspace
                    algebra, filter design, filter bank files, the aircraft
                    FDI model, the paper's worked example
``control/``        H-infinity tracking controller and the LTI controller file
``closed_loop/``    the controller (and FDI bank) flown with the plant in
                    Python: design checks and the FDI experiments
``report/``         the reproduction report: every checkable claim of the
                    three papers beside the project's computed result (HTML)
==================  ===========================================================

Imports point one way: ``models`` <- ``design`` <- ``fmus`` <- ``harness``.
Inside ``design``: ``common``, ``numerics`` <- ``flight`` <- ``qlpv``,
``polytopic``, ``fdi``, ``control`` <- ``closed_loop`` <- ``report`` <- ``__main__``.
``tests/test_import_layers.py`` enforces both and the absence of any cycle.
"""
