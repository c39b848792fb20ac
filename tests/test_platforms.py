"""The native FMUs on every desktop platform (issue 26): the binaries of each platform in the FMU, Linux ones that
need glibc 2.17 at most, every binary exporting only FMI functions, the Windows DLLs run under wine and the
aarch64 Linux binaries under qemu-user by benchmarks/c_master.c cross-compiled with the same zig (equal to the
x86-64 Linux run to 1e-12), the macOS binaries checked by their Mach-O headers, and the sources of the loop's
FMUs linked into one program (every internal symbol prefixed) running the closed loop as fmpy does.

The FMUs of every platform are built once per process (tests/fmu_test_support.py built_native_all_platforms:
the four FMUs of the default scenario, FMI 2.0 and 3.0). wine: ``apt-get install wine64`` (Debian) ; qemu:
``apt-get install qemu-user libc6-arm64-cross``; docs/platforms.md.
"""
import dataclasses
import os
import re
import shutil
import struct
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from fmu_test_support import LOOP_FMUS, REPO, built_native_all_platforms, built_native_fmus

sys.path.insert(0, os.path.join(REPO, "benchmarks"))

FMI3_HEADERS = None
WINE = shutil.which("wine64") or shutil.which("wine")
QEMU = shutil.which("qemu-aarch64")
AARCH64_SYSROOT = "/usr/aarch64-linux-gnu"
NO_WINE = "wine is not installed (Debian/Ubuntu: apt-get install wine64; see docs/platforms.md)"
NO_QEMU = ("qemu-user or the arm64 C library is not installed (Debian/Ubuntu: apt-get install qemu-user "
           "libc6-arm64-cross; see docs/platforms.md)")
FOLDERS = {2: {"linux64", "win64", "darwin64"},
           3: {"x86_64-linux", "aarch64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin"}}
STOP_TIME = 60.0        # s of the default scenario: both faults of it (elevator 40-70 s) switch on


def _model_identifiers():
    from fmus.components import spec_by_key
    return [spec_by_key(k).model_identifier for k in LOOP_FMUS]


def _binaries(fmi_version):
    """{(model identifier, folder): bytes} of every binary of the loop's FMUs."""
    out = {}
    for mid in _model_identifiers():
        with zipfile.ZipFile(os.path.join(built_native_all_platforms(fmi_version), mid + ".fmu")) as z:
            for name in z.namelist():
                if name.startswith("binaries/"):
                    out[(mid, name.split("/")[1])] = z.read(name)
    return out


def _standard_functions(fmi_version):
    """The function names the standard's header declares (FMI 2.0: ours, written from the standard; FMI 3.0: the
    standard's, as fmpy ships it)."""
    from fmus.native.build import fmi_header_dir
    text = open(os.path.join(fmi_header_dir(fmi_version), f"fmi{fmi_version}Functions.h")).read()
    return set(re.findall(rf"FMI{fmi_version}_Export\s+fmi{fmi_version}\w+TYPE\s+(fmi{fmi_version}\w+);", text))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_every_platform_is_in_the_fmus_and_the_fmi2_darwin64_binary_is_universal(fmi_version):
    binaries = _binaries(fmi_version)
    for mid in _model_identifiers():
        assert {folder for m, folder in binaries if m == mid} == FOLDERS[fmi_version], mid
    if fmi_version == 2:
        assert all(struct.unpack_from(">I", data)[0] == 0xCAFEBABE for (_, f), data in binaries.items()
                   if f == "darwin64")
        assert {a["cpu"] for a in _macho_slices(binaries[("AircraftFmu", "darwin64")])} == {"x86_64", "arm64"}


