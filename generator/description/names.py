"""Which names may become C identifiers: the rule for a model's prefix (by default the system's
name), checked up front so that a bad name is a one-line error, never C that does not compile.

A prefix is emitted as ``<prefix>_`` before every symbol and file name, and upper-cased as
``<PREFIX>_`` before every macro (``<PREFIX>_N``, ``<PREFIX>_H`` the include guard, ...), next
to the C library's, POSIX's and the runtime's own macros. So a prefix is:

* lower case ASCII: a letter, then letters, digits or underscores (``[a-z][a-z0-9_]*``): a
  leading underscore is reserved to the implementation, and an upper-case letter could make
  ``<prefix>.h`` or a symbol collide with a macro;
* at most ``PREFIX_MAX_LENGTH`` characters (every file name and symbol stays far below the
  255-byte file-name limit and 63 significant characters);
* not a C keyword, not the name of a standard header (``math`` would shadow ``<math.h>``);
* not one whose upper-case form starts a family of standard or runtime macros when followed
  by ``_`` (``flt`` → ``FLT_MAX``, ``m`` → ``M_PI``, ``ma`` → the runtime's ``MA_N``);
* not one that makes a generated macro (``<PREFIX>_<suffix>`` for every ``MACRO_SUFFIXES``) or
  identifier a name the C library defines (``reserved_clash``): ``int8`` … ``uint64`` would
  emit ``INT8_C`` … ``UINT64_C``, which ``<stdint.h>`` defines.

``reserved_clash`` is also the last check of ``multiarm generate`` over every macro and
identifier the emitted C defines (``codegen.emit``), so a clash the suffix list misses is still
refused before anything is written.
"""

from __future__ import annotations

import re

PREFIX_MAX_LENGTH = 40

_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")

C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic "
    "_Imaginary _Noreturn _Static_assert _Thread_local bool true false alignas alignof "
    "static_assert thread_local nullptr typeof constexpr".split()
)

STANDARD_HEADERS = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal "
    "stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath "
    "threads time uchar wchar wctype unistd pthread multiarm_runtime".split()
)

MACRO_FAMILIES = frozenset(
    # C library: <float.h>, <limits.h>, <stdint.h>, <math.h>, <fenv.h>, <locale.h>,
    # <signal.h>, <stdio.h>, <stdlib.h>, <time.h>, <stdatomic.h>, <threads.h>, <inttypes.h>
    "flt dbl ldbl decimal char schar uchar shrt ushrt int uint long ulong llong ullong intmax "
    "uintmax intptr uintptr ptrdiff size sig wchar wint mb math fp fe lc exit rand seek tmp "
    "fopen filename l bufsiz eof clocks time atomic once tss thrd mtx cnd pri scn "
    # POSIX and common system headers
    "m o s f r w x map prot clock stdin stdout stderr pthread posix sa sem sched af pf so ip "
    "ipproto "
    # this project: the runtime's MA_ and MULTIARM_ macros, CasADi's casadi_ names
    "ma multiarm casadi".split()
)


STANDARD_MACROS = frozenset(
    # <assert.h> <errno.h> <float.h> <limits.h> <locale.h> <math.h> <setjmp.h> <signal.h>
    # <stdarg.h> <stdbool.h> <stddef.h> <stdint.h> <stdio.h> <stdlib.h> <string.h> <time.h>
    # <fenv.h> <inttypes.h> <wchar.h> <complex.h> <iso646.h> (C99 and C11), names without the
    # families of ``MACRO_FAMILIES`` or the patterns below.
    "NDEBUG EDOM EILSEQ ERANGE CHAR_BIT MB_LEN_MAX HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN "
    "SIGABRT SIGFPE SIGILL SIGINT SIGSEGV SIGTERM SIG_DFL SIG_ERR SIG_IGN NULL BUFSIZ EOF "
    "FILENAME_MAX FOPEN_MAX L_tmpnam SEEK_CUR SEEK_END SEEK_SET TMP_MAX EXIT_FAILURE "
    "EXIT_SUCCESS RAND_MAX MB_CUR_MAX CLOCKS_PER_SEC TIME_UTC WEOF WCHAR_MIN WCHAR_MAX "
    "WINT_MIN WINT_MAX SIZE_MAX PTRDIFF_MIN PTRDIFF_MAX SIG_ATOMIC_MIN SIG_ATOMIC_MAX "
    "INTMAX_C UINTMAX_C INTMAX_MIN INTMAX_MAX UINTMAX_MAX INTPTR_MIN INTPTR_MAX UINTPTR_MAX "
    "FE_ALL_EXCEPT FE_DFL_ENV FE_DIVBYZERO FE_INEXACT FE_INVALID FE_OVERFLOW FE_UNDERFLOW "
    "FE_DOWNWARD FE_TONEAREST FE_TOWARDZERO FE_UPWARD FP_FAST_FMA FP_FAST_FMAF FP_FAST_FMAL "
    "FP_ILOGB0 FP_ILOGBNAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO MATH_ERRNO "
    "MATH_ERREXCEPT MATH_ERRHANDLING LC_ALL LC_COLLATE LC_CTYPE LC_MONETARY LC_NUMERIC LC_TIME "
    "I complex imaginary _Complex_I _Imaginary_I bool true false __bool_true_false_are_defined "
    "offsetof va_arg va_copy va_end va_start assert errno setjmp and and_eq bitand bitor "
    "compl not not_eq or or_eq xor xor_eq static_assert alignas alignof noreturn".split()
)

