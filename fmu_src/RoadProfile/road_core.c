/*
 * road_core.c - road profile generation and evaluation, pure C99.
 *
 * Follows docs/road-algorithm.md, the one description of the algorithm; the Python
 * package roadgen implements the same, operation for operation, and
 * tests/test_road_core_c.py checks that both agree to 1e-12 m. Section numbers below
 * refer to that file.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L /* open, fstat, fcntl, fdopen: a table file is a regular file */
#endif
#include "road_core.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#if !defined(_WIN32)
#include <fcntl.h>
#include <unistd.h>
#endif

#define TWO_PI 6.283185307179586
#define PHI0 0.15915494309189535
#define ISO_N0 0.1
#define GOLDEN UINT64_C(0x9E3779B97F4A7C15)
#define STREAM_LEFT 1u
#define STREAM_RIGHT 2u
#define STREAM_COMMON 3u
#define STREAM_REALIZATION 4u
#define LINE_MAX_CHARS 4096

/* ---- errors and memory ------------------------------------------------------------ */

static int fail(char *err, size_t errlen, int code, const char *fmt, ...)
{
    if (err != NULL && errlen > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, errlen, fmt, ap);
        va_end(ap);
    }
    return code;
}

typedef struct Mem {
    road_alloc_fn alloc;
    road_free_fn release;
} Mem;

static Mem mem_of(road_alloc_fn alloc, road_free_fn release)
{
    Mem m;
    m.alloc = alloc != NULL ? alloc : calloc;
    m.release = release != NULL ? release : free;
    return m;
}

static double *alloc_doubles(Mem m, size_t n)
{
    return n == 0 ? NULL : (double *)m.alloc(n, sizeof(double));
}

/* ---- random numbers (section 3) ---------------------------------------------------- */

static uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static uint64_t stream_key(uint64_t seed, uint64_t stream)
{
    return mix64(mix64(seed) + stream * GOLDEN);
}

static double key_uniform(uint64_t key, uint64_t index)
{
    uint64_t r = mix64(key + (index + 1u) * GOLDEN);
    return ((double)(r >> 11) + 0.5) * (1.0 / 9007199254740992.0); /* 2^-53 */
}

static double key_normal(uint64_t key, uint64_t index)
{
    double u1 = key_uniform(key, 2u * index);
    double u2 = key_uniform(key, 2u * index + 1u);
    return sqrt(-2.0 * log(u1)) * cos(TWO_PI * u2);
}

uint64_t road_rng_u64(uint64_t seed, uint64_t stream, uint64_t index)
{
    return mix64(stream_key(seed, stream) + (index + 1u) * GOLDEN);
}

int64_t road_realization_seed(int64_t seed, int r)
{
    if (r <= 0) return seed;
    /* the top 32 bits as a signed 32-bit integer, so an FMU's Integer seed can name it */
    return (int64_t)(int32_t)(uint32_t)(road_rng_u64((uint64_t)seed, STREAM_REALIZATION,
                                                     (uint64_t)(r - 1)) >> 32);
}

double road_rng_uniform(uint64_t seed, uint64_t stream, uint64_t index)
{
    return key_uniform(stream_key(seed, stream), index);
}

double road_rng_normal(uint64_t seed, uint64_t stream, uint64_t index)
{
    return key_normal(stream_key(seed, stream), index);
}

/* ---- presets (section 2) ----------------------------------------------------------- */

typedef struct Preset {
    const char *name;
    double g_ref; /* PSD value at n_ref, m^3/cycle */
    double n_ref; /* cycle/m */
} Preset;

static const Preset PRESETS[] = {
    {"very_good", 5e-6, PHI0}, {"good", 20e-6, PHI0},
    {"average", 80e-6, PHI0},  {"poor", 256e-6, PHI0},
    {"A", 16e-6, ISO_N0},      {"B", 64e-6, ISO_N0},
    {"C", 256e-6, ISO_N0},     {"D", 1024e-6, ISO_N0},
    {"E", 4096e-6, ISO_N0},    {"F", 16384e-6, ISO_N0},
    {"G", 65536e-6, ISO_N0},   {"H", 262144e-6, ISO_N0},
};
#define N_PRESETS (sizeof PRESETS / sizeof PRESETS[0])

int road_preset_roughness(const char *preset, double waviness, double *roughness)
{
    size_t i;
    if (preset == NULL || roughness == NULL) return ROAD_EPARAM;
    for (i = 0; i < N_PRESETS; ++i) {
        if (strcmp(preset, PRESETS[i].name) == 0) {
            *roughness = PRESETS[i].g_ref * pow(PRESETS[i].n_ref / PHI0, waviness);
            return ROAD_OK;
        }
    }
    return ROAD_EPARAM;
}

