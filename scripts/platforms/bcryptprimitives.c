/* A test fixture for Wine 8 only, never shipped: every Windows since 8 has bcryptprimitives.dll, whose
 * ProcessPrng Rust's standard library (1.78+) takes its random numbers from, and Wine 8.0 lacks it.
 * scripts/test_windows.sh builds this beside the Windows python.exe; it forwards to BCryptGenRandom. */
#include <windows.h>
#include <bcrypt.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (BCryptGenRandom(NULL, data, n, BCRYPT_USE_SYSTEM_PREFERRED_RNG) != 0) return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
