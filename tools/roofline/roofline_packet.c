/* The plain packet loop (docs/benchmarks.md: Roofline): what a hand-written
 * CPU ray caster reaches on one core, for ivr's per-core speed to be read
 * against. 16 rays a packet (a 4 x 4 tile), every step a sample: the 8
 * corners from 4 32-bit gathers (a row's x-neighbours share a word), 7
 * lerps, one gather of an RGBA8 transfer function (the nearest entry), and
 * front-to-back compositing; no skipping, no early termination. AVX-512
 * (one register a packet) or AVX2 (two), else the C reference ray by ray.
 * The arithmetic is roof_ref_packet's, fused where it fuses, so the results
 * are the same bits. roof_packet_float_run is the same loop with ivr's own
 * sample: the float table in pairs, linear between entries (four 64-bit
 * gathers), composited as roof_ref_composite does, to its bits. */
#include "roofline.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

#if defined(__AVX512F__)
#define ROOF_VL 16
typedef __m512 vf;
typedef __m512i vi;
#define vset(x) _mm512_set1_ps(x)
#define vadd _mm512_add_ps
#define vsub _mm512_sub_ps
#define vmul _mm512_mul_ps
#define vfma _mm512_fmadd_ps
#define vmax _mm512_max_ps
#define vmin _mm512_min_ps
#define vtrunc _mm512_cvttps_epi32
#define vfloat _mm512_cvtepi32_ps
#define iset _mm512_set1_epi32
#define imin _mm512_min_epi32
#define imul _mm512_mullo_epi32
#define iadd _mm512_add_epi32
#define iand _mm512_and_si512
#define ishr _mm512_srli_epi32
#define igather(base, idx, scale) _mm512_i32gather_epi32(idx, (const void *)(base), scale)
#define vstore _mm512_storeu_ps
#define islli _mm512_slli_epi32
#define ISA "AVX-512"
#elif defined(__AVX2__)
#define ROOF_VL 8
typedef __m256 vf;
typedef __m256i vi;
#define vset(x) _mm256_set1_ps(x)
#define vadd _mm256_add_ps
#define vsub _mm256_sub_ps
#define vmul _mm256_mul_ps
#define vfma _mm256_fmadd_ps
#define vmax _mm256_max_ps
#define vmin _mm256_min_ps
#define vtrunc _mm256_cvttps_epi32
#define vfloat _mm256_cvtepi32_ps
#define iset _mm256_set1_epi32
#define imin _mm256_min_epi32
#define imul _mm256_mullo_epi32
#define iadd _mm256_add_epi32
#define iand _mm256_and_si256
#define ishr _mm256_srli_epi32
#define igather(base, idx, scale) _mm256_i32gather_epi32((const int *)(base), idx, scale)
#define vstore _mm256_storeu_ps
#define islli _mm256_slli_epi32
#define ISA "AVX2"
#endif

#ifdef ROOF_VL
#define ROOF_NV (16 / ROOF_VL) /* registers a packet */

const char *roof_packet_isa(void) {
    return ISA;
}

/* The lower corner along an axis of d points and the fraction. */
static inline vi roof_vcell(vf q, int d, vf *f) {
    q = vmin(vmax(q, vset(0.0f)), vset((float)(d - 1)));
    vi i = imin(vtrunc(q), iset(d - 2));
    *f = vsub(q, vfloat(i));
    return i;
}

static inline vf roof_vlerp(vf a, vf b, vf f) {
    return vfma(f, vsub(b, a), a);
}

static inline vf roof_vbyte(vi w, int k) {
    switch (k) {
    case 0:
        return vfloat(iand(w, iset(0xff)));
    case 1:
        return vfloat(iand(ishr(w, 8), iset(0xff)));
    case 2:
        return vfloat(iand(ishr(w, 16), iset(0xff)));
    default:
        return vfloat(ishr(w, 24));
    }
}