/* ---- generation (sections 4-7) ----------------------------------------------------- */

/* ---- the inverse DFT of the harmonic method (section 5), O(m log m) --------------------- */

/* In-place radix-2 FFT of n (a power of 2) complex values, X_j = sum_k x_k e^(-2 pi i jk/n),
 * with the twiddle factors e^(-2 pi i k/n), k < n/2, given (cos, sin) in wc, ws. */
static void fft_pow2(double *re, double *im, size_t n, const double *wc, const double *ws)
{
    size_t i, j, len, k;
    for (i = 1, j = 0; i < n; ++i) {
        size_t bit = n >> 1;
        for (; j & bit; bit >>= 1) j ^= bit;
        j ^= bit;
        if (i < j) {
            double t = re[i]; re[i] = re[j]; re[j] = t;
            t = im[i]; im[i] = im[j]; im[j] = t;
        }
    }
    for (len = 2; len <= n; len <<= 1) {
        size_t half = len >> 1, stride = n / len;
        for (i = 0; i < n; i += len) {
            for (k = 0; k < half; ++k) {
                double c = wc[k * stride], sn = -ws[k * stride];
                double *ar = re + i + k, *ai = im + i + k, *br = ar + half, *bi = ai + half;
                double tr = *br * c - *bi * sn, ti = *br * sn + *bi * c;
                *br = *ar - tr;
                *bi = *ai - ti;
                *ar += tr;
                *ai += ti;
            }
        }
    }
}

/* z_i = Re sum_{k<m} (cr_k + i ci_k) e^(2 pi i k i/m) for i < m, any m, by Bluestein's
 * identity k i = (k^2 + i^2 - (i - k)^2) / 2: a convolution with the chirp
 * e^(-i pi j^2/m), done with three FFTs of a power of 2 L >= 2m - 1. The chirp's angle is
 * reduced exactly (j^2 mod 2m, in integers) before the cosine. */
static int inverse_dft_real(const double *cr, const double *ci, size_t m, double *z, Mem mem)
{
    size_t L = 1, j;
    double *buf, *ar, *ai, *br, *bi, *wc, *ws, *chc, *chs;
    while (L < 2 * m - 1) L <<= 1;
    buf = alloc_doubles(mem, 5 * L + 2 * m);
    if (buf == NULL) return ROAD_ENOMEM;
    ar = buf; ai = ar + L; br = ai + L; bi = br + L; wc = bi + L; ws = wc + L / 2;
    chc = ws + L / 2; chs = chc + m;
    for (j = 0; j < L / 2; ++j) {
        wc[j] = cos(TWO_PI * (double)j / (double)L);
        ws[j] = sin(TWO_PI * (double)j / (double)L);
    }
    for (j = 0; j < m; ++j) { /* e^(i pi j^2 / m) */
        uint64_t q = ((uint64_t)j * (uint64_t)j) % (2 * (uint64_t)m);
        double ang = (TWO_PI / 2.0) * (double)q / (double)m;
        chc[j] = cos(ang);
        chs[j] = sin(ang);
    }
    for (j = 0; j < L; ++j) ar[j] = ai[j] = br[j] = bi[j] = 0.0;
    for (j = 0; j < m; ++j) {
        ar[j] = cr[j] * chc[j] - ci[j] * chs[j];
        ai[j] = cr[j] * chs[j] + ci[j] * chc[j];
        br[j] = chc[j];
        bi[j] = -chs[j];
        if (j > 0) {
            br[L - j] = chc[j];
            bi[L - j] = -chs[j];
        }
    }
    fft_pow2(ar, ai, L, wc, ws);
    fft_pow2(br, bi, L, wc, ws);
    for (j = 0; j < L; ++j) { /* product, conjugated: the inverse FFT as a forward one */
        double pr = ar[j] * br[j] - ai[j] * bi[j], pi = ar[j] * bi[j] + ai[j] * br[j];
        ar[j] = pr;
        ai[j] = -pi;
    }
    fft_pow2(ar, ai, L, wc, ws);
    for (j = 0; j < m; ++j) { /* y_j = conj(ar_j) / L; z_j = Re(e^(i pi j^2/m) y_j) */
        double yr = ar[j] / (double)L, yi = -ai[j] / (double)L;
        z[j] = chc[j] * yr - chs[j] * yi;
    }
    mem.release(buf);
    return ROAD_OK;
}

/* One stream's random-phase harmonic superposition into z[0..m-1]: the inverse DFT of the
 * components a_k e^(i theta_k), k = 1..K. */
