"""Build one native FMU: generate ``model_data.h`` and ``model_names.h``, stage the C sources, compile them
for each platform into ``binaries/<platform>/<modelIdentifier>.<ext>``, write the model description, pack the
archive reproducibly and validate it with fmpy.

Platforms (:data:`PLATFORMS`, ``--platforms host|all|LIST``): FMI 2.0 ``linux64``, ``win64`` and ``darwin64``
(one universal Mach-O of x86_64 and arm64), FMI 3.0 ``x86_64-linux``, ``aarch64-linux``, ``x86_64-windows``,
``x86_64-darwin`` and ``aarch64-darwin``. The compiler is zig's clang (pip ``ziglang``, ``python -m ziglang
cc -target T``) for every platform: one compiler, one set of flags, glibc 2.17 as the floor of the Linux
binaries (zig links against that version's symbols) and macOS 11 as the floor of the Mach-O ones. ``$CC``
(when set) compiles the host platform instead; without ziglang the host platform is compiled with ``cc``.

Flags, the same on every target: ``-std=c99 -O3 -Wall -Wextra -Werror -ffp-contract=off`` (no fused
multiply-add: the C must round like the Python model; -O3 reorders no floating-point operation without
-ffast-math: 15 of the 16 library scenarios give the same bits as at -O2, about 10 % faster; the
gain-scheduled controller's ``pow(V, -1)`` becomes ``1 / V``, one rounding apart, see docs),
``-fvisibility=hidden`` (only the FMI functions, which the FMI headers mark for export, are visible: no
internal symbol of one FMU can interpose another's in a host that loads them globally), ``-fPIC`` where
position-independent code is a choice (ELF, Mach-O) and ``-lm``; zig builds also ``-s`` (no symbol table
beyond the exports, no PDB) and, on ELF and Mach-O, ``-rtlib=none`` (no compiler_rt: the C needs none of its
symbols there). A Windows DLL is compiled to objects and linked without mingw-w64's C runtime, against the
Universal C Runtime (``ucrtbase.dll``) and compiler_rt (the stack probe ``___chkstk_ms`` of frames over a
page) alone, with no entry point (:data:`WINDOWS_LINK`): on a cold zig cache zig would build mingw-w64's
runtime from source first (docs/platforms.md, build times). The FMI 2.0 headers are the project's own (``c/fmi2*.h``, written from the
standard, ``FMI2_FUNCTION_PREFIX`` honoured); the FMI 3.0 headers are the standard's, as fmpy ships them
(``fmpy/c-code``); both are copied into ``sources/`` so that the sources compile anywhere.
"""
import hashlib
import json
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass

from fmus.components import FmuBuildError
from fmus.native.codegen import GENERATORS, header
from fmus.native.description import slave_description
from fmus.native.model_xml import build_description, fmi2_description, fmi3_description, to_bytes
from fmus.native.symbols import names_header
from fmus.packaging import normalize_zip, validate

C_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "c")
COMMON_SOURCES = ("runtime.h", "runtime.c", "plant.h", "plant.c", "linalg.h", "linalg.c")
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
CFLAGS = ("-std=c99", "-O3", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fvisibility=hidden")


@dataclass(frozen=True)
class Platform:
    """One target of the native backend.

    Attributes
    ----------
    name : str, the FMI 3.0 platform tuple (also the ``--platforms`` name)
    zig_target : str, ``zig cc -target`` (the libc version or OS floor included)
    fmi2_folder : str, the FMI 2.0 ``binaries/`` folder ("": FMI 2.0 defines none; both darwin slices go into one
        universal ``darwin64`` binary)
    extension : str, of the shared library
    """
    name: str
    zig_target: str
    fmi2_folder: str
    extension: str


PLATFORMS = (Platform("x86_64-linux", "x86_64-linux-gnu.2.17", "linux64", ".so"),
             Platform("aarch64-linux", "aarch64-linux-gnu.2.17", "", ".so"),
             Platform("x86_64-windows", "x86_64-windows-gnu", "win64", ".dll"),
             Platform("x86_64-darwin", "x86_64-macos.11.0", "darwin64", ".dylib"),
             Platform("aarch64-darwin", "aarch64-macos.11.0", "darwin64", ".dylib"))
PLATFORM_BY_NAME = {p.name: p for p in PLATFORMS}


def host_platform():
    """The :class:`Platform` of this machine; FmuBuildError when it is none of :data:`PLATFORMS`."""
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "windows"}.get(platform.system(), platform.system())
    name = f"{machine}-{system}"
    if name not in PLATFORM_BY_NAME:
        raise FmuBuildError(f"platforms: this machine ({name}) is none of {', '.join(PLATFORM_BY_NAME)}")
    return PLATFORM_BY_NAME[name]


