"""The slave classes of the pythonfmu backend, one module per FMU (unique module and class names).

Each FMU's entry script (the file pythonfmu's binary runs, written by
:func:`fmus.pythonfmu.build.entry_script`) only imports its class from here:
pythonfmu 0.7.0 executes that script again at every ``fmi2Instantiate``, and a
class defined in it would be created anew (and kept alive by the binary) at
every instantiation.

May import: ``models``, ``design`` (the modules vendored into the FMU, see
``fmus.components.FmuSpec``), ``fmus.pythonfmu`` (slave base, numerics).
"""
