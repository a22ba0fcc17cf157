/* The plain packet loop (docs/benchmarks.md: Roofline): what a hand-written
 * CPU ray caster reaches on one core, for ivr's per-core speed to be read
 * against. 16 rays a packet (a 4 x 4 tile), every step a sample: the 8
 * corners from 4 32-bit gathers (a row's x-neighbours share a word), 7
 * lerps, one gather of an RGBA8 transfer function (the nearest entry), and
 * front-to-back compositing; no skipping, no early termination. AVX-512
 * (one register a packet) or AVX2 (two), else the C reference ray by ray.
 * The arithmetic is roof_ref_packet's, fused where it fuses, so the results
 * are the same bits. */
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

/* The packet of the 4 x 4 tile at ray (u0, v0). */
static void roof_vpacket(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, int u0,
                         int v0, float *out) {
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
    const vf dx = vset(r->dir[0]), dy = vset(r->dir[1]), one = vset(1.0f);
    const vf s = vset(1.0f / 255.0f);
    for (int k = 0; k < r->steps; k++) {
        vf t = vset((float)k), qz = vset((float)k * r->dir[2]);
        for (int h = 0; h < ROOF_NV; h++) {
            vf value = roof_vsample(vol, r->dims, vfma(t, dx, sx[h]), vfma(t, dy, sy[h]), qz);
            vi c = igather(table8, vtrunc(value), 4);
            vf w = vmul(vsub(one, aa[h]), vmul(roof_vbyte(c, 3), s));
            ar[h] = vfma(w, vmul(roof_vbyte(c, 0), s), ar[h]);
            ag[h] = vfma(w, vmul(roof_vbyte(c, 1), s), ag[h]);
            ab[h] = vfma(w, vmul(roof_vbyte(c, 2), s), ab[h]);
            aa[h] = vadd(aa[h], w);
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
            roof_vpacket(r, vol, table8, u0, v0, out);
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
#endif
