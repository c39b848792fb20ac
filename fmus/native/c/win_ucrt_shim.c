/* Build-only (not staged into an FMU's sources/): linked into the Windows DLLs of fmus/native/build.py.
 *
 * Those DLLs link against the Universal C Runtime (ucrtbase.dll) alone, without mingw-w64's C runtime, which
 * zig would otherwise build from its sources on a cold cache (about 100 s of CPU). The UCRT exports no
 * snprintf or vsnprintf: in its headers they are inline functions over one exported formatting core,
 * __stdio_common_vsprintf(options, buffer, count, format, locale, args). The two functions below are that
 * call, written here: C99 behaviour (the return value is the length the whole output would have, the buffer
 * is always terminated), the standard rounding of floating-point conversions, and %s/%c meaning narrow
 * strings as in C. Hidden (-fvisibility=hidden): the DLL still exports only the FMI functions. A normal
 * mingw-w64 or MSVC build of the sources/ folder needs none of this. */
#ifdef _WIN32
#include <stdarg.h>
#include <stdio.h>

/* The behaviour flags of the UCRT's formatting core that give C99 snprintf. */
#define SHIM_C99_SNPRINTF_OPTIONS (_CRT_INTERNAL_PRINTF_STANDARD_SNPRINTF_BEHAVIOR | \
                                   _CRT_INTERNAL_PRINTF_STANDARD_ROUNDING | \
                                   _CRT_INTERNAL_PRINTF_LEGACY_WIDE_SPECIFIERS)

int __cdecl vsnprintf(char *out, size_t size, const char *format, va_list args)
{
    return __stdio_common_vsprintf(SHIM_C99_SNPRINTF_OPTIONS, out, size, format, NULL, args);
}

int __cdecl snprintf(char *out, size_t size, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    const int length = vsnprintf(out, size, format, args);
    va_end(args);
    return length;
}
#else
typedef int win_ucrt_shim_is_for_windows_only;
#endif
