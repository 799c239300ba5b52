"""The cross-built wheels, inspected from their bytes (scripts/platforms/binaries.py) wherever they were
built: nothing of macOS can run here, and a Windows module that loads under Wine could still need a DLL a
plain Windows lacks. $STOKES_PLATFORM_WHEELS names the folder (scripts/release.sh: target/platform-wheels).

What Python may give the module: the stable ABI of 3.11, read from CPython's own headers with
Py_LIMITED_API=3.11 (the preprocessor keeps exactly what the limited API declares), not from a list kept here.
"""
import os
import re
import subprocess
import sys
import sysconfig
import zipfile
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts" / "platforms"))
import binaries  # noqa: E402

WHEELS = Path(os.environ.get("STOKES_PLATFORM_WHEELS", ROOT / "target" / "platform-wheels"))
# What Blender's own requirements allow (docs/development.md, Platforms): 4.2 LTS and 5.0 need macOS 11.2.
BLENDER_MACOS = (11, 2, 0)
# DLLs every Windows 10 has: its core API sets and system libraries, msvcrt (the OS's own C runtime, not a
# redistributable), bcrypt's primitives (Windows 8+), and the stable-ABI Python DLL every CPython 3 ships.
WINDOWS_DLLS = {"kernel32.dll", "ntdll.dll", "msvcrt.dll", "bcryptprimitives.dll", "advapi32.dll", "ws2_32.dll",
                "userenv.dll", "bcrypt.dll", "user32.dll", "shell32.dll", "ole32.dll", "python3.dll"}
API_SET = re.compile(r"api-ms-win-(core|crt)-[a-z0-9-]+-l\d-\d-\d\.dll")
# Libraries under these paths are macOS's own (the dyld shared cache): nothing to install.
MACOS_SYSTEM = ("/usr/lib/", "/System/Library/")


def wheel(tag: str) -> Path:
    found = sorted(WHEELS.glob(f"stokes_cage-*-{tag}.whl"))
    if not found:
        pytest.fail(f"no {tag} wheel in {WHEELS}: scripts/release.sh builds them")
    return found[-1]


def module(tag: str, suffix: str) -> bytes:
    with zipfile.ZipFile(wheel(tag)) as z:
        names = [n for n in z.namelist() if n.startswith("stokes_cage/_native") and n.endswith(suffix)]
        assert len(names) == 1, f"{wheel(tag).name}: native modules {names}"
        assert not any(n.endswith((".dll", ".dylib")) for n in z.namelist()), "a library bundled beside the module"
        return z.read(names[0])


@lru_cache(maxsize=None)
def limited_api() -> frozenset:
    include = sysconfig.get_paths()["include"]
    text = subprocess.run(["gcc", "-E", "-P", "-DPy_LIMITED_API=0x030B0000", f"-I{include}", "-"],
                          input="#include <Python.h>\n", capture_output=True, text=True, check=True).stdout
    return frozenset(re.findall(r"\b_{0,2}Py\w*", text))


def test_the_limited_api_reader_tells_stable_from_internal():
    # In 3.11's stable ABI: functions, data and the underscored few it keeps (_Py_Dealloc, _PyObject_GC_New).
    # Not in it: PyUnicode_AsUTF8 (limited only from 3.13) and CPython's internals.
    names = limited_api()
    assert {"PyModule_Create2", "PyExc_TypeError", "Py_IncRef", "_Py_NoneStruct", "_Py_Dealloc", "_PyObject_GC_New",
            "PyType_FromSpec", "PyUnicode_AsUTF8AndSize"} <= names
    assert not {"PyUnicode_AsUTF8", "_PyUnicode_Ready", "_PyLong_AsInt", "_PyObject_GetMethod"} & names


# -- Windows -------------------------------------------------------------------------------------------

WINDOWS = [("win_amd64", binaries.PE_AMD64), ("win_arm64", binaries.PE_ARM64)]


@pytest.mark.parametrize("tag,machine", WINDOWS)
def test_windows_module_is_a_dll_of_its_cpu_that_exports_only_its_entry_point(tag, machine):
    m = binaries.pe(module(tag, ".pyd"))
    assert m.machine == machine
    assert m.exports == ["PyInit__native"]