static inline vf roof_vsample(const uint8_t *vol, const int *dims, vf qx, vf qy, vf qz) {
    vf fx, fy, fz;
    vi ix = roof_vcell(qx, dims[0], &fx), iy = roof_vcell(qy, dims[1], &fy);
    vi iz = roof_vcell(qz, dims[2], &fz);
    vi base = iadd(imul(iadd(imul(iz, iset(dims[1])), iy), iset(dims[0])), ix);
    vi row = iset(dims[0]), slice = iset(dims[0] * dims[1]);
    vi w00 = igather(vol, base, 1), w10 = igather(vol, iadd(base, row), 1);
    vi w01 = igather(vol, iadd(base, slice), 1);
    vi w11 = igather(vol, iadd(iadd(base, slice), row), 1);
    vf l00 = roof_vlerp(roof_vbyte(w00, 0), roof_vbyte(w00, 1), fx);
    vf l10 = roof_vlerp(roof_vbyte(w10, 0), roof_vbyte(w10, 1), fx);
    vf l01 = roof_vlerp(roof_vbyte(w01, 0), roof_vbyte(w01, 1), fx);
    vf l11 = roof_vlerp(roof_vbyte(w11, 0), roof_vbyte(w11, 1), fx);
    return roof_vlerp(roof_vlerp(l00, l10, fy), roof_vlerp(l01, l11, fy), fz);
}

/* Pair p of each lane's table entry e (8 floats an entry: ivr's layout),
 * its first and second float: two 64-bit gathers and a shuffle per half. */
static inline void roof_vpair(const float *table, vi e, int p, vf *first, vf *second) {
    vi idx = iadd(islli(e, 2), iset(p));
#if ROOF_VL == 16
    __m512i lo = _mm512_i32gather_epi64(_mm512_castsi512_si256(idx), (const void *)table, 8);
    __m512i hi = _mm512_i32gather_epi64(_mm512_extracti64x4_epi64(idx, 1), (const void *)table, 8);
    const __m512i even =
        _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
    const __m512i odd =
        _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    *first = _mm512_castsi512_ps(_mm512_permutex2var_epi32(lo, even, hi));
    *second = _mm512_castsi512_ps(_mm512_permutex2var_epi32(lo, odd, hi));
#else
    const long long *t = (const long long *)(const void *)table;
    __m256 lo = _mm256_castsi256_ps(_mm256_i32gather_epi64(t, _mm256_castsi256_si128(idx), 8));
    __m256 hi = _mm256_castsi256_ps(_mm256_i32gather_epi64(t, _mm256_extracti128_si256(idx, 1), 8));
    /* within each 128-bit lane, then the 64-bit quarters back in order */
    __m256d a = _mm256_castps_pd(_mm256_shuffle_ps(lo, hi, _MM_SHUFFLE(2, 0, 2, 0)));
    __m256d b = _mm256_castps_pd(_mm256_shuffle_ps(lo, hi, _MM_SHUFFLE(3, 1, 3, 1)));
    *first = _mm256_castpd_ps(_mm256_permute4x64_pd(a, _MM_SHUFFLE(3, 1, 2, 0)));
    *second = _mm256_castpd_ps(_mm256_permute4x64_pd(b, _MM_SHUFFLE(3, 1, 2, 0)));
#endif
}

static inline vf roof_vtf(const float *table, vi e, int p, vf f) {
    vf v0, v1;
    roof_vpair(table, e, p, &v0, &v1);
    return roof_vlerp(v0, v1, f);
}

/* One sample's front-to-back step: ivr's float table (float_table) or the
 * RGBA8 one's nearest entry. */
static inline void roof_vcomposite(vf value, const uint32_t *table8, const float *table, vf *ar,
                                   vf *ag, vf *ab, vf *aa) {
    const vf one = vset(1.0f);
    if (table) {
        vi e = imin(vtrunc(value), iset(254));
        vf f = vsub(value, vfloat(e));
        vf w = vmul(vsub(one, *aa), roof_vtf(table, e, 0, f));
        *ar = vadd(*ar, vmul(w, roof_vtf(table, e, 1, f)));
        *ag = vadd(*ag, vmul(w, roof_vtf(table, e, 2, f)));
        *ab = vadd(*ab, vmul(w, roof_vtf(table, e, 3, f)));
        *aa = vadd(*aa, w);
        return;
    }
    const vf s = vset(1.0f / 255.0f);
    vi c = igather(table8, vtrunc(value), 4);
    vf w = vmul(vsub(one, *aa), vmul(roof_vbyte(c, 3), s));
    *ar = vfma(w, vmul(roof_vbyte(c, 0), s), *ar);
    *ag = vfma(w, vmul(roof_vbyte(c, 1), s), *ag);
    *ab = vfma(w, vmul(roof_vbyte(c, 2), s), *ab);
    *aa = vadd(*aa, w);
}

