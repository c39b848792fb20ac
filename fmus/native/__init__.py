"""The native backend: self-contained C FMUs (FMI 2.0 and FMI 3.0 co-simulation), no Python at run time.

``python -m fmus build --backend native [--fmi-version 2|3] -o DIR`` builds
every FMU of :data:`fmus.components.FMU_SPECS` as C compiled with the
system C compiler into ``binaries/<platform>/``, with the sources in the
FMU (``sources/``, and ``sources/buildDescription.xml`` for FMI 3.0).

==================  ==========================================================
``c/``              the C: ``runtime.{h,c}`` (variables by value reference,
                    logging, the input and parameter checks), ``fmi2_api.c``,
                    ``fmi3_api.c`` (the FMI interfaces over the runtime),
                    ``plant.{h,c}`` (models/ in C: both aerodynamic model
                    kinds, propeller or turbofans, thrust line, wind),
                    ``linalg.{h,c}`` and one file per component
                    (``aircraft.c``, ``fault_injector.c``,
                    ``lti_controller.c``, ``envelope.c``,
                    ``gain_scheduled.c``, ``lateral.c``, ``filter_bank.c``,
                    ``full_bank.c``, ``environment.c``, ``sensors.c``;
                    the last two with ``random_stream.{h,c}``, the twin of
                    ``models/random_stream.py``)
``description.py``  the variables of each FMU, read from its pythonfmu
                    slave's description (one description: names, value
                    references, units, causality, start values and
                    dependencies cannot drift)
``codegen.py``      ``model_data.h`` of a component: its variable table and
                    the constants of its design artifacts and aircraft data
                    as static arrays
``model_xml.py``    the FMI 2.0 and FMI 3.0 ``modelDescription.xml`` and the
                    FMI 3.0 ``buildDescription.xml``
``build.py``        stages the sources, compiles, packs and validates an FMU
==================  ==========================================================

May import: ``models``, ``design``, ``fmus.components``, ``fmus.packaging``;
never ``fmus.pythonfmu`` (its sibling: :mod:`fmus.build` hands over the
slave whose variables and numbers the C reproduces) nor ``harness``.
"""