def _readelf(data, tmp_path, name):
    if not shutil.which("readelf"):
        pytest.skip("readelf (binutils) is not installed")
    path = tmp_path / name
    path.write_bytes(data)
    return subprocess.run(["readelf", "--dyn-syms", "-W", str(path)], capture_output=True, text=True,
                          check=True).stdout


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_linux_binaries_need_glibc_2_17_at_most_and_export_only_fmi_functions(fmi_version, tmp_path):
    standard = _standard_functions(fmi_version)
    checked = 0
    for (mid, folder), data in _binaries(fmi_version).items():
        if "linux" not in folder:
            continue
        table = _readelf(data, tmp_path, f"{mid}_{folder}.so")
        versions = [tuple(map(int, v)) for v in re.findall(r"@GLIBC_(\d+)\.(\d+)", table)]
        assert versions and max(versions) <= (2, 17), (mid, folder, max(versions))
        defined, unresolved = set(), set()
        for line in table.splitlines():
            fields = line.split()
            if len(fields) >= 8 and fields[4] in ("GLOBAL", "WEAK") and fields[6] != "UND":
                defined.add(fields[7].split("@")[0])
            elif len(fields) >= 8 and fields[4] == "GLOBAL" and fields[6] == "UND" and "@GLIBC_" not in fields[7]:
                unresolved.add(fields[7])
        assert defined <= standard and f"fmi{fmi_version}DoStep" in defined, (mid, folder, defined - standard)
        # every symbol the library needs is glibc's (a compiler_rt one, which the build leaves out, would be
        # left undefined by the ELF linker for the loader to miss)
        assert not unresolved, (mid, folder, unresolved)
        checked += 1
    assert checked == len(LOOP_FMUS) * (1 if fmi_version == 2 else 2)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_windows_dlls_export_only_fmi_functions(fmi_version, tmp_path):
    if not shutil.which("objdump"):
        pytest.skip("objdump (binutils) is not installed")
    standard = _standard_functions(fmi_version)
    for (mid, folder), data in _binaries(fmi_version).items():
        if folder not in ("win64", "x86_64-windows"):
            continue
        path = tmp_path / f"{mid}.dll"
        path.write_bytes(data)
        text = subprocess.run(["objdump", "-p", str(path)], capture_output=True, text=True, check=True).stdout
        table = text.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
        exported = set(re.findall(r"\]\s+(\w+)", table))
        assert exported <= standard and f"fmi{fmi_version}DoStep" in exported, (mid, exported - standard)
        # linked against the Universal C Runtime alone (no mingw-w64 runtime, fmus/native/build.py)
        assert set(re.findall(r"DLL Name: (\S+)", text)) == {"ucrtbase.dll"}, (mid, text)


# ------------------------------------------------------------------ Mach-O, read here from the format
CPU = {0x01000007: "x86_64", 0x0100000C: "arm64"}
LC_VERSION_MIN_MACOSX, LC_BUILD_VERSION = 0x24, 0x32
LC_DYLD_INFO_ONLY, LC_DYLD_EXPORTS_TRIE = 0x80000022, 0x80000033
#: What zig's Mach-O linker puts in every image's export trie besides the code's exports: the image's own header
#: (__mh_dylib_header) and its DSO handle (___dso_handle), data symbols of the image, not functions; no
#: exported-symbols list removes them (docs/platforms.md).
MACHO_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}


def _macho_slices(data):
    """[{cpu, minos (major, minor), exports}] of a thin or universal Mach-O (64-bit slices)."""
    magic = struct.unpack_from(">I", data)[0]
    if magic == 0xCAFEBABE:
        n = struct.unpack_from(">I", data, 4)[0]
        ranges = [struct.unpack_from(">iiIII", data, 8 + 20 * i)[2:4] for i in range(n)]
        return [_macho_thin(data[off:off + size]) for off, size in ranges]
    return [_macho_thin(data)]


def _macho_thin(data):
    magic, cputype, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", data)
    assert magic == 0xFEEDFACF and filetype == 6, "not a 64-bit Mach-O dylib"   # MH_DYLIB
    offset, minos, exports = 32, None, set()
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, offset)
        if cmd == LC_BUILD_VERSION:
            version = struct.unpack_from("<IIII", data, offset + 8)[1]
            minos = (version >> 16, (version >> 8) & 0xFF)
        elif cmd == LC_VERSION_MIN_MACOSX:
            version = struct.unpack_from("<I", data, offset + 8)[0]
            minos = (version >> 16, (version >> 8) & 0xFF)
        elif cmd == LC_DYLD_INFO_ONLY:        # the export trie: what dyld lets a host look up
            export_off, export_size = struct.unpack_from("<II", data, offset + 40)
            exports |= _export_trie(data[export_off:export_off + export_size])
        elif cmd == LC_DYLD_EXPORTS_TRIE:
            export_off, export_size = struct.unpack_from("<II", data, offset + 8)
            exports |= _export_trie(data[export_off:export_off + export_size])
        offset += size
    return {"cpu": CPU.get(cputype, hex(cputype)), "minos": minos, "exports": exports}


def _uleb(data, i):
    value = shift = 0
    while True:
        byte = data[i]
        value |= (byte & 0x7F) << shift
        i += 1
        shift += 7
        if byte < 0x80:
            return value, i


