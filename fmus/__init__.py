"""FMI 2.0 co-simulation FMUs of the aircraft, its controllers, the FDI filter bank and a fault injector.

Built with pythonfmu from the design artifacts: ``python -m fmus build -o build/fmus``.
Slave scripts live in ``fmus/slaves/`` (one unique module and class name per FMU);
:mod:`fmus.slave_base` completes their model descriptions; :mod:`fmus.build` stages,
packs, normalises and validates them.
"""