static int harmonic_part(double a_coef, double w, uint64_t seed, uint64_t stream,
                         size_t m, double dx, double *z, Mem mem)
{
    uint64_t key = stream_key(seed, stream);
    size_t k_max = (m - 1) / 2, k;
    double dn = 1.0 / ((double)m * dx);
    double *c = alloc_doubles(mem, 2 * m);
    int rc;
    if (c == NULL) return ROAD_ENOMEM;
    for (k = 0; k < 2 * m; ++k) c[k] = 0.0;
    for (k = 1; k <= k_max; ++k) {
        double kd = (double)k;
        double lr = log((kd + 0.5) / (kd - 0.5));
        double s = (1.0 - w) * lr;
        double g = (w == 1.0) ? 1.0 : expm1(s) / s;
        double cell = a_coef * pow(PHI0, w) * pow((kd - 0.5) * dn, 1.0 - w) * lr * g;
        double amp = sqrt(2.0 * cell);
        double theta = TWO_PI * key_uniform(key, (uint64_t)k);
        c[k] = amp * cos(theta);
        c[m + k] = amp * sin(theta);
    }
    rc = inverse_dft_real(c, c + m, m, z, mem);
    mem.release(c);
    return rc;
}

/* One stream through the first-order recursive filter (w = 2). */
static void filter_part(double a_coef, uint64_t seed, uint64_t stream, size_t m, double dx,
                        double *z)
{
    uint64_t key = stream_key(seed, stream);
    double a = exp(-(TWO_PI * ROAD_FILTER_CORNER) * dx);
    double sigma = sqrt(a_coef * PHI0 * PHI0 * (TWO_PI / 4.0) / ROAD_FILTER_CORNER);
    double b = sigma * sqrt(1.0 - a * a);
    size_t i;
    z[0] = sigma * key_normal(key, 0);
    for (i = 1; i < m; ++i) z[i] = a * z[i - 1] + b * key_normal(key, (uint64_t)i);
}

static int make_part(int harmonic, double a_coef, double w, uint64_t seed, uint64_t stream,
                     size_t m, double dx, double *z, Mem mem)
{
    if (harmonic) return harmonic_part(a_coef, w, seed, stream, m, dx, z, mem);
    filter_part(a_coef, seed, stream, m, dx, z);
    return ROAD_OK;
}

/* Both tracks with the coherence mixing of section 7. */
static int psd_tracks(int harmonic, double a_coef, double w, uint64_t seed, double coh,
                      size_t m, double dx, double *left, double *right, Mem mem)
{
    double *common, c, wc, wo;
    size_t i;
    int rc;
    if (coh == 0.0) {
        rc = make_part(harmonic, a_coef, w, seed, STREAM_LEFT, m, dx, left, mem);
        return rc != ROAD_OK ? rc : make_part(harmonic, a_coef, w, seed, STREAM_RIGHT, m, dx, right, mem);
    }
    if (coh == 1.0) {
        rc = make_part(harmonic, a_coef, w, seed, STREAM_COMMON, m, dx, left, mem);
        for (i = 0; i < m; ++i) right[i] = left[i];
        return rc;
    }
    common = alloc_doubles(mem, m);
    if (common == NULL) return ROAD_ENOMEM;
    c = sqrt(coh);
    wc = sqrt(c);
    wo = sqrt(1.0 - c);
    if ((rc = make_part(harmonic, a_coef, w, seed, STREAM_COMMON, m, dx, common, mem)) == ROAD_OK &&
        (rc = make_part(harmonic, a_coef, w, seed, STREAM_LEFT, m, dx, left, mem)) == ROAD_OK &&
        (rc = make_part(harmonic, a_coef, w, seed, STREAM_RIGHT, m, dx, right, mem)) == ROAD_OK) {
        for (i = 0; i < m; ++i) {
            left[i] = wc * common[i] + wo * left[i];
            right[i] = wc * common[i] + wo * right[i];
        }
    }
    mem.release(common);
    return rc;
}

/* ---- road_build --------------------------------------------------------------------- */

static int is_given(const char *s) { return s != NULL && s[0] != '\0'; }

static const char *shown(const char *s) { return s != NULL ? s : "(null)"; }

/* Allocate x, z[0], z[1] of n samples in one block. */
static int alloc_samples(RoadProfile *out, size_t n, Mem mem, char *err, size_t errlen)
{
    double *block = alloc_doubles(mem, 3 * n);
    if (block == NULL)
        return fail(err, errlen, ROAD_ENOMEM, "out of memory for %lu samples",
                    (unsigned long)n);
    out->n = n;
    out->x = block;
    out->z[0] = block + n;
    out->z[1] = block + 2 * n;
    return ROAD_OK;
}