def _export_trie(trie):
    """Symbol names (without the leading underscore) of a Mach-O export trie."""
    names, stack = set(), [(0, b"")]
    while stack:
        node, prefix = stack.pop()
        terminal, i = _uleb(trie, node)
        if terminal:
            names.add(prefix.decode()[1:] if prefix.startswith(b"_") else prefix.decode())
        i += terminal
        count, i = trie[i], i + 1
        for _ in range(count):
            end = trie.index(b"\0", i)
            edge = trie[i:end]
            child, i = _uleb(trie, end + 1)
            stack.append((child, prefix + edge))
    return names


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_macos_binaries_by_their_mach_o_headers(fmi_version):
    standard = _standard_functions(fmi_version)
    expected = {"darwin64": {"x86_64", "arm64"}, "x86_64-darwin": {"x86_64"}, "aarch64-darwin": {"arm64"}}
    for (mid, folder), data in _binaries(fmi_version).items():
        if "darwin" not in folder:
            continue
        slices = _macho_slices(data)
        assert {s["cpu"] for s in slices} == expected[folder], (mid, folder)
        for s in slices:
            assert s["minos"] is not None and s["minos"] <= (11, 0), (mid, folder, s["minos"])
            assert s["exports"] <= standard | MACHO_LINKER_SYMBOLS and f"fmi{fmi_version}DoStep" in s["exports"], \
                (mid, folder, s["exports"] - standard)


# ------------------------------------------------------------------ runs
def _scenario():
    from harness.scenario import load_scenario
    sc = load_scenario(os.path.join(REPO, "harness", "scenarios", "default.toml"))
    return dataclasses.replace(sc, stop_time=STOP_TIME)