def select_platforms(text):
    """Platform names of ``--platforms``: "all", "host" or a comma-separated list of platform names or FMI 2.0
    folders (``linux64``, ``win64``, ``darwin64`` = both darwin platforms); FmuBuildError naming a bad one."""
    if text in (None, "all"):
        return tuple(p.name for p in PLATFORMS)
    if text == "host":
        return (host_platform().name,)
    names = []
    for item in str(text).split(","):
        item = item.strip()
        found = [p.name for p in PLATFORMS if item in (p.name, p.fmi2_folder)] if item else []
        if not found:
            raise FmuBuildError(f"platforms: {item!r} is not host, all or one of "
                                f"{', '.join(list(PLATFORM_BY_NAME) + ['linux64', 'win64', 'darwin64'])}")
        names += [n for n in found if n not in names]
    return tuple(p.name for p in PLATFORMS if p.name in names)


def platform_folder(fmi_version):
    """binaries/ subfolder and library extension of this machine."""
    p = host_platform()
    return (p.fmi2_folder if fmi_version == 2 else p.name), p.extension


def fmi_header_dir(fmi_version=3):
    """Folder of the FMI headers the sources are compiled with: the project's FMI 2.0 headers (``c/``), the
    FMI 3.0 headers fmpy ships."""
    if fmi_version == 2:
        return C_DIR
    import fmpy
    return os.path.join(os.path.dirname(fmpy.__file__), "c-code")


def zig_available():
    """True when the ziglang package (zig's clang as ``python -m ziglang cc``) is installed."""
    import importlib.util
    return importlib.util.find_spec("ziglang") is not None


def compiler(platform_name=None):
    """The compiler command for a platform (default: the host's): ``$CC`` for the host when set, else zig with
    the platform's target, else ``cc`` for the host; FmuBuildError for a cross target without zig."""
    target = PLATFORM_BY_NAME[platform_name] if platform_name else host_platform()
    is_host = target == host_platform() if platform_name else True
    if is_host and os.environ.get("CC"):
        return [os.environ["CC"]], False
    if zig_available():
        return [sys.executable, "-m", "ziglang", "cc", "-target", target.zig_target], True
    if is_host:
        return ["cc"], False
    raise FmuBuildError(f"platforms: {target.name} needs zig to cross-compile (pip install ziglang, or "
                        "--platforms host)")


def not_covered(spec):
    """Why the native backend cannot build ``spec`` (one line), or None when it has C for it (the spec names its
    C file, ``native_c``, whose ``model_data.h`` generator :data:`fmus.native.codegen.GENERATORS` has)."""
    if spec.native_c in GENERATORS:
        return None
    return "the native backend has no C implementation of this FMU yet (use --backend pythonfmu)"