/* ROAD_OK if v is finite (and > 0 if `positive`), else an error naming the parameter. */
static int check_real(const char *name, double v, int positive, char *err, size_t errlen)
{
    if (isfinite(v) && (!positive || v > 0.0)) return ROAD_OK;
    return fail(err, errlen, ROAD_EPARAM, "%s must be finite%s, got %g", name,
                positive ? " and > 0" : "", v);
}

static int build_bump(const RoadParams *p, RoadProfile *out, char *err, size_t errlen)
{
    int rc;
    if ((rc = check_real("bump_height", p->bump_height, 0, err, errlen)) != ROAD_OK ||
        (rc = check_real("bump_length", p->bump_length, 1, err, errlen)) != ROAD_OK ||
        (rc = check_real("bump_position", p->bump_position, 0, err, errlen)) != ROAD_OK)
        return rc;
    out->kind = ROAD_STEP_BUMP;
    out->bump_height = p->bump_height;
    out->bump_start = p->bump_position;
    out->bump_end = p->bump_position + p->bump_length;
    return ROAD_OK;
}

static int build_table(const RoadParams *p, RoadProfile *out, Mem mem, char *err,
                       size_t errlen)
{
    size_t i, n = p->table_n;
    int rc;
    if (p->table_x == NULL || p->table_z_left == NULL || p->table_z_right == NULL)
        return fail(err, errlen, ROAD_EPARAM, "table: x, zLeft and zRight arrays required");
    if (n < 2)
        return fail(err, errlen, ROAD_EPARAM, "table: need at least 2 rows, got %lu",
                    (unsigned long)n);
    if (n > ROAD_MAX_SAMPLES)
        return fail(err, errlen, ROAD_EPARAM, "table: more than %lu rows",
                    (unsigned long)ROAD_MAX_SAMPLES);
    for (i = 0; i < n; ++i) {
        if (!isfinite(p->table_x[i]) || !isfinite(p->table_z_left[i]) ||
            !isfinite(p->table_z_right[i]))
            return fail(err, errlen, ROAD_EPARAM, "table: non-finite value at row %lu",
                        (unsigned long)i);
        if (i > 0 && !(p->table_x[i] > p->table_x[i - 1]))
            return fail(err, errlen, ROAD_EPARAM,
                        "table x must increase strictly: row %lu has x=%.17g after %.17g",
                        (unsigned long)i, p->table_x[i], p->table_x[i - 1]);
    }
    rc = alloc_samples(out, n, mem, err, errlen);
    if (rc != ROAD_OK) return rc;
    memcpy(out->x, p->table_x, n * sizeof(double));
    memcpy(out->z[0], p->table_z_left, n * sizeof(double));
    memcpy(out->z[1], p->table_z_right, n * sizeof(double));
    out->kind = ROAD_TABLE;
    return ROAD_OK;
}

/* Section 8a: the mean of realizations 0 .. N-1 (realization 0 is already in out->z). */
static int average_realizations(int harmonic, double a_coef, double w, const RoadParams *p,
                                size_t m, RoadProfile *out, Mem mem)
{
    double *left = alloc_doubles(mem, 2 * m), *right;
    int r, nr = p->realizations;
    size_t i;
    if (left == NULL) return ROAD_ENOMEM;
    right = left + m;
    for (r = 1; r < nr; ++r) {
        int rc = psd_tracks(harmonic, a_coef, w, (uint64_t)road_realization_seed(p->seed, r),
                            p->coherence, m, p->spacing, left, right, mem);
        if (rc != ROAD_OK) {
            mem.release(left);
            return rc;
        }
        for (i = 0; i < m; ++i) {
            out->z[0][i] += left[i];
            out->z[1][i] += right[i];
        }
    }
    for (i = 0; i < m; ++i) {
        out->z[0][i] /= (double)nr;
        out->z[1][i] /= (double)nr;
    }
    mem.release(left);
    return ROAD_OK;
}

