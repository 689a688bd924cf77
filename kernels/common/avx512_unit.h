#pragma once
// Included first by every *_avx512.cpp translation unit. GCC 12 reports a false
// "may be used uninitialized" inside its own _mm512_undefined_ps() (GCC bug 105593)
// wherever the AVX-512 reductions are inlined; the diagnostic is silenced for the rest
// of such a unit only (this header is never included elsewhere).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
