"""What the core reads of the system's memory (native/src/memory/system.rs) against the same facts read
independently from Python: os.sysconf and resource on Linux, kernel32 and psapi through ctypes on Windows
(scripts/test_windows.sh runs this file there), sysctl on macOS. The budget a bind gets without
memory_budget is half the physical memory."""
import ctypes
import os
import subprocess
import sys

import stokes_cage as sc


def physical_and_peak():
    """(physical bytes, this process's peak resident bytes), read by Python itself."""
    if sys.platform == "win32":
        from ctypes import wintypes

        class MemoryStatusEx(ctypes.Structure):
            _fields_ = [("dwLength", wintypes.DWORD), ("dwMemoryLoad", wintypes.DWORD)] + [
                (n, ctypes.c_ulonglong) for n in ("total_phys", "avail_phys", "total_page", "avail_page",
                                                  "total_virtual", "avail_virtual", "avail_extended_virtual")]

        class Counters(ctypes.Structure):
            _fields_ = [("cb", wintypes.DWORD), ("PageFaultCount", wintypes.DWORD)] + [
                (n, ctypes.c_size_t) for n in ("PeakWorkingSetSize", "WorkingSetSize", "QuotaPeakPagedPoolUsage",
                                               "QuotaPagedPoolUsage", "QuotaPeakNonPagedPoolUsage",
                                               "QuotaNonPagedPoolUsage", "PagefileUsage", "PeakPagefileUsage")]

        m = MemoryStatusEx(dwLength=ctypes.sizeof(MemoryStatusEx))
        assert ctypes.windll.kernel32.GlobalMemoryStatusEx(ctypes.byref(m))
        c = Counters(cb=ctypes.sizeof(Counters))
        psapi = ctypes.WinDLL("psapi")
        psapi.GetProcessMemoryInfo.argtypes = [wintypes.HANDLE, ctypes.POINTER(Counters), wintypes.DWORD]
        kernel32 = ctypes.windll.kernel32
        kernel32.GetCurrentProcess.restype = wintypes.HANDLE
        assert psapi.GetProcessMemoryInfo(kernel32.GetCurrentProcess(), ctypes.byref(c), c.cb)
        return m.total_phys, c.PeakWorkingSetSize
    if sys.platform == "darwin":
        import resource
        physical = int(subprocess.run(["sysctl", "-n", "hw.memsize"], capture_output=True, text=True).stdout)
        return physical, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss     # macOS: bytes
    # Linux: this image's high-water mark (ru_maxrss would carry the pre-exec image's over).
    with open("/proc/self/status") as f:
        peak = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), peak


def test_physical_memory_and_the_default_budget_match_the_systems_own_reading():
    m = sc.system_memory()
    physical, _ = physical_and_peak()
    assert m["physical"] == physical
    assert 0 < m["available"] <= m["physical"]
    assert m["default_budget"] == m["physical"] // 2
    expected = {"linux": "linux:", "win32": "windows:", "darwin": "macos:"}[sys.platform]
    assert m["source"].startswith(expected), m["source"]


def test_the_peak_is_the_processes_high_water_mark():
    _, before = physical_and_peak()
    block = bytearray(64 << 20)                  # touched: 64 MiB more resident, so the peak cannot go down
    block[::4096] = b"\1" * len(block[::4096])
    ours = sc.system_memory()["peak_resident"]
    _, after = physical_and_peak()
    assert before <= ours <= after
    assert ours >= 64 << 20
    del block