static int build_psd(const RoadParams *p, RoadProfile *out, Mem mem, char *err,
                     size_t errlen)
{
    double a_coef, w = p->waviness, m_real;
    int harmonic, rc, nr;
    size_t m, i;
    if ((rc = check_real("waviness", w, 1, err, errlen)) != ROAD_OK) return rc;
    if (is_given(p->preset) == (p->roughness != 0.0))
        return fail(err, errlen, ROAD_EPARAM,
                    "preset, roughness: give exactly one of them for kind 'psd'");
    if (is_given(p->preset)) {
        if (road_preset_roughness(p->preset, w, &a_coef) != ROAD_OK)
            return fail(err, errlen, ROAD_EPARAM,
                        "preset: unknown value '%s' (expected very_good, good, average, "
                        "poor, A, B, C, D, E, F, G, H)", p->preset);
    } else {
        a_coef = p->roughness;
        if ((rc = check_real("roughness", a_coef, 1, err, errlen)) != ROAD_OK) return rc;
    }
    if (p->method != NULL && strcmp(p->method, "harmonic") == 0)
        harmonic = 1;
    else if (p->method != NULL && strcmp(p->method, "filter") == 0)
        harmonic = 0;
    else
        return fail(err, errlen, ROAD_EPARAM,
                    "method: unknown value '%s' (expected harmonic, filter)",
                    shown(p->method));
    if (!harmonic && w != 2.0)
        return fail(err, errlen, ROAD_EPARAM,
                    "waviness: method 'filter' realises waviness 2 only, got %g; use "
                    "method 'harmonic'", w);
    if ((rc = check_real("length", p->length, 1, err, errlen)) != ROAD_OK ||
        (rc = check_real("spacing", p->spacing, 1, err, errlen)) != ROAD_OK)
        return rc;
    if (!(p->coherence >= 0.0 && p->coherence <= 1.0))
        return fail(err, errlen, ROAD_EPARAM, "coherence must be within [0, 1], got %g",
                    p->coherence);
    m_real = ceil(p->length / p->spacing - 1e-9);
    if (!(m_real >= 4.0 && m_real <= (double)ROAD_MAX_SAMPLES))
        return fail(err, errlen, ROAD_EPARAM,
                    "length/spacing gives %.0f samples; need 4 to %lu (length=%g, "
                    "spacing=%g)", m_real, (unsigned long)ROAD_MAX_SAMPLES, p->length,
                    p->spacing);
    if (harmonic && m_real > (double)ROAD_MAX_HARMONIC_SAMPLES)
        return fail(err, errlen, ROAD_EPARAM,
                    "length/spacing gives %.0f samples; method 'harmonic' takes at most %lu "
                    "(length=%g, spacing=%g: shorten the road or widen the spacing)", m_real,
                    (unsigned long)ROAD_MAX_HARMONIC_SAMPLES, p->length, p->spacing);
    m = (size_t)m_real;
    nr = p->realizations;
    if (!(nr >= 1 && nr <= ROAD_MAX_REALIZATIONS))
        return fail(err, errlen, ROAD_EPARAM, "realizations must be within 1 to %d, got %d",
                    ROAD_MAX_REALIZATIONS, nr);
    if ((double)nr * m_real > (double)ROAD_MAX_SAMPLES)
        return fail(err, errlen, ROAD_EPARAM,
                    "realizations x samples = %d x %lu exceeds %lu (lower realizations, or "
                    "length/spacing)", nr, (unsigned long)m, (unsigned long)ROAD_MAX_SAMPLES);
    rc = alloc_samples(out, m, mem, err, errlen);
    if (rc != ROAD_OK) return rc;
    for (i = 0; i < m; ++i) out->x[i] = (double)i * p->spacing;
    rc = psd_tracks(harmonic, a_coef, w, (uint64_t)p->seed, p->coherence, m, p->spacing,
                    out->z[0], out->z[1], mem);
    if (rc == ROAD_OK && nr > 1) rc = average_realizations(harmonic, a_coef, w, p, m, out, mem);
    if (rc != ROAD_OK)
        return fail(err, errlen, rc, "out of memory for %lu samples", (unsigned long)m);
    out->kind = ROAD_PSD;
    out->roughness = a_coef;
    return ROAD_OK;
}

void road_params_init(RoadParams *p)
{
    if (p == NULL) return;
    memset(p, 0, sizeof *p);
    p->kind = NULL;
    p->preset = NULL;
    p->method = "filter";
    p->waviness = 2.0;
    p->length = 256.0;
    p->spacing = 0.125;
    p->realizations = 1;
    p->table_x = p->table_z_left = p->table_z_right = NULL;
}