def build_native_fmu(spec, out_dir, described, fmi_version=2, provenance=None, platforms=None):
    """Build, normalise and validate one native FMU; returns its path.

    ``described``: (slave, FMI 2.0 description root) of the FMU's pythonfmu slave
    (:func:`fmus.pythonfmu.describe.describe_slave`), the source of its variables and numbers.
    ``provenance``: the record of :func:`fmus.components.provenance`, written to
    ``resources/provenance.json`` as the pythonfmu FMUs have it (also in the model description,
    taken from the slave's).
    ``platforms``: platform names (:func:`select_platforms`; default all of :data:`PLATFORMS`; FMI 2.0 has no
    folder for ``aarch64-linux``, which it skips).
    """
    if not_covered(spec):
        raise FmuBuildError(f"{spec.key}: {not_covered(spec)}")
    if fmi_version not in (2, 3):
        raise FmuBuildError(f"fmi-version: must be 2 or 3, got {fmi_version!r}")
    platforms = select_platforms("all") if platforms is None else tuple(platforms)
    folders = binary_folders(platforms, fmi_version)
    if not folders:
        raise FmuBuildError(f"platforms: none of {', '.join(platforms)} has an FMI {fmi_version}.0 folder")
    c_file, generator = spec.native_c, GENERATORS[spec.native_c]
    desc = slave_description(spec, described)
    api = f"fmi{fmi_version}_api.c"
    sources = {}
    for name in COMMON_SOURCES + tuple(spec.native_sources) + (c_file, api):
        with open(os.path.join(C_DIR, name), "rb") as fh:
            sources[name] = fh.read()
    for name in FMI_HEADERS[fmi_version]:
        with open(os.path.join(fmi_header_dir(fmi_version), name), "rb") as fh:
            sources[name] = fh.read()
    component = generator(desc)
    digest = hashlib.sha256()
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name])
    digest.update("\n".join(component).encode())
    if fmi_version == 2:
        root, guid = fmi2_description(desc, spec.model_identifier, digest.digest(),
                                      sorted(sources))
    else:
        root, guid = fmi3_description(desc, spec.model_identifier, digest.digest())
    sources["model_data.h"] = header(desc, guid, component, independent_time=fmi_version == 3).encode()
    sources["model_names.h"] = names_header(spec.model_identifier, sources).encode()
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"native_{spec.key}_") as tmp:
        src_dir = os.path.join(tmp, "sources")
        os.makedirs(src_dir)
        for name, data in sources.items():
            with open(os.path.join(src_dir, name), "wb") as fh:
                fh.write(data)
        if provenance is not None:
            os.makedirs(os.path.join(tmp, "resources"))
            with open(os.path.join(tmp, "resources", "provenance.json"), "w") as fh:
                json.dump(provenance, fh, indent=1, sort_keys=True)
        if fmi_version == 3:
            with open(os.path.join(src_dir, "buildDescription.xml"), "wb") as fh:
                fh.write(to_bytes(build_description(spec.model_identifier, sorted(sources))))
        c_files = sorted(n for n in sources if n.endswith(".c"))
        scratch = os.path.join(tmp, "scratch")
        for folder, names in folders.items():
            bin_dir = os.path.join(tmp, "binaries", folder)
            os.makedirs(bin_dir)
            library = os.path.join(bin_dir, spec.model_identifier + PLATFORM_BY_NAME[names[0]].extension)
            slices = []
            for name in names:
                os.makedirs(scratch)
                out = os.path.join(scratch, os.path.basename(library))
                compile_library(src_dir, c_files, out, tmp, platform_name=name)
                with open(out, "rb") as fh:
                    slices.append(fh.read())
                shutil.rmtree(scratch)
            with open(library, "wb") as fh:
                fh.write(slices[0] if len(slices) == 1 else universal_macho(slices))
        with open(os.path.join(tmp, "modelDescription.xml"), "wb") as fh:
            fh.write(to_bytes(root))
        raw = os.path.join(tmp, "raw.fmu")
        target = os.path.join(out_dir, f"{spec.model_identifier}.fmu")
        _pack(tmp, raw)
        normalize_zip(raw, target)
    problems = validate(target)
    if problems:
        raise FmuBuildError(f"{spec.key}: fmpy validation: {problems[0]} ({len(problems)} problem(s))")
    return target


def binary_folders(platforms, fmi_version):
    """{binaries/ folder: [platform names compiled into its one library]} of ``platforms`` for an FMI version
    (FMI 2.0: ``darwin64`` holds both darwin slices as one universal binary, ``aarch64-linux`` has no folder)."""
    folders = {}
    for name in platforms:
        p = PLATFORM_BY_NAME[name]
        folder = p.fmi2_folder if fmi_version == 2 else p.name
        if folder:
            folders.setdefault(folder, []).append(name)
    return folders


