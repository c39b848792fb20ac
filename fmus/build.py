"""Build the project's FMUs from the current design artifacts, reproducibly.

``build_fmus(out_dir)`` (CLI: ``python -m fmus build -o DIR``):

1. makes sure the design artifacts exist under ``artifacts_dir``
   (default ``build/design``), running the design step that writes each
   missing one (:func:`fmus.components.ensure_artifacts`);
2. builds each FMU of :func:`fmus.components.default_specs` (:data:`fmus.components.FMU_SPECS`, and the
   projection bank's FMU where it is the aircraft's default longitudinal bank) with the backend
   (:mod:`fmus.pythonfmu.build` by default, or the C backend :mod:`fmus.native.build`);
3. validates every FMU with ``fmpy.validation.validate_fmu`` (a problem
   fails the build) and writes ``DIR/build_manifest.json``.
"""
import json
import os
import sys

from fmus.components import (DEFAULT_ARTIFACTS_DIR, DEFAULT_OUTPUT_DIR, FmuBuildError,
                             aircraft_data_record, alarm_thresholds, default_specs, ensure_artifacts, provenance,
                             spec_by_key, specs_for_aircraft)
from design.common.atomic_files import write_text
from fmus.packaging import sha256_of, validate

BACKENDS = ("pythonfmu", "native")




