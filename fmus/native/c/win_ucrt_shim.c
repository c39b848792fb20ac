/* Build-only (not staged into an FMU's sources/): linked into the Windows DLLs of fmus/native/build.py, which
 * link against the Universal C Runtime (ucrtbase.dll) directly instead of mingw-w64's C runtime (zig would
 * build that runtime from its sources on a cold cache, about 100 s of CPU). The UCRT has no snprintf or
 * vsnprintf export (they are inline functions of its headers); these two are mingw-w64's own
 * (mingw-w64-crt/stdio/ucrt_snprintf.c, ucrt_vsnprintf.c and ucrt___local_stdio_printf_options.c, public
 * domain): C99 snprintf over the UCRT's __stdio_common_vsprintf. Hidden symbols (-fvisibility=hidden): the
 * DLL exports only the FMI functions. A normal mingw-w64 build of the sources/ folder needs none of this. */
#ifdef _WIN32
#include <stdarg.h>
#include <stdio.h>

static unsigned __int64 printf_options = _CRT_INTERNAL_PRINTF_LEGACY_WIDE_SPECIFIERS |
                                         _CRT_INTERNAL_PRINTF_STANDARD_ROUNDING;

int __cdecl vsnprintf(char *__restrict__ buffer, size_t count, const char *__restrict__ format, va_list args)
{
    return __stdio_common_vsprintf(printf_options | _CRT_INTERNAL_PRINTF_STANDARD_SNPRINTF_BEHAVIOR, buffer, count,
                                   format, NULL, args);
}

int __cdecl snprintf(char *__restrict__ buffer, size_t count, const char *__restrict__ format, ...)
{
    va_list args;
    int result;
    va_start(args, format);
    result = vsnprintf(buffer, count, format, args);
    va_end(args);
    return result;
}
#else
typedef int win_ucrt_shim_is_for_windows_only;
#endif