int road_build(const RoadParams *p, RoadProfile *out, road_alloc_fn alloc,
               road_free_fn free_fn, char *err, size_t errlen)
{
    Mem mem = mem_of(alloc, free_fn);
    int rc;
    if (err != NULL && errlen > 0) err[0] = '\0';
    if (out == NULL) return fail(err, errlen, ROAD_EPARAM, "road_build: no output profile");
    memset(out, 0, sizeof *out);
    out->kind = ROAD_INVALID; /* until built: road_eval gives NaN */
    out->free_fn = mem.release;
    if (p == NULL) return fail(err, errlen, ROAD_EPARAM, "road_build: no parameters");
    if (p->kind != NULL && strcmp(p->kind, "flat") == 0) {
        out->kind = ROAD_FLAT;
        return ROAD_OK;
    }
    if (p->kind != NULL && strcmp(p->kind, "stepBump") == 0)
        return build_bump(p, out, err, errlen);
    if (p->kind != NULL && strcmp(p->kind, "psd") == 0)
        rc = build_psd(p, out, mem, err, errlen);
    else if (p->kind != NULL && strcmp(p->kind, "table") == 0)
        rc = build_table(p, out, mem, err, errlen);
    else if (p->kind == NULL)
        return fail(err, errlen, ROAD_EPARAM,
                    "kind: not given (expected flat, stepBump, psd, table)");
    else
        return fail(err, errlen, ROAD_EPARAM,
                    "kind: unknown value '%s' (expected flat, stepBump, psd, table)", p->kind);
    if (rc != ROAD_OK) road_free(out);
    return rc;
}

void road_free(RoadProfile *prof)
{
    if (prof == NULL) return;
    if (prof->x != NULL && prof->free_fn != NULL) prof->free_fn(prof->x);
    prof->x = prof->z[0] = prof->z[1] = NULL;
    prof->n = 0;
    prof->kind = ROAD_INVALID;
}

/* ---- evaluation (section 8) --------------------------------------------------------- */

double road_eval(const RoadProfile *prof, int track, double x, double *slope)
{
    const double *xs, *zs;
    size_t lo, hi, n;
    double dxs, dz, t;
    if (slope != NULL) *slope = NAN;
    if (prof == NULL || (track != ROAD_LEFT && track != ROAD_RIGHT) || isnan(x)) return NAN;
    if (prof->kind != ROAD_FLAT && prof->kind != ROAD_STEP_BUMP && prof->kind != ROAD_PSD &&
        prof->kind != ROAD_TABLE)
        return NAN;
    if (prof->kind == ROAD_FLAT || prof->kind == ROAD_STEP_BUMP) {
        if (slope != NULL) *slope = 0.0;
        if (prof->kind == ROAD_FLAT) return 0.0;
        return (x >= prof->bump_start && x < prof->bump_end) ? prof->bump_height : 0.0;
    }
    n = prof->n;
    xs = prof->x;
    zs = prof->z[track];
    if (n < 2 || xs == NULL || zs == NULL) return NAN;
    if (x < xs[0] || x > xs[n - 1]) {
        if (slope != NULL) *slope = 0.0;
        return x < xs[0] ? zs[0] : zs[n - 1];
    }
    lo = 0; /* largest j with xs[j] <= x, limited to n - 2 */
    hi = n - 1;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (xs[mid] <= x)
            lo = mid;
        else
            hi = mid;
    }
    dxs = xs[lo + 1] - xs[lo];
    dz = zs[lo + 1] - zs[lo];
    t = (x - xs[lo]) / dxs;
    if (slope != NULL) *slope = dz / dxs;
    return zs[lo] + t * dz;
}

/* ---- CSV table (section 9) ---------------------------------------------------------- */

static int is_blank(char c) { return c == ' ' || c == '\t'; }

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* Trim spaces and tabs: [*b, *e) */
static void trim(const char **b, const char **e)
{
    while (*b < *e && is_blank(**b)) ++*b;
    while (*e > *b && is_blank((*e)[-1])) --*e;
}

/* Does [b, e) match [+-]?(digits[.digits*]|.digits)([eE][+-]?digits)? exactly? */
static int is_decimal(const char *b, const char *e)
{
    int lead = 0, frac = 0;
    if (b < e && (*b == '+' || *b == '-')) ++b;
    while (b < e && is_digit(*b)) ++b, ++lead;
    if (b < e && *b == '.') {
        ++b;
        while (b < e && is_digit(*b)) ++b, ++frac;
    }
    if (lead == 0 && frac == 0) return 0;
    if (b < e && (*b == 'e' || *b == 'E')) {
        int exp_digits = 0;
        ++b;
        if (b < e && (*b == '+' || *b == '-')) ++b;
        while (b < e && is_digit(*b)) ++b, ++exp_digits;
        if (exp_digits == 0) return 0;
    }
    return b == e;
}

/* Convert a checked decimal [b, e) independently of the locale's decimal point. */
static int to_double(const char *b, const char *e, double *v)
{
    char buf[LINE_MAX_CHARS + 16];
    const char *point = localeconv()->decimal_point;
    size_t plen = (point != NULL && point[0] != '\0') ? strlen(point) : 1, k = 0;
    char *end;
    if (point == NULL || point[0] == '\0') point = ".";
    for (; b < e; ++b) {
        if (k + plen + 1 >= sizeof buf) return 0;
        if (*b == '.') {
            memcpy(buf + k, point, plen);
            k += plen;
        } else {
            buf[k++] = *b;
        }
    }
    buf[k] = '\0';
    *v = strtod(buf, &end);
    return *end == '\0' && isfinite(*v);
}