@pytest.mark.parametrize("tag,machine", WINDOWS)
def test_windows_module_needs_only_what_windows_10_ships(tag, machine):
    # The ARM64 build takes the C runtime from the Universal CRT's API sets (api-ms-win-crt-*), part of
    # Windows itself since 10, where Windows on ARM starts; the x64 one from msvcrt.dll.
    m = binaries.pe(module(tag, ".pyd"))
    dlls = {d.lower() for d in m.imports}
    extra = {d for d in dlls if d not in WINDOWS_DLLS and not API_SET.fullmatch(d)}
    assert not extra, f"DLLs a plain Windows 10 does not have: {sorted(extra)}"
    assert "python311.dll" not in dlls and "python3.dll" in dlls, "abi3 links python3.dll, not a version's DLL"
    python = {n for d, names in m.imports.items() if d.lower() == "python3.dll" for n in names}
    outside = python - limited_api()
    assert not outside, f"Python names outside 3.11's stable ABI: {sorted(outside)}"
    assert len(python) > 50


def test_windows_module_imports_only_what_python3_dll_exports():
    """Against the real python3.dll of the Windows CPython the Wine tests use, where it is set up."""
    dll = ROOT / "target" / "wine" / "python" / "python3.dll"
    if not dll.exists():
        pytest.skip(f"{dll} not set up: scripts/test_windows.sh sets it up")
    exported = set(binaries.pe(dll.read_bytes()).exports)
    m = binaries.pe(module("win_amd64", ".pyd"))
    wanted = {n for d, names in m.imports.items() if d.lower() == "python3.dll" for n in names}
    assert wanted <= exported, sorted(wanted - exported)


# -- macOS ---------------------------------------------------------------------------------------------

MACOS = [("arm64", binaries.CPU_ARM64), ("x86_64", binaries.CPU_X86_64)]


@pytest.mark.parametrize("arch,cpu", MACOS)
def test_macos_module_is_a_mach_o_blender_can_load(arch, cpu):
    m = binaries.macho(module(f"macosx_*_{arch}", ".so"))
    assert m.cpu == cpu and m.filetype in (binaries.MH_BUNDLE, binaries.MH_DYLIB)
    assert m.minos is not None and m.minos <= BLENDER_MACOS, f"needs macOS {m.minos}; Blender runs on {BLENDER_MACOS}"
    tag = re.search(r"macosx_(\d+)_(\d+)", wheel(f"macosx_*_{arch}").name)
    assert (int(tag[1]), int(tag[2])) >= m.minos[:2], "the wheel's tag promises less than the module needs"
    assert "_PyInit__native" in m.exported


@pytest.mark.parametrize("arch,cpu", MACOS)
def test_macos_module_needs_only_macos_and_the_stable_abi(arch, cpu):
    m = binaries.macho(module(f"macosx_*_{arch}", ".so"))
    assert m.dylibs and all(d.startswith(MACOS_SYSTEM) for d in m.dylibs), m.dylibs
    assert "/usr/lib/libSystem.B.dylib" in m.dylibs
    python = {s[1:] for s in m.undefined if s.startswith(("_Py", "__Py"))}
    assert len(python) > 50
    outside = python - limited_api()
    assert not outside, f"Python names outside 3.11's stable ABI: {sorted(outside)}"
    others = {s for s in m.undefined if not s.startswith(("_Py", "__Py"))}
    # What is left is the C library's and the system's, which libSystem re-exports: no libpython name.
    assert not {s for s in others if "python" in s.lower()}


@pytest.mark.parametrize("arch", ["arm64", "x86_64"])
def test_macos_module_exports_little_beyond_its_entry_point(arch):
    m = binaries.macho(module(f"macosx_*_{arch}", ".so"))
    # Hidden by default (scripts/platforms/wheel.sh): no Rust symbol is exported. What stays is C-level and
    # out of the flag's reach: the C++ runtime's operator new and delete and the image header (zig's), and
    # on x64 the gemm crate's assembly microkernels (gemm_v0_*, labels in global asm). Zig's linker takes no
    # list of exports that would drop them.
    rest = {s for s in m.exported if s != "_PyInit__native" and not s.startswith("gemm_v0_")}
    rust = {s for s in rest if s.startswith(("__ZN", "__R")) and not s.startswith(("__Znw", "__Zna", "__Zdl", "__Zda"))}
    assert not rust, f"{len(rust)} Rust symbols exported, e.g. {sorted(rust)[:5]}"
    assert len(rest) <= 20, sorted(rest)


def test_macos_arm64_module_carries_a_valid_signature():
    data = module("macosx_*_arm64", ".so")
    m = binaries.macho(data)
    pages, page = binaries.verify_code_signature(data, m)
    assert pages * page >= m.signature[0] - page, "the signature covers the code up to itself"
    # The reader does see a change: one flipped byte in the code breaks its page's hash.
    spoilt = bytearray(data)
    spoilt[0x4000] ^= 0xFF
    with pytest.raises(ValueError, match="does not match its signed hash"):
        binaries.verify_code_signature(bytes(spoilt), m)