_STANDARD_MACRO_PATTERNS = (
    # [U]INTn_MIN/_MAX/_C and [U]INT_LEASTn_ / [U]INT_FASTn_ MIN/MAX (n = 8, 16, 32, 64)
    ("<stdint.h>", re.compile(r"U?INT(8|16|32|64)_(MIN|MAX|C)\Z")),
    ("<stdint.h>", re.compile(r"U?INT_(LEAST|FAST)(8|16|32|64)_(MIN|MAX)\Z")),
    # the PRI and SCN conversion macros
    (
        "<inttypes.h>",
        re.compile(r"(PRI|SCN)[diouxX](8|16|32|64|LEAST(8|16|32|64)|FAST(8|16|32|64)|MAX|PTR)\Z"),
    ),
    ("<float.h>", re.compile(r"(FLT|DBL|LDBL)_[A-Z_]+\Z|DECIMAL_DIG\Z")),
    ("<limits.h>", re.compile(r"(S|U)?CHAR_(MIN|MAX)\Z|U?(SHRT|INT|LONG|LLONG)_(MIN|MAX)\Z")),
    ("<math.h> (POSIX)", re.compile(r"M_[A-Z0-9_]+\Z")),
)

STANDARD_IDENTIFIERS = frozenset(
    # Lower-case names with an underscore that the C library or its types define (an emitted
    # identifier is always <prefix>_<name>): typedefs, macros, functions.
    "int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t int_least8_t "
    "int_least16_t int_least32_t int_least64_t uint_least8_t uint_least16_t uint_least32_t "
    "uint_least64_t int_fast8_t int_fast16_t int_fast32_t int_fast64_t uint_fast8_t "
    "uint_fast16_t uint_fast32_t uint_fast64_t intmax_t uintmax_t intptr_t uintptr_t size_t "
    "ptrdiff_t wchar_t wint_t max_align_t fpos_t fenv_t fexcept_t float_t double_t clock_t "
    "time_t sig_atomic_t mbstate_t wctype_t wctrans_t div_t ldiv_t lldiv_t imaxdiv_t jmp_buf "
    "va_list va_arg va_copy va_end va_start quick_exit at_quick_exit aligned_alloc call_once "
    "kill_dependency static_assert memory_order".split()
)

MACRO_SUFFIXES = (
    "API_VERSION ARM_JOINTS ARM_MEASURES ARM_NTERMS ARM_OFFSETS ARM_RNEAS ARM_TORQUES "
    "ARM_TORQUES_DLS BASE_POSES BUILD_EXAMPLE C C2 DESCRIPTION_SHA256 GENERATOR_VERSION GRAVITY H "
    "HOME JJT_NORM_MAX JOINT_LOWER JOINT_UPPER MATH MSG_F_B MSG_NREAL MSG_P_B MSG_R_B MSG_S_B "
    "MSG_UP_SIZE MSG_W N NOBJECT NPAYLOAD NTERMS NTERMS_ARM_MAX NU N_ARM_MAX PAYLOAD_DEFAULT "
    "QD_MAX R SINGLE_PRECISION SZ_ARG SZ_ARG_STEP SZ_IW SZ_IW_STEP SZ_RES SZ_RES_STEP SZ_W "
    "SZ_W_STEP TAU_MAX"
).split()
"""The macros a generated folder defines, as ``<PREFIX>_<suffix>`` (and ``<PREFIX>_N_ARM<i>``,
``_OFFSET_ARM<i>``, ``_NTERMS_ARM<i>`` per arm); ``tests/test_codegen.py`` holds it equal to
what the header emits."""


def reserved_clash(name: str) -> str | None:
    """Which C library header defines the macro or identifier ``name`` too, or None."""
    if name in STANDARD_MACROS or name in STANDARD_IDENTIFIERS:
        return "the C standard library"
    for header, pattern in _STANDARD_MACRO_PATTERNS:
        if pattern.match(name):
            return header
    return None


def prefix_problem(name: str) -> str | None:
    """Why ``name`` cannot be a model prefix, or None when it can (the rule above)."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if not _PATTERN.match(name):
        return (
            "must be a lower-case C identifier: a letter a-z, then a-z, 0-9 or _ "
            "(it prefixes every C symbol and, upper-cased, every macro)"
        )
    if len(name) > PREFIX_MAX_LENGTH:
        return f"is {len(name)} characters long; at most {PREFIX_MAX_LENGTH}"
    if name in C_KEYWORDS:
        return "is a C keyword"
    if name in STANDARD_HEADERS:
        return f"would shadow the standard header <{name}.h>"
    if name in MACRO_FAMILIES:
        return (
            f"upper-cased it starts standard or runtime macros ({name.upper()}_...), "
            "which the generated macros would collide with"
        )
    upper = name.upper()
    for suffix in MACRO_SUFFIXES:
        where = reserved_clash(f"{upper}_{suffix}")
        if where:
            return f"would emit the macro {upper}_{suffix}, which {where} defines"
    return None
