"""The pythonfmu backend: FMI 2.0 co-simulation slaves written in Python.

``slaves/`` holds one slave class module per FMU (unique module and class names; :mod:`.build`
writes each FMU's entry script, which only imports the class); :mod:`.shared_models` keeps the
aircraft data read once per process;
:mod:`.slave_base` completes their model descriptions and works around two
pythonfmu 0.7.0 reference-counting bugs; :mod:`.lti`, :mod:`.lti_slave` and
:mod:`.gain_schedule` are the numerics the controller slaves run;
:mod:`.build` stages and packs the FMUs.

May import: ``models``, ``design``, ``fmus.components``, ``fmus.packaging``.
The slaves import only what is vendored into the FMU (see ``FmuSpec``).
"""