def _compile_c_master(out, platform_name, fmi_version, extra=()):
    """benchmarks/c_master.c compiled for a platform with the native build's compiler and flags."""
    from fmus.native.build import CFLAGS, ZIG_NO_RUNTIME, compiler, fmi_header_dir
    command, is_zig = compiler(platform_name)
    libs = [] if "windows" in platform_name else ["-ldl"]
    # no compiler_rt, as the FMUs (zig builds it from source on a cold cache); the .exe links mingw-w64's runtime
    no_rt = list(ZIG_NO_RUNTIME) if is_zig and "windows" not in platform_name else []
    cmd = [*command, *CFLAGS, *no_rt, *(["-DC_MASTER_FMI3"] if fmi_version == 3 else []), *extra,
           "-I", fmi_header_dir(fmi_version), "-o", out, os.path.join(REPO, "benchmarks", "c_master.c"), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def _series(path):
    """(points, signals) array of c_master's SERIES file (IEEE bits in hex)."""
    with open(path) as fh:
        rows = [[struct.unpack("<d", struct.pack("<Q", int(x, 16)))[0] for x in line.split()] for line in fh]
    return np.array(rows)


def _run(command, plan, tmp_path, tag, env=None):
    series = str(tmp_path / f"{tag}.series")
    proc = subprocess.run([*command, plan, str(tmp_path / f"{tag}.csv"), series], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return _series(series)


def _plan(tmp_path, fmu_dir, tag, windows_paths=False):
    from native_cosim import write_c_plan
    plan = str(tmp_path / f"{tag}.plan")
    write_c_plan(_scenario(), fmu_dir, plan, windows_paths=windows_paths)
    return plan


def _x86_64_linux_run(tmp_path, fmi_version):
    exe = _compile_c_master(str(tmp_path / "c_master_linux"), "x86_64-linux", fmi_version)
    plan = _plan(tmp_path, built_native_all_platforms(fmi_version), "linux")
    return _run([exe], plan, tmp_path, "linux")


def _assert_equal_runs(a, b):
    assert a.shape == b.shape and a.shape[0] == int(round(STOP_TIME / 0.01)) + 1
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    assert np.all(np.abs(a - b).max(axis=0) <= 1e-12 * scale), np.abs(a - b).max(axis=0) / scale
    assert np.abs(a[:, 6:]).max() > 0       # the residuals moved: the faults were on


@pytest.mark.skipif(not WINE, reason=NO_WINE)
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_windows_dlls_under_wine_run_the_closed_loop_as_linux(fmi_version, tmp_path):
    linux = _x86_64_linux_run(tmp_path, fmi_version)
    exe = _compile_c_master(str(tmp_path / "c_master.exe"), "x86_64-windows", fmi_version)
    plan = _plan(tmp_path, built_native_all_platforms(fmi_version), "wine", windows_paths=True)
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(tmp_path / "wineprefix"))
    windows = _run([WINE, exe], plan, tmp_path, "wine", env=env)
    _assert_equal_runs(linux, windows)


@pytest.mark.skipif(not QEMU or not os.path.isdir(AARCH64_SYSROOT), reason=NO_QEMU)
def test_aarch64_linux_binaries_under_qemu_run_the_closed_loop_as_x86_64(tmp_path):
    linux = _x86_64_linux_run(tmp_path, 3)
    exe = _compile_c_master(str(tmp_path / "c_master_aarch64"), "aarch64-linux", 3,
                            extra=('-DC_MASTER_FOLDER="aarch64-linux"',))
    plan = _plan(tmp_path, built_native_all_platforms(3), "qemu")
    arm = _run([QEMU, "-L", AARCH64_SYSROOT, exe], plan, tmp_path, "qemu")
    _assert_equal_runs(linux, arm)


def test_the_loop_fmus_sources_link_into_one_program_and_run_the_loop_as_fmpy(tmp_path):
    """The sources of the aircraft, fault injector, controller and filter bank FMUs (each with its own copy of
    the runtime and the plant), compiled with FMI2_FUNCTION_PREFIX=<modelIdentifier>_ and linked with
    c_master.c into one executable: no symbol clash, no global symbol without its FMU's prefix, and the loop
    equals the harness's fmpy run of the same FMUs' shared libraries."""
    from fmus.native.build import CFLAGS, ZIG_NO_RUNTIME, compiler, fmi_header_dir
    from cosim import harness_run
    command, is_zig = compiler()
    objects, table = [], []
    for mid in _model_identifiers():
        src = tmp_path / mid
        with zipfile.ZipFile(os.path.join(built_native_fmus(2), mid + ".fmu")) as z:
            for name in z.namelist():
                if name.startswith("sources/"):
                    z.extract(name, src)
        c_files = sorted(n for n in os.listdir(src / "sources") if n.endswith(".c"))
        for c in c_files:
            obj = str(tmp_path / f"{mid}_{c[:-2]}.o")
            proc = subprocess.run([*command, *CFLAGS, f"-DFMI2_FUNCTION_PREFIX={mid}_", "-I", ".", "-c", "-o", obj, c],
                                  cwd=src / "sources", capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            objects.append(obj)
            if shutil.which("nm"):
                names = subprocess.run(["nm", "-g", "--defined-only", obj], capture_output=True, text=True,
                                       check=True).stdout.split()[2::3]
                assert all(n.startswith(mid + "_") for n in names), (mid, c, names)
        table += [f'    {{"{mid}", "{fn}", (void (*)(void)){mid}_{fn}}},' for fn in
                  ("fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                   "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger",
                   "fmi2SetBoolean", "fmi2GetBoolean", "fmi2DoStep")]
    declarations = []
    for line in table:
        mid, fn = line.split('"')[1], line.split('"')[3]
        declarations.append(f"extern {fn}TYPE {mid}_{fn};")
    (tmp_path / "c_master_static.h").write_text("\n".join(declarations + [
        "static const StaticSymbol STATIC_SYMBOLS[] = {", *table, "};",
        f"#define N_STATIC_SYMBOLS {len(table)}", ""]))
    exe = str(tmp_path / "loop")
    proc = subprocess.run([*command, *CFLAGS, *(ZIG_NO_RUNTIME if is_zig else ()), "-DC_MASTER_STATIC", "-I",
                           str(tmp_path), "-I", fmi_header_dir(2),
                           "-o", exe, os.path.join(REPO, "benchmarks", "c_master.c"), *objects, "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    plan = _plan(tmp_path, built_native_fmus(2), "static")
    linked = _run([exe], plan, tmp_path, "static")
    _, columns, data = harness_run(_scenario(), built_native_fmus(2))
    logged = ["V", "alpha", "q", "theta", "h", "thrust"]
    logged += [c for c in columns if c.startswith("residual.")]
    assert linked.shape[1] == len(logged)
    harness = np.column_stack([data[:, columns.index(c)] for c in logged])
    _assert_equal_runs(harness, linked)


def test_a_second_all_platform_build_is_byte_identical(tmp_path):
    """The fault injector built again for every platform (another folder, another working directory) is the
    same bytes: ELF, PE (whose time stamp is a hash of the file), universal Mach-O, the archive."""
    from fmus.build import build_fmus
    from fmus.packaging import sha256_of
    from fmu_test_support import design_artifacts
    first = os.path.join(built_native_all_platforms(2), "FaultInjectorFmu.fmu")
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        build_fmus(str(tmp_path / "again"), design_artifacts(), only=["fault_injector"], log=None,
                   backend="native", platforms="all")
    finally:
        os.chdir(cwd)
    assert sha256_of(str(tmp_path / "again" / "FaultInjectorFmu.fmu")) == sha256_of(first)