typedef struct Rows {
    size_t n, cap;
    double *data; /* 3 * cap: x, zLeft, zRight interleaved */
} Rows;

static int rows_push(Rows *r, const double v[3], Mem mem)
{
    if (r->n == r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 256;
        if (r->cap >= ROAD_MAX_SAMPLES) return ROAD_EPARAM;
        double *grown = alloc_doubles(mem, 3 * cap);
        if (grown == NULL) return ROAD_ENOMEM;
        if (r->data != NULL) {
            memcpy(grown, r->data, 3 * r->n * sizeof(double));
            mem.release(r->data);
        }
        r->data = grown;
        r->cap = cap;
    }
    memcpy(r->data + 3 * r->n, v, 3 * sizeof(double));
    r->n++;
    return ROAD_OK;
}

/* Split [b, e) at commas into at most 3 trimmed fields; returns the field count (4 = more). */
static int split3(const char *b, const char *e, const char *fb[3], const char *fe[3])
{
    int count = 0;
    for (;;) {
        const char *c = b;
        while (c < e && *c != ',') ++c;
        if (count == 3) return 4;
        fb[count] = b;
        fe[count] = c;
        trim(&fb[count], &fe[count]);
        ++count;
        if (c == e) return count;
        b = c + 1;
    }
}

/* Parse one non-skipped line; *header_seen tells whether the header came already. */
static int parse_line(const char *b, const char *e, const char *path, unsigned long line,
                      int *header_seen, Rows *rows, Mem mem, char *err, size_t errlen)
{
    static const char *const names[3] = {"x", "zLeft", "zRight"};
    const char *fb[3], *fe[3];
    double v[3];
    int nf = split3(b, e, fb, fe), i;
    if (!*header_seen) {
        int ok = nf == 3;
        for (i = 0; ok && i < 3; ++i)
            ok = (size_t)(fe[i] - fb[i]) == strlen(names[i]) &&
                 memcmp(fb[i], names[i], strlen(names[i])) == 0;
        if (!ok)
            return fail(err, errlen, ROAD_EFORMAT,
                        "%s, line %lu: expected the header 'x,zLeft,zRight'", path, line);
        *header_seen = 1;
        return ROAD_OK;
    }
    if (nf != 3)
        return fail(err, errlen, ROAD_EFORMAT,
                    "%s, line %lu: expected 3 comma-separated numbers, got %s fields", path,
                    line, nf == 4 ? "more than 3" : (nf == 2 ? "2" : "1"));
    for (i = 0; i < 3; ++i) {
        if (!is_decimal(fb[i], fe[i]))
            return fail(err, errlen, ROAD_EFORMAT, "%s, line %lu: not a decimal number: '%.*s'",
                        path, line, (int)(fe[i] - fb[i]), fb[i]);
        if (!to_double(fb[i], fe[i], &v[i]))
            return fail(err, errlen, ROAD_EFORMAT, "%s, line %lu: number out of range: '%.*s'",
                        path, line, (int)(fe[i] - fb[i]), fb[i]);
    }
    if (rows->n > 0 && !(v[0] > rows->data[3 * (rows->n - 1)]))
        return fail(err, errlen, ROAD_EFORMAT,
                    "%s, line %lu: x must increase strictly (%.17g after %.17g)", path, line,
                    v[0], rows->data[3 * (rows->n - 1)]);
    i = rows_push(rows, v, mem);
    if (i == ROAD_EPARAM)
        return fail(err, errlen, ROAD_EFORMAT, "%s, line %lu: more than %lu rows", path, line,
                    (unsigned long)ROAD_MAX_SAMPLES);
    if (i != ROAD_OK)
        return fail(err, errlen, ROAD_ENOMEM, "%s, line %lu: out of memory", path, line);
    return ROAD_OK;
}