def universal_macho(slices):
    """A universal ("fat") Mach-O of thin 64-bit Mach-O images (the format lipo writes: a big-endian header,
    one fat_arch per slice with its cpu type and subtype read from the slice, slices aligned to 2^14 bytes)."""
    align = 14
    header = struct.pack(">II", 0xCAFEBABE, len(slices))
    offset = len(header) + 20 * len(slices)
    archs, body = [], b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<III", data)
        if magic != 0xFEEDFACF:
            raise FmuBuildError("darwin64: a slice is not a 64-bit Mach-O image")
        offset = -(-offset // (1 << align)) * (1 << align)
        pad = offset - len(header) - 20 * len(slices) - len(body)
        body += b"\0" * pad + data
        archs.append(struct.pack(">iiIII", cputype, cpusubtype, offset, len(data), align))
        offset += len(data)
    return header + b"".join(archs) + body


def _pack(tmp, raw):
    import zipfile
    with zipfile.ZipFile(raw, "w") as z:
        for dirpath, _, filenames in os.walk(tmp):
            for fn in filenames:
                path = os.path.join(dirpath, fn)
                rel = os.path.relpath(path, tmp).replace(os.sep, "/")
                if rel == "raw.fmu":
                    continue
                z.write(path, rel)


#: zig flags of the ELF and Mach-O libraries that leave out compiler_rt, which zig builds from source on a cold
#: cache for each target (docs/platforms.md) and whose symbols the FMUs' C needs none of there (on ELF an
#: undefined one would be left to the loader: tests/test_platforms.py checks that every undefined symbol is a
#: versioned glibc one; the Mach-O linker refuses undefined symbols).
ZIG_NO_RUNTIME = ("-rtlib=none",)
#: The Windows DLLs' link (zig): no mingw-w64 C runtime (which zig compiles from hundreds of sources on a cold
#: cache, about 100 s of CPU), compiler_rt kept (the stack probe ``___chkstk_ms`` of the functions with frames
#: over a page; PE refuses undefined symbols), no entry point (the C has no constructor, TLS or atexit for one
#: to run), the PE time stamp a hash of the image (``-Brepro``, as zig links it with the runtime: reproducible
#: bytes), the Universal C Runtime's DLL as the one import library and win_ucrt_shim.c for the two functions
#: it lacks.
WINDOWS_LINK = ("-nostdlib", "-rtlib=compiler-rt", "-Wl,--no-entry", "-Wl,-Brepro")
WINDOWS_LIBS = ("-lucrtbase",)
WINDOWS_SHIM = os.path.join(C_DIR, "win_ucrt_shim.c")


def compile_library(src_dir, c_files, library, work_dir, extra_flags=(), platform_name=None):
    """Compile ``c_files`` of ``src_dir`` into the shared library ``library`` for a platform (default: the host)
    with :data:`CFLAGS`; FmuBuildError with the compiler's first error.

    With zig the ELF and Mach-O targets leave compiler_rt out (:data:`ZIG_NO_RUNTIME`); a Windows DLL is
    compiled to objects first (with the mingw-w64 headers as zig gives them, their inline functions on) and
    linked without the C runtime (:data:`WINDOWS_LINK`)."""
    target = PLATFORM_BY_NAME[platform_name] if platform_name else host_platform()
    command, is_zig = compiler(platform_name)
    flags = list(CFLAGS) + ([] if target.extension == ".dll" else ["-fPIC"]) + (["-s"] if is_zig else [])
    if target.extension == ".dylib":     # the install name: not the build's absolute path (reproducible bytes)
        flags.append(f"-Wl,-install_name,@rpath/{os.path.basename(library)}")
    prefix_map = f"-ffile-prefix-map={work_dir}=."
    if is_zig and target.extension == ".dll":
        objects_dir = os.path.join(os.path.dirname(library), "objects")
        os.makedirs(objects_dir, exist_ok=True)
        objects = []
        for c_file in list(c_files) + [WINDOWS_SHIM]:
            obj = os.path.join(objects_dir, os.path.splitext(os.path.basename(c_file))[0] + ".obj")
            _run_compiler([*command, *CFLAGS, *extra_flags, "-U__CRT__NO_INLINE", prefix_map,
                           f"-ffile-prefix-map={C_DIR}=.", "-I", ".", "-c", "-o", obj, c_file], src_dir, target)
            objects.append(obj)
        _run_compiler([*command, *WINDOWS_LINK, "-s", "-shared", "-o", library, *objects,
                       *WINDOWS_LIBS], src_dir, target)
        shutil.rmtree(objects_dir)
        return
    cmd = [*command, *flags, *(ZIG_NO_RUNTIME if is_zig else ()), *extra_flags, prefix_map, "-shared", "-I", ".",
           "-o", library, *c_files, "-lm"]
    _run_compiler(cmd, src_dir, target)


def _run_compiler(cmd, src_dir, target):
    try:
        proc = subprocess.run(cmd, cwd=src_dir, capture_output=True, text=True)
    except OSError as err:
        raise FmuBuildError(f"C compiler {cmd[0]!r}: cannot run it ({err}); set CC") from None
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if "error" in ln] or proc.stderr.splitlines() or ["no message"]
        raise FmuBuildError(f"C compiler ({target.name}): {lines[0]}")