def build_fmus(out_dir=DEFAULT_OUTPUT_DIR, artifacts_dir=DEFAULT_ARTIFACTS_DIR, only=None, aircraft="faser",
               substeps=1, log=sys.stderr, backend="pythonfmu", fmi_version=2, thresholds=None, platforms=None):
    """Build the FMUs (all, or the keys in ``only``) into ``out_dir``.

    ``backend`` "pythonfmu" (FMI 2.0 only) or "native" (C, ``fmi_version`` 2 or 3, :mod:`fmus.native`).
    ``thresholds``: list of thresholds files (``python -m harness thresholds``), one per FDI bank, whose
    alarm parameters the FDI FMUs get as defaults (``resources/artifacts/alarm.json``; file, sha256 and
    provenance in the manifest); None: the committed ones (:func:`fmus.components.alarm_thresholds`).
    ``platforms`` (native only): "all" (the default), "host" or a comma-separated list of platforms
    (:func:`fmus.native.build.select_platforms`).

    Returns
    -------
    dict, the build manifest also written to ``out_dir/build_manifest.json``:
    ``fmus`` {key: {file, model_identifier, sha256, artifacts}}, ``skipped`` {key: why} (FMUs the
    aircraft cannot have, :func:`fmus.components.specs_for_aircraft`)

    Raises
    ------
    FmuBuildError
        A key of ``only`` the aircraft cannot have, or a failed step (one line).
    ``aircraft_data`` {name, file, sha256, aero_tables, aero_tables_sha256} and
    ``fmus`` {key: {file, model_identifier, sha256, artifacts, provenance}} (provenance: the aircraft
    data and the design point, also in each FMU's model description)
    """
    from design.common.progress import ProgressBar
    if backend not in BACKENDS:
        raise FmuBuildError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    if fmi_version not in (2, 3):
        raise FmuBuildError(f"fmi-version: must be 2 or 3, got {fmi_version!r}")
    if backend == "pythonfmu" and fmi_version != 2:
        raise FmuBuildError("fmi-version: the pythonfmu backend builds FMI 2.0 only (use --backend native for 3)")
    if backend == "pythonfmu" and platforms not in (None, "host"):
        raise FmuBuildError("platforms: the pythonfmu backend ships pythonfmu's binaries (use --backend native)")
    if backend == "native":
        from fmus.native.build import build_native_fmu, select_platforms
        from fmus.pythonfmu.describe import describe_slave
        native_platforms = select_platforms(platforms)

        def build_fmu(spec, out, paths, ac, sub):      # the variables and numbers of the pythonfmu slave, in C
            return build_native_fmu(spec, out, describe_slave(spec, paths, ac, sub), fmi_version,
                                    provenance(spec, paths, ac), native_platforms)
    else:
        from fmus.pythonfmu.build import build_fmu
    specs = [spec_by_key(k) for k in only] if only else default_specs(aircraft)
    specs, skipped = specs_for_aircraft(specs, aircraft)
    if backend == "native":             # components without C yet: skipped, and said so on stderr
        from fmus.native.build import not_covered
        skipped.update({s.key: not_covered(s) for s in specs if not_covered(s)})
        specs = [s for s in specs if not not_covered(s)]
    if only and skipped:
        key, why = next(iter(skipped.items()))
        raise FmuBuildError(f"only: no {key} FMU for {aircraft}: {why}")
    for key, why in skipped.items():
        if log is not None:
            log.write(f"fmus build: {key} skipped: {why}\n")
    alarm = alarm_thresholds(thresholds, aircraft)      # checked before anything is built
    artifact_paths = ensure_artifacts(specs, artifacts_dir, aircraft, log)
    artifact_paths.update({f"alarm:{bank}": entry for bank, entry in alarm.items()})
    for spec in specs:                  # every residual of the bank in its thresholds file (before building)
        entry = artifact_paths.get(f"alarm:{spec.alarm_bank}") if spec.alarm_bank else None
        names = bank_residuals(spec, artifact_paths) if entry else None
        if names:
            from design.fdi.alarm import check_thresholds
            check_thresholds(entry[1], os.path.basename(entry[0]), channels=names)
    manifest = {"format": "fmu-build-manifest", "version": 1, "aircraft": aircraft, "backend": backend,
                "fmi_version": fmi_version, **({"platforms": list(native_platforms)} if backend == "native" else {}),
                "aircraft_data": aircraft_data_record(aircraft), "fmus": {}}
    if skipped:
        manifest["skipped"] = skipped
    old = _read_manifest(out_dir)
    if old and old.get("aircraft", aircraft) != aircraft:
        raise FmuBuildError(f"output: {out_dir} holds the FMUs of {old['aircraft']}, not {aircraft}; "
                            "give another folder (-o)")
    with ProgressBar(len(specs), "building FMUs", stream=log) as bar:
        for spec in specs:
            path = build_fmu(spec, out_dir, artifact_paths, aircraft, substeps)
            manifest["fmus"][spec.key] = {
                "file": os.path.basename(path), "model_identifier": spec.model_identifier,
                "description": spec.description, "sha256": sha256_of(path),
                "artifacts": {a: sha256_of(artifact_paths[a]) for _, a in spec.artifacts},
                "provenance": provenance(spec, artifact_paths, aircraft)}
            if spec.alarm_bank and f"alarm:{spec.alarm_bank}" in artifact_paths:
                path, doc = artifact_paths[f"alarm:{spec.alarm_bank}"]
                manifest["fmus"][spec.key]["alarm_thresholds"] = {
                    "file": os.path.basename(path), "sha256": sha256_of(path), "channels": doc["channels"],
                    "provenance": doc["provenance"]}
            bar.update()
    if only and old:
        merged = dict(old.get("fmus", {}))
        merged.update(manifest["fmus"])
        manifest["fmus"] = merged
    write_text(os.path.join(out_dir, "build_manifest.json"), json.dumps(manifest, indent=1, sort_keys=True))
    return manifest


def bank_residuals(spec, artifact_paths):
    """The residual names of an FDI FMU from its bank artifact (the spec's ``residual_names``; None when it has
    none or the artifact does not say: the slave checks the thresholds file then)."""
    if not spec.residual_names:
        return None
    artifact, entries, name = spec.residual_names
    try:
        with open(artifact_paths[artifact]) as fh:
            return [str(e[name]) for e in json.load(fh)[entries]]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _read_manifest(out_dir):
    try:
        with open(os.path.join(out_dir, "build_manifest.json")) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None