/* Read and parse every line of an open file into rows. */
static int parse_lines(FILE *f, const char *path, Rows *rows, Mem mem, char *err,
                       size_t errlen)
{
    char buf[LINE_MAX_CHARS];
    unsigned long line = 0;
    int header_seen = 0, rc;
    while (fgets(buf, sizeof buf, f) != NULL) {
        size_t len = strlen(buf);
        const char *b = buf, *e;
        ++line;
        if (len > 0 && buf[len - 1] == '\n')
            --len;
        else if (!feof(f))
            return fail(err, errlen, ROAD_EFORMAT, "%s, line %lu: longer than %d characters",
                        path, line, LINE_MAX_CHARS - 2);
        if (len > 0 && buf[len - 1] == '\r') --len;
        e = buf + len;
        if (line == 1 && len >= 3 && memcmp(buf, "\xEF\xBB\xBF", 3) == 0) b += 3;
        {
            const char *tb = b, *te = e;
            trim(&tb, &te);
            if (tb == te || *tb == '#') continue;
        }
        rc = parse_line(b, e, path, line, &header_seen, rows, mem, err, errlen);
        if (rc != ROAD_OK) return rc;
    }
    if (ferror(f)) return fail(err, errlen, ROAD_EFILE, "%s: read error", path);
    if (!header_seen)
        return fail(err, errlen, ROAD_EFORMAT, "%s: no header line 'x,zLeft,zRight'", path);
    if (rows->n < 2)
        return fail(err, errlen, ROAD_EFORMAT, "%s: need at least 2 data rows, got %lu", path,
                    (unsigned long)rows->n);
    return ROAD_OK;
}

/* Open a table file for reading, regular files only: a FIFO (whose open would wait for a
 * writer, forever), a directory, a device or a socket is refused, naming it. On POSIX the file
 * is opened without blocking and checked on its descriptor (no race between check and open). */
static FILE *open_regular(const char *path, int *rc, char *err, size_t errlen)
{
    struct stat st;
    FILE *f;
#if !defined(_WIN32)
    int fd = open(path, O_RDONLY | O_NONBLOCK), flags;
    if (fd < 0) {
        *rc = fail(err, errlen, ROAD_EFILE, errno == ENOENT ? "table file not found: '%s'" :
                   "table file '%s' cannot be opened (%s)", path, strerror(errno));
        return NULL;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(fd);
        *rc = fail(err, errlen, ROAD_EFILE, "table file '%s' is not a regular file (a directory, "
                   "named pipe, device or socket): give a CSV file", path);
        return NULL;
    }
    flags = fcntl(fd, F_GETFL);
    if (flags == -1 || fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) == -1 ||
        (f = fdopen(fd, "rb")) == NULL) {
        close(fd);
        *rc = fail(err, errlen, ROAD_EFILE, "table file '%s' cannot be opened", path);
        return NULL;
    }
#else
    if (stat(path, &st) != 0) {
        *rc = fail(err, errlen, ROAD_EFILE, "table file not found: '%s'", path);
        return NULL;
    }
    if ((st.st_mode & S_IFMT) != S_IFREG) {
        *rc = fail(err, errlen, ROAD_EFILE, "table file '%s' is not a regular file (a directory, "
                   "named pipe or device): give a CSV file", path);
        return NULL;
    }
    f = fopen(path, "rb");
    if (f == NULL) {
        *rc = fail(err, errlen, ROAD_EFILE, "table file '%s' cannot be opened", path);
        return NULL;
    }
#endif
    return f;
}

int road_parse_table(const char *path, RoadTable *out, road_alloc_fn alloc,
                     road_free_fn free_fn, char *err, size_t errlen)
{
    Mem mem = mem_of(alloc, free_fn);
    Rows rows = {0, 0, NULL};
    FILE *f;
    double *block;
    size_t i;
    int rc;
    if (err != NULL && errlen > 0) err[0] = '\0';
    if (out == NULL) return fail(err, errlen, ROAD_EPARAM, "road_parse_table: no output table");
    memset(out, 0, sizeof *out);
    out->free_fn = mem.release;
    if (path == NULL) return fail(err, errlen, ROAD_EFILE, "table file: no path given");
    f = open_regular(path, &rc, err, errlen);
    if (f == NULL) return rc;
    rc = parse_lines(f, path, &rows, mem, err, errlen);
    fclose(f);
    if (rc == ROAD_OK) {
        block = alloc_doubles(mem, 3 * rows.n);
        if (block == NULL) {
            rc = fail(err, errlen, ROAD_ENOMEM, "%s: out of memory", path);
        } else {
            out->n = rows.n;
            out->x = block;
            out->z_left = block + rows.n;
            out->z_right = block + 2 * rows.n;
            for (i = 0; i < rows.n; ++i) {
                out->x[i] = rows.data[3 * i];
                out->z_left[i] = rows.data[3 * i + 1];
                out->z_right[i] = rows.data[3 * i + 2];
            }
        }
    }
    if (rows.data != NULL) mem.release(rows.data);
    return rc;
}

void road_table_free(RoadTable *table)
{
    if (table == NULL) return;
    if (table->x != NULL && table->free_fn != NULL) table->free_fn(table->x);
    table->x = table->z_left = table->z_right = NULL;
    table->n = 0;
}
