/* The roofline microbenchmarks (docs/benchmarks.md: Roofline): the rays,
 * volumes and tables they share, and the C reference every figure is
 * checked against before it is printed. */
#ifndef ROOFLINE_H
#define ROOFLINE_H
#include <stddef.h>
#include <stdint.h>

/* nu x nv rays (multiples of 4: packets of 4 x 4) through a volume of dims
 * voxels; ray (u, v) starts at (u * ray[0], v * ray[1], 0) and moves by dir
 * a step, `steps` steps, every one a sample inside the volume. */
typedef struct {
    int dims[3];
    int nu, nv;
    float ray[2];
    float dir[3];
    int steps;
} roof_rays;

/* Rays across a cube of side voxels at step 0.5, slightly oblique (so
 * that neighbouring lanes read neighbouring, not equal, cells). */
roof_rays roof_rays_make(int side, int nu, int nv);
double roof_rays_samples(const roof_rays *r);

/* A volume of dims voxels with 4 bytes of padding (the 32-bit corner reads
 * of the last cell), values that differ from voxel to voxel. */
uint8_t *roof_volume_make(const int dims[3]);
/* The float transfer function in ivr's pair layout (8 floats an entry:
 * a_e, a_e+1, r_e, r_e+1, g_e, g_e+1, b_e, b_e+1), 256 entries; and the same
 * colours as RGBA8 words (red in the low byte), one an entry. */
void roof_table_make(float table[8 * 256]);
void roof_table8_make(uint32_t table8[256]);

/* The C reference, one ray at a time. */
float roof_ref_sum(const roof_rays *r, const uint8_t *vol, int u, int v);
void roof_ref_composite(const roof_rays *r, const uint8_t *vol, const float *table, int u, int v,
                        float rgba[4]);
void roof_ref_packet(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, int u, int v,
                     float rgba[4]);

/* The largest difference between got (comp values a ray, nu x nv rays) and
 * the reference of which (0 sum, 1 composite, 2 packet, 3 packet-float:
 * composite's reference), over every `stride`-th ray. */
double roof_ref_error(const roof_rays *r, const uint8_t *vol, const void *table, int which,
                      const float *got, int stride);

/* The OpenCL device (the first one, as ivr's default). */
typedef struct roof_cl roof_cl;
roof_cl *roof_cl_open(const char *kernel_file, char *err, size_t size);
void roof_cl_close(roof_cl *cl);
const char *roof_cl_name(const roof_cl *cl);
unsigned roof_cl_units(const roof_cl *cl);
/* Kernel roofline_gather (table NULL; out: 1 float a ray) or
 * roofline_composite (out: RGBA floats a ray), `runs` timed runs after a
 * warm-up, seconds of each in seconds[]. 0 or -1 with a message in err. */
int roof_cl_run(roof_cl *cl, const roof_rays *r, const uint8_t *vol, const float *table, float *out,
                int runs, double *seconds, char *err, size_t size);

/* The plain packet loop on the host, one core: RGBA a ray into out.
 * roof_packet_isa names the path built (AVX-512, AVX2 or scalar). */
const char *roof_packet_isa(void);
void roof_packet_run(const roof_rays *r, const uint8_t *vol, const uint32_t *table8, float *out);
/* The same loop with ivr's sample: the float table in pairs (roof_table_make),
 * linear between entries, composited as roof_ref_composite, to its bits. */
void roof_packet_float_run(const roof_rays *r, const uint8_t *vol, const float *table, float *out);

/* Streaming bandwidth on one core: the sum of n 64-bit words, and a copy. */
uint64_t roof_mem_sum(const uint64_t *a, size_t n);
void roof_mem_copy(void *dst, const void *src, size_t bytes);

double roof_now(void);
double roof_median(double *v, int n);
#endif