/* The packet of the 4 x 4 tile at ray (u0, v0); table NULL: table8's. */
static inline __attribute__((always_inline)) void
roof_vpacket(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, const float *table,
             int u0, int v0, float *out) {
    vf sx[ROOF_NV], sy[ROOF_NV], ar[ROOF_NV], ag[ROOF_NV], ab[ROOF_NV], aa[ROOF_NV];
    for (int h = 0; h < ROOF_NV; h++) {
        float us[ROOF_VL], vs[ROOF_VL];
        for (int j = 0; j < ROOF_VL; j++) {
            int l = h * ROOF_VL + j;
            us[j] = (float)(u0 + l % 4) * r->ray[0], vs[j] = (float)(v0 + l / 4) * r->ray[1];
        }
#if ROOF_VL == 16
        sx[h] = _mm512_loadu_ps(us), sy[h] = _mm512_loadu_ps(vs);
#else
        sx[h] = _mm256_loadu_ps(us), sy[h] = _mm256_loadu_ps(vs);
#endif
        ar[h] = ag[h] = ab[h] = aa[h] = vset(0.0f);
    }
    const vf dx = vset(r->dir[0]), dy = vset(r->dir[1]);
    for (int k = 0; k < r->steps; k++) {
        vf t = vset((float)k), qz = vset((float)k * r->dir[2]);
        for (int h = 0; h < ROOF_NV; h++) {
            vf value = roof_vsample(vol, r->dims, vfma(t, dx, sx[h]), vfma(t, dy, sy[h]), qz);
            roof_vcomposite(value, table8, table, &ar[h], &ag[h], &ab[h], &aa[h]);
        }
    }
    for (int h = 0; h < ROOF_NV; h++) {
        float c[4][ROOF_VL];
        vstore(c[0], ar[h]), vstore(c[1], ag[h]), vstore(c[2], ab[h]), vstore(c[3], aa[h]);
        for (int j = 0; j < ROOF_VL; j++) {
            int l = h * ROOF_VL + j;
            float *o = out + 4 * ((size_t)(v0 + l / 4) * r->nu + (size_t)(u0 + l % 4));
            for (int ch = 0; ch < 4; ch++)
                o[ch] = c[ch][j];
        }
    }
}

void roof_packet_run(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, float *out) {
    for (int v0 = 0; v0 < r->nv; v0 += 4)
        for (int u0 = 0; u0 < r->nu; u0 += 4)
            roof_vpacket(r, vol, table8, NULL, u0, v0, out);
}

void roof_packet_float_run(const roof_rays *r, const uint8_t *vol, const float *table, float *out) {
    for (int v0 = 0; v0 < r->nv; v0 += 4)
        for (int u0 = 0; u0 < r->nu; u0 += 4)
            roof_vpacket(r, vol, NULL, table, u0, v0, out);
}
#else
const char *roof_packet_isa(void) {
    return "scalar";
}

void roof_packet_run(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, float *out) {
    for (int v = 0; v < r->nv; v++)
        for (int u = 0; u < r->nu; u++)
            roof_ref_packet(r, vol, table8, u, v, out + 4 * ((size_t)v * r->nu + u));
}

void roof_packet_float_run(const roof_rays *r, const uint8_t *vol, const float *table, float *out) {
    for (int v = 0; v < r->nv; v++)
        for (int u = 0; u < r->nu; u++)
            roof_ref_composite(r, vol, table, u, v, out + 4 * ((size_t)v * r->nu + u));
}
#endif
