/* NRRD header parsing and serial box reads (host/input/nrrd_header.c,
 * host/input/volume_read.c). Each test writes its own small NRRD files into a
 * temporary folder, so the expected bytes are known exactly. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "input/volume.h"

#define MAX_CREATED 256

static char tmp_dir[IVR_PATH_LEN];
static char created[MAX_CREATED][IVR_PATH_LEN]; /* removed in reverse order */
static int n_created;

/* ---- temporary files ---------------------------------------------------- */

static void remember(const char *path) {
    assert_true(n_created < MAX_CREATED);
    snprintf(created[n_created++], IVR_PATH_LEN, "%s", path);
}

static void tmp_path(char *out, const char *name) {
    int n = snprintf(out, IVR_PATH_LEN, "%s/%s", tmp_dir, name);
    assert_true(n > 0 && n < IVR_PATH_LEN);
}

static void make_subdir(const char *name) {
    char path[IVR_PATH_LEN];
    tmp_path(path, name);
    assert_int_equal(mkdir(path, 0700), 0);
    remember(path);
}

/* Writes head then data into tmp_dir/name; returns the file's full path. */
static void write_file(char *path, const char *name, const void *head, size_t nhead,
                       const void *data, size_t ndata) {
    tmp_path(path, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(head, 1, nhead, f), nhead);
    if (ndata > 0) {
        assert_int_equal(fwrite(data, 1, ndata, f), ndata);
    }
    assert_int_equal(fclose(f), 0);
    remember(path);
}

/* An attached NRRD: magic, the given fields, the blank line, the data. */
static void write_nrrd(char *path, const char *name, const char *fields, const void *data,
                       size_t ndata) {
    char head[4096];
    int n = snprintf(head, sizeof head, "NRRD0004\n%s\n", fields);
    assert_true(n > 0 && (size_t)n < sizeof head);
    write_file(path, name, head, (size_t)n, data, ndata);
}

/* A detached header: magic and fields only. */
static void write_nhdr(char *path, const char *name, const char *fields) {
    char head[4096];
    int n = snprintf(head, sizeof head, "NRRD0004\n%s", fields);
    assert_true(n > 0 && (size_t)n < sizeof head);
    write_file(path, name, head, (size_t)n, NULL, 0);
}

static int group_setup(void **state) {
    (void)state;
    const char *base = getenv("IVR_TMP");
    snprintf(tmp_dir, sizeof tmp_dir, "%s/ivr-volume-XXXXXX", base && *base ? base : "/tmp");
    return mkdtemp(tmp_dir) ? 0 : -1;
}

static int group_teardown(void **state) {
    (void)state;
    while (n_created > 0) {
        remove(created[--n_created]);
    }
    return rmdir(tmp_dir);
}

/* ---- expected data ------------------------------------------------------ */

static void put_u16(unsigned char *p, uint16_t v, int big) {
    p[big ? 0 : 1] = (unsigned char)(v >> 8);
    p[big ? 1 : 0] = (unsigned char)(v & 0xff);
}

static void put_u32(unsigned char *p, uint32_t v, int big) {
    for (int b = 0; b < 4; b++) {
        p[big ? 3 - b : b] = (unsigned char)(v >> (8 * b));
    }
}

static void put_f32(unsigned char *p, float f, int big) {
    uint32_t v;
    memcpy(&v, &f, sizeof v);
    put_u32(p, v, big);
}

/* A recognisable voxel value for index (x, y, z). */
static int pattern(int x, int y, int z) {
    return x + 10 * y + 100 * z;
}

static void expect_info(const ivr_volume_info *info, int nx, int ny, int nz, ivr_voxel_type type) {
    assert_int_equal(info->dims[0], nx);
    assert_int_equal(info->dims[1], ny);
    assert_int_equal(info->dims[2], nz);
    assert_int_equal(info->type, type);
}

static void read_ok(const char *path, ivr_volume_info *info) {
    ivr_err err = {0};
    int rc = volume_read_header(path, info, &err);
    if (rc != 0) {
        fail_msg("%s", err.msg);
    }
}

/* The message with every copy of path blanked out, so that a file named
 * after what it tests cannot satisfy the check by its name alone. */
static void without_path(char *out, const char *msg, const char *path) {
    size_t len = strlen(path);
    snprintf(out, IVR_ERR_LEN, "%s", msg);
    for (char *hit = strstr(out, path); hit; hit = strstr(hit + len, path)) {
        memset(hit, '#', len);
    }
}

/* The header must be refused with a message naming the file and saying why.
 * IVR_TEST_VERBOSE=1 prints the messages for review. */
static void expect_refused(const char *path, const char *word) {
    ivr_volume_info info;
    ivr_err err = {0};
    assert_int_equal(volume_read_header(path, &info, &err), -1);
    if (getenv("IVR_TEST_VERBOSE")) {
        print_message("refused: %s\n", err.msg);
    }
    char rest[IVR_ERR_LEN];
    without_path(rest, err.msg, path);
    if (!strstr(err.msg, path) || !strstr(rest, word)) {
        fail_msg("message lacks \"%s\" or the path: %s", word, err.msg);
    }
}

/* Refused with the fix command `ivr-convert PATH STEM-ivr.nrrd EXTRA`
 * (STEM: path less .nrrd or .nhdr), exactly as a shell runs it. */
static void expect_fix_command(const char *path, const char *extra) {
    char want[2 * IVR_PATH_LEN + 64];
    size_t n = strlen(path);
    snprintf(want, sizeof want, "`ivr-convert %s %.*s-ivr.nrrd%s`", path, (int)(n - 5), path,
             extra);
    ivr_volume_info info;
    ivr_err err = {0};
    assert_int_equal(volume_read_header(path, &info, &err), -1);
    if (!strstr(err.msg, want)) {
        fail_msg("message lacks %s: %s", want, err.msg);
    }
}

/* ---- pure helpers ------------------------------------------------------- */

static void test_type_helpers(void **state) {
    (void)state;
    assert_int_equal(voxel_type_size(IVR_U8), 1);
    assert_int_equal(voxel_type_size(IVR_U16), 2);
    assert_int_equal(voxel_type_size(IVR_I16), 2);
    assert_int_equal(voxel_type_size(IVR_F32), 4);
    assert_int_equal(voxel_memory_type(IVR_U8), IVR_U8);
    assert_int_equal(voxel_memory_type(IVR_U16), IVR_U16);
    assert_int_equal(voxel_memory_type(IVR_I16), IVR_F32);
    assert_int_equal(voxel_memory_type(IVR_F32), IVR_F32);
    assert_string_equal(voxel_type_name(IVR_U8), "uint8");
    assert_string_equal(voxel_type_name(IVR_U16), "uint16");
    assert_string_equal(voxel_type_name(IVR_I16), "int16");
    assert_string_equal(voxel_type_name(IVR_F32), "float");
}

static void test_box_voxels(void **state) {
    (void)state;
    ivr_box3i box = {{1, 2, 3}, {4, 6, 8}};
    assert_int_equal(box_voxels(&box), 3 * 4 * 5);
    ivr_box3i empty = {{1, 2, 3}, {4, 2, 8}};
    assert_int_equal(box_voxels(&empty), 0);
    ivr_box3i inverted = {{5, 0, 0}, {4, 1, 1}};
    assert_int_equal(box_voxels(&inverted), 0);
}

static void test_voxels_to_memory(void **state) {
    (void)state;
    unsigned char u16[4], f32[8], i16[4], u8[3] = {1, 2, 3}, u8_out[3];
    int big_host = 0;
    {
        const uint16_t one = 1;
        unsigned char b;
        memcpy(&b, &one, 1);
        big_host = b == 0;
    }
    /* Values written in the non-host order come back right with swap = 1. */
    put_u16(u16, 0x1234, !big_host);
    put_u16(u16 + 2, 0xfffe, !big_host);
    voxels_to_memory(IVR_U16, u16, u16, 2, 1);
    uint16_t got16[2];
    memcpy(got16, u16, sizeof got16);
    assert_int_equal(got16[0], 0x1234);
    assert_int_equal(got16[1], 0xfffe);

    put_f32(f32, -1.5f, !big_host);
    put_f32(f32 + 4, 1e30f, !big_host);
    voxels_to_memory(IVR_F32, f32, f32, 2, 1);
    float gotf[2];
    memcpy(gotf, f32, sizeof gotf);
    assert_true(gotf[0] == -1.5f && gotf[1] == 1e30f);

    put_u16(i16, (uint16_t)-32768, !big_host);
    put_u16(i16 + 2, 32767, !big_host);
    float fi[2];
    voxels_to_memory(IVR_I16, i16, fi, 2, 1);
    assert_true(fi[0] == -32768.0f && fi[1] == 32767.0f);
    put_u16(i16, (uint16_t)-7, big_host);
    voxels_to_memory(IVR_I16, i16, fi, 1, 0);
    assert_true(fi[0] == -7.0f);

    voxels_to_memory(IVR_U8, u8, u8_out, 3, 1);
    assert_memory_equal(u8, u8_out, 3);
}

/* ---- good headers ------------------------------------------------------- */

static void test_attached_u8(void **state) {
    (void)state;
    unsigned char data[5 * 4 * 3];
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 4; y++)
            for (int x = 0; x < 5; x++)
                data[(z * 4 + y) * 5 + x] = (unsigned char)pattern(x, y, z);
    const char *fields = "type: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: raw\n";
    char path[IVR_PATH_LEN];
    write_nrrd(path, "u8.nrrd", fields, data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    expect_info(&info, 5, 4, 3, IVR_U8);
    assert_string_equal(info.data_path, path);
    assert_int_equal(info.data_offset, strlen("NRRD0004\n") + strlen(fields) + 1);
    for (int a = 0; a < 3; a++) {
        assert_true(info.spacing[a] == 1.0 && info.origin[a] == 0.0);
    }
    unsigned char all[sizeof data];
    ivr_box3i box = {{0, 0, 0}, {5, 4, 3}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, all, &err), 0);
    assert_memory_equal(all, data, sizeof data);
}

static void test_big_endian_u16(void **state) {
    (void)state;
    unsigned char raw[3 * 2 * 2 * 2];
    uint16_t want[12];
    for (int i = 0; i < 12; i++) {
        want[i] = (uint16_t)(1000 + 257 * i);
        put_u16(raw + 2 * i, want[i], 1);
    }
    char path[IVR_PATH_LEN];
    write_nrrd(path, "be16.nrrd",
               "type: unsigned short\ndimension: 3\nsizes: 3 2 2\nendian: big\nencoding: raw\n",
               raw, sizeof raw);
    ivr_volume_info info;
    read_ok(path, &info);
    expect_info(&info, 3, 2, 2, IVR_U16);
    assert_int_equal(info.big_endian, 1);
    uint16_t got[12];
    ivr_box3i box = {{0, 0, 0}, {3, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    assert_memory_equal(got, want, sizeof want);
}

static void test_little_endian_i16(void **state) {
    (void)state;
    const int16_t values[8] = {-32768, -300, -1, 0, 1, 255, 4097, 32767};
    unsigned char raw[16];
    for (int i = 0; i < 8; i++) {
        put_u16(raw + 2 * i, (uint16_t)values[i], 0);
    }
    char path[IVR_PATH_LEN];
    write_nrrd(path, "le16.nrrd",
               "type: short\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n", raw,
               sizeof raw);
    ivr_volume_info info;
    read_ok(path, &info);
    expect_info(&info, 2, 2, 2, IVR_I16);
    assert_int_equal(info.big_endian, 0);
    float got[8];
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    for (int i = 0; i < 8; i++) {
        assert_true(got[i] == (float)values[i]);
    }
}

static void test_float32_both_endians(void **state) {
    (void)state;
    for (int big = 0; big <= 1; big++) {
        unsigned char raw[4 * 3 * 2 * 4];
        float want[24];
        for (int i = 0; i < 24; i++) {
            want[i] = (float)i * 0.25f - 3.0f;
            put_f32(raw + 4 * i, want[i], big);
        }
        char fields[256], path[IVR_PATH_LEN];
        snprintf(fields, sizeof fields,
                 "type: float\ndimension: 3\nsizes: 4 3 2\nendian: %s\nencoding: raw\n",
                 big ? "big" : "little");
        write_nrrd(path, big ? "f32be.nrrd" : "f32le.nrrd", fields, raw, sizeof raw);
        ivr_volume_info info;
        read_ok(path, &info);
        expect_info(&info, 4, 3, 2, IVR_F32);
        float got[24];
        ivr_box3i box = {{0, 0, 0}, {4, 3, 2}};
        ivr_err err;
        assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
        assert_memory_equal(got, want, sizeof want);
    }
}

/* The data file name is relative to the header's folder, not to the cwd. */
static void test_detached_relative(void **state) {
    (void)state;
    make_subdir("det");
    make_subdir("det/data");
    unsigned char data[2 * 2 * 2] = {1, 2, 3, 4, 5, 6, 7, 8};
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN], want[IVR_PATH_LEN];
    write_file(raw, "det/data/vol.raw", data, sizeof data, NULL, 0);
    write_nhdr(hdr, "det/vol.nhdr",
               "type: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: data/vol.raw\n");
    ivr_volume_info info;
    read_ok(hdr, &info);
    tmp_path(want, "det/data/vol.raw");
    assert_string_equal(info.data_path, want);
    assert_int_equal(info.data_offset, 0);
    unsigned char got[2];
    ivr_box3i box = {{0, 1, 1}, {2, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    assert_int_equal(got[0], 7);
    assert_int_equal(got[1], 8);
}

/* A bare file name ("vol.nhdr") has the current folder as its folder. */
static void test_detached_in_cwd(void **state) {
    (void)state;
    unsigned char data[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN], cwd[IVR_PATH_LEN];
    write_file(raw, "cwd.raw", data, sizeof data, NULL, 0);
    write_nhdr(hdr, "cwd.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: cwd.raw\n");
    assert_non_null(getcwd(cwd, sizeof cwd));
    assert_int_equal(chdir(tmp_dir), 0);
    ivr_volume_info info;
    ivr_err err = {0};
    int rc = volume_read_header("cwd.nhdr", &info, &err);
    unsigned char got[8] = {0};
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    int rc_read = rc == 0 ? volume_read_box(&info, &box, got, &err) : -1;
    assert_int_equal(chdir(cwd), 0);
    assert_int_equal(rc, 0);
    assert_int_equal(rc_read, 0);
    assert_string_equal(info.data_path, "./cwd.raw");
    assert_memory_equal(got, data, sizeof data);
}

static void test_detached_absolute(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN], fields[IVR_PATH_LEN + 128];
    write_file(raw, "abs.raw", data, sizeof data, NULL, 0);
    snprintf(fields, sizeof fields,
             "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: %s\n", raw);
    write_nhdr(hdr, "abs.nhdr", fields);
    ivr_volume_info info;
    read_ok(hdr, &info);
    assert_string_equal(info.data_path, raw);
}

static void test_byte_skip_detached(void **state) {
    (void)state;
    unsigned char data[7 + 8] = {'j', 'u', 'n', 'k', '!', '!', '!', 9, 8, 7, 6, 5, 4, 3, 2};
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN];
    write_file(raw, "skip.raw", data, sizeof data, NULL, 0);
    write_nhdr(hdr, "skip.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nbyte skip: 7\n"
               "data file: skip.raw\n");
    ivr_volume_info info;
    read_ok(hdr, &info);
    assert_int_equal(info.data_offset, 7);
    unsigned char got[8];
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    assert_memory_equal(got, data + 7, 8);
}

static void test_byte_skip_attached(void **state) {
    (void)state;
    const unsigned char data[5 + 8] = {0, 0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8};
    const char *fields = "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nbyte skip: 5\n";
    char path[IVR_PATH_LEN];
    write_nrrd(path, "skip.nrrd", fields, data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    assert_int_equal(info.data_offset, strlen("NRRD0004\n") + strlen(fields) + 1 + 5);
}

/* "byte skip: -1" means the data are the last bytes of the file. */
static void test_byte_skip_from_end(void **state) {
    (void)state;
    unsigned char data[3 + 16];
    memset(data, 0xee, 3);
    for (int i = 0; i < 8; i++) {
        put_u16(data + 3 + 2 * i, (uint16_t)(i * 1000), 1);
    }
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN];
    write_file(raw, "tail.raw", data, sizeof data, NULL, 0);
    write_nhdr(hdr, "tail.nhdr",
               "type: uint16\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw\n"
               "byte skip: -1\ndata file: tail.raw\n");
    ivr_volume_info info;
    read_ok(hdr, &info);
    assert_int_equal(info.data_offset, 3);
    uint16_t got[8];
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    for (int i = 0; i < 8; i++) {
        assert_int_equal(got[i], i * 1000);
    }
}

static void test_line_skip(void **state) {
    (void)state;
    const char text[] = "some other header\nsecond line\n";
    unsigned char data[1 + 8] = {0xff, 1, 2, 3, 4, 5, 6, 7, 8};
    char hdr[IVR_PATH_LEN], raw[IVR_PATH_LEN];
    write_file(raw, "lines.raw", text, strlen(text), data, sizeof data);
    write_nhdr(hdr, "lines.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nline skip: 2\n"
               "byte skip: 1\ndata file: lines.raw\n");
    ivr_volume_info info;
    read_ok(hdr, &info);
    assert_int_equal(info.data_offset, (long long)strlen(text) + 1);
    unsigned char got[8];
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    assert_memory_equal(got, data + 1, 8);
}

static void test_spacings(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "spacings.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.5 2 NaN\nencoding: raw\n",
               data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    assert_true(info.spacing[0] == 0.5 && info.spacing[1] == 2.0 && info.spacing[2] == 1.0);
    assert_true(info.origin[0] == 0.0 && info.origin[1] == 0.0 && info.origin[2] == 0.0);
    /* Every axis's own spacing, z included (NaN above reads as 1 by rule, so
     * it cannot show a reader that ignores z). */
    write_nrrd(path, "spacings-z.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.75 1.5 3.25\nencoding: raw\n",
               data, sizeof data);
    read_ok(path, &info);
    assert_true(info.spacing[0] == 0.75 && info.spacing[1] == 1.5 && info.spacing[2] == 3.25);
}

/* The command line's request (volume_read_header_as): --spacing and --origin
 * replace the header's, each alone too, and the source note says so;
 * --volume on a NRRD is refused, naming the file. */
static void test_request(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "request.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.75 1.5 3.25\nencoding: raw\n",
               data, sizeof data);
    ivr_volume_info info;
    ivr_err err = {0};
    volume_request req = {.has_spacing = 1, .spacing = {0.5, 1, 2}};
    assert_int_equal(volume_read_header_as(path, &req, &info, &err), 0);
    assert_true(info.spacing[0] == 0.5 && info.spacing[1] == 1 && info.spacing[2] == 2);
    assert_true(info.origin[0] == 0 && info.origin[1] == 0 && info.origin[2] == 0);
    assert_non_null(strstr(info.source_note, "; spacing from the command line"));
    req = (volume_request){.has_origin = 1, .origin = {-3, 1, 2.5}};
    assert_int_equal(volume_read_header_as(path, &req, &info, &err), 0);
    assert_true(info.spacing[0] == 0.75 && info.spacing[1] == 1.5 && info.spacing[2] == 3.25);
    assert_true(info.origin[0] == -3 && info.origin[1] == 1 && info.origin[2] == 2.5);
    assert_int_equal(volume_read_header_as(path, NULL, &info, &err), 0);
    assert_true(info.spacing[0] == 0.75 && info.origin[0] == 0);
    assert_null(strstr(info.source_note, "command line"));
    req = (volume_request){.has_volume = 1, .volume = 1};
    assert_int_equal(volume_read_header_as(path, &req, &info, &err), -1);
    if (!strstr(err.msg, path) || !strstr(err.msg, "--volume 1: ") ||
        !strstr(err.msg, "is NRRD, one volume"))
        fail_msg("--volume on a NRRD: %s", err.msg);
}

static void test_space_directions(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "space.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace: right-anterior-superior\n"
               "space directions: (0.5,0,0) (0,2,0) (0,0,3)\nspace origin: (1,-2,3.5)\n"
               "encoding: raw\n",
               data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    assert_true(info.spacing[0] == 0.5 && info.spacing[1] == 2.0 && info.spacing[2] == 3.0);
    assert_true(info.origin[0] == 1.0 && info.origin[1] == -2.0 && info.origin[2] == 3.5);
    /* RAS names the anatomy: anterior +y, superior +z. */
    assert_true(info.anterior[0] == 0 && info.anterior[1] == 1 && info.anterior[2] == 0);
    assert_true(info.superior[0] == 0 && info.superior[1] == 0 && info.superior[2] == 1);
    write_nrrd(path, "lps.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace: left-posterior-superior\n"
               "space directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    read_ok(path, &info);
    assert_true(info.anterior[1] == -1 && info.superior[2] == 1);

    /* A rounding-sized off-axis component is still axis-aligned. */
    write_nrrd(path, "space_noorigin.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
               "space directions: (1.25,0,0) (1e-12,0.75,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    read_ok(path, &info);
    assert_true(fabs(info.spacing[0] - 1.25) < 1e-12 && fabs(info.spacing[1] - 0.75) < 1e-12);
    assert_true(info.origin[0] == 0.0 && info.origin[1] == 0.0 && info.origin[2] == 0.0);
    /* A space without anatomy leaves the default camera frame. */
    assert_true(info.anterior[1] == 0 && info.superior[2] == 0);
}

/* Interior boxes, and boxes whose rows or planes are whole (read as one run). */
static void test_read_boxes(void **state) {
    (void)state;
    enum { NX = 6, NY = 5, NZ = 4 };
    unsigned char raw[NX * NY * NZ * 2];
    for (int z = 0; z < NZ; z++)
        for (int y = 0; y < NY; y++)
            for (int x = 0; x < NX; x++)
                put_u16(raw + 2 * ((z * NY + y) * NX + x), (uint16_t)pattern(x, y, z), 0);
    char path[IVR_PATH_LEN];
    write_nrrd(path, "boxes.nrrd",
               "type: uint16\ndimension: 3\nsizes: 6 5 4\nendian: little\nencoding: raw\n", raw,
               sizeof raw);
    ivr_volume_info info;
    read_ok(path, &info);
    const ivr_box3i boxes[] = {{{1, 2, 1}, {4, 4, 3}},
                               {{0, 1, 1}, {NX, 3, 3}},
                               {{0, 0, 1}, {NX, NY, 3}},
                               {{5, 4, 3}, {6, 5, 4}},
                               {{0, 0, 0}, {NX, NY, NZ}}};
    for (size_t b = 0; b < sizeof boxes / sizeof boxes[0]; b++) {
        const ivr_box3i *box = &boxes[b];
        uint16_t got[NX * NY * NZ];
        ivr_err err;
        assert_int_equal(volume_read_box(&info, box, got, &err), 0);
        size_t i = 0;
        for (int z = box->lo[2]; z < box->hi[2]; z++)
            for (int y = box->lo[1]; y < box->hi[1]; y++)
                for (int x = box->lo[0]; x < box->hi[0]; x++)
                    assert_int_equal(got[i++], pattern(x, y, z));
        assert_int_equal(i, box_voxels(box));
    }
}

/* int16 goes through a bounded bounce buffer: a box bigger than it still
 * converts every voxel. */
static void test_read_large_i16(void **state) {
    (void)state;
    enum { NX = 256, NY = 128, NZ = 72 }; /* 2.4 M voxels, more than one chunk */
    size_t n = (size_t)NX * NY * NZ;
    unsigned char *raw = malloc(2 * n);
    float *got = malloc(4 * n);
    assert_non_null(raw);
    assert_non_null(got);
    for (size_t i = 0; i < n; i++) {
        put_u16(raw + 2 * i, (uint16_t)(int16_t)((int)(i % 65536) - 32768), 1);
    }
    char path[IVR_PATH_LEN];
    write_nrrd(path, "large.nrrd",
               "type: int16\ndimension: 3\nsizes: 256 128 72\nendian: big\nencoding: raw\n", raw,
               2 * n);
    ivr_volume_info info;
    read_ok(path, &info);
    ivr_box3i box = {{0, 0, 0}, {NX, NY, NZ}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &box, got, &err), 0);
    for (size_t i = 0; i < n; i++) {
        if (got[i] != (float)((int)(i % 65536) - 32768)) {
            fail_msg("voxel %zu: %g", i, (double)got[i]);
        }
    }
    free(raw);
    free(got);
}

static void test_read_box_outside(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "outside.nrrd", "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n",
               data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    unsigned char got[27];
    const ivr_box3i bad[] = {
        {{0, 0, 0}, {3, 2, 2}}, {{-1, 0, 0}, {1, 1, 1}}, {{1, 0, 0}, {0, 1, 1}}};
    for (size_t b = 0; b < sizeof bad / sizeof bad[0]; b++) {
        ivr_err err = {0};
        assert_int_equal(volume_read_box(&info, &bad[b], got, &err), -1);
        assert_non_null(strstr(err.msg, "outside"));
        assert_non_null(strstr(err.msg, path));
    }
    ivr_box3i empty = {{1, 1, 1}, {1, 2, 2}};
    ivr_err err;
    assert_int_equal(volume_read_box(&info, &empty, got, &err), 0);
}

/* The file shrank between the header check and the read. */
static void test_read_box_short_file(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "shrinks.nrrd", "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n",
               data, sizeof data);
    ivr_volume_info info;
    read_ok(path, &info);
    assert_int_equal(truncate(path, info.data_offset + 4), 0);
    unsigned char got[8];
    ivr_box3i box = {{0, 0, 0}, {2, 2, 2}};
    ivr_err err = {0};
    assert_int_equal(volume_read_box(&info, &box, got, &err), -1);
    assert_non_null(strstr(err.msg, "short read"));
}

/* ---- bad headers -------------------------------------------------------- */

static void test_missing_file(void **state) {
    (void)state;
    char path[IVR_PATH_LEN];
    tmp_path(path, "does-not-exist.nrrd");
    expect_refused(path, "cannot open");
}

static void test_wrong_magic(void **state) {
    (void)state;
    char path[IVR_PATH_LEN];
    const char text[] = "P5\n2 2\n255\nabcd";
    write_file(path, "image.nrrd", text, strlen(text), NULL, 0);
    expect_refused(path, "magic");
    write_file(path, "empty.nrrd", "", 0, NULL, 0);
    expect_refused(path, "magic");
}

static void test_wrong_dimension(void **state) {
    (void)state;
    unsigned char data[16] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "2d.nrrd", "type: uint8\ndimension: 2\nsizes: 4 4\nencoding: raw\n", data,
               sizeof data);
    expect_refused(path, "dimension");
    write_nrrd(path, "4d.nrrd", "type: uint8\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\n", data,
               sizeof data);
    expect_refused(path, "dimension");
}

static void test_compressed_and_text_encodings(void **state) {
    (void)state;
    const char *encodings[] = {"gzip", "bzip2", "ascii", "hex"};
    for (size_t i = 0; i < sizeof encodings / sizeof encodings[0]; i++) {
        char fields[256], name[64], path[IVR_PATH_LEN];
        snprintf(fields, sizeof fields, "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: %s\n",
                 encodings[i]);
        snprintf(name, sizeof name, "enc_%s.nrrd", encodings[i]);
        write_nrrd(path, name, fields, "1 2 3 4 5 6 7 8\n", 16);
        expect_refused(path, encodings[i]);
        expect_refused(path, "ivr-convert");
    }
}

static void test_oblique_directions(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "oblique.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
               "space directions: (0.7071,0.7071,0) (-0.7071,0.7071,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "oblique");
    write_nrrd(path, "degenerate.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
               "space directions: (1,0,0) (2,0,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "oblique");
}

static void test_flipped_or_permuted(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "flipped.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace: left-posterior-superior\n"
               "space directions: (1,0,0) (0,-1,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "flipped");
    expect_fix_command(path, "");
    write_nrrd(path, "permuted.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
               "space directions: (0,1,0) (1,0,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "permuted");
    expect_fix_command(path, "");
    write_nrrd(path, "negspacing.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 1 -1 1\nencoding: raw\n", data,
               sizeof data);
    expect_refused(path, "negative spacing");
    expect_fix_command(path, "");
    write_nrrd(path, "zerospacing.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 1 0 1\nencoding: raw\n", data,
               sizeof data);
    expect_refused(path, "spacing");
    write_nrrd(path, "oblique2.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
               "space directions: (0.7071,0.7071,0) (-0.7071,0.7071,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_fix_command(path, " --oblique resample");
}

/* A left-handed space would render mirrored in ivr's right-handed world. */
static void test_left_handed_space(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "las.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace: left-anterior-superior\n"
               "space directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "left-handed");
    expect_fix_command(path, "");
    write_nrrd(path, "lh.nrrd",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nspace: 3D-left-handed\n"
               "space directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "left-handed");
}

/* A path with a blank and a quote is quoted in the command, so that a
 * shell runs it as printed. */
static void test_fix_command_quotes_the_path(void **state) {
    (void)state;
    unsigned char data[8] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "it's gz.nrrd", "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n",
               data, sizeof data);
    char want[3 * IVR_PATH_LEN];
    snprintf(want, sizeof want, "`ivr-convert '%s/it'\\''s gz.nrrd' '%s/it'\\''s gz-ivr.nrrd'`",
             tmp_dir, tmp_dir);
    ivr_volume_info info;
    ivr_err err = {0};
    assert_int_equal(volume_read_header(path, &info, &err), -1);
    if (!strstr(err.msg, want)) {
        fail_msg("message lacks %s: %s", want, err.msg);
    }
}

static void test_unsupported_types(void **state) {
    (void)state;
    const char *types[] = {"int32", "double", "int8", "uint32"};
    unsigned char data[64] = {0};
    for (size_t i = 0; i < sizeof types / sizeof types[0]; i++) {
        char fields[256], name[64], path[IVR_PATH_LEN];
        snprintf(fields, sizeof fields,
                 "type: %s\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n", types[i]);
        snprintf(name, sizeof name, "type_%s.nrrd", types[i]);
        write_nrrd(path, name, fields, data, sizeof data);
        expect_refused(path, "type");
    }
}

static void test_missing_endian(void **state) {
    (void)state;
    unsigned char data[16] = {0};
    char path[IVR_PATH_LEN];
    write_nrrd(path, "noendian.nrrd", "type: uint16\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n",
               data, sizeof data);
    expect_refused(path, "endian");
}

static void test_truncated(void **state) {
    (void)state;
    unsigned char data[16] = {0};
    char path[IVR_PATH_LEN], raw[IVR_PATH_LEN];
    write_nrrd(path, "short.nrrd",
               "type: uint16\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n", data,
               15);
    expect_refused(path, "truncated");
    expect_refused(path, "header says 16 bytes");

    write_file(raw, "short.raw", data, 7, NULL, 0);
    write_nhdr(path, "short.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: short.raw\n");
    expect_refused(path, "truncated");
    expect_refused(path, raw);

    write_nhdr(path, "shorttail.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nbyte skip: -1\n"
               "data file: short.raw\n");
    expect_refused(path, "truncated");

    write_nhdr(path, "skippast.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nbyte skip: 100\n"
               "data file: short.raw\n");
    expect_refused(path, "truncated");
}

static void test_stdin_data_file(void **state) {
    (void)state;
    char path[IVR_PATH_LEN];
    write_nhdr(path, "stdin.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: -\n");
    expect_refused(path, "standard input");
}

static void test_missing_data_file(void **state) {
    (void)state;
    char path[IVR_PATH_LEN];
    write_nhdr(path, "nodata.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: gone.raw\n");
    expect_refused(path, "gone.raw");
}

static void test_multiple_data_files(void **state) {
    (void)state;
    unsigned char data[4] = {0};
    char path[IVR_PATH_LEN], raw[IVR_PATH_LEN];
    write_file(raw, "slice1.raw", data, 4, NULL, 0);
    write_file(raw, "slice2.raw", data, 4, NULL, 0);
    write_nhdr(path, "slices.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
               "data file: slice%d.raw 1 2 1\n");
    expect_refused(path, "multiple data files");
    write_nhdr(path, "list.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
               "data file: LIST\nslice1.raw\nslice2.raw\n");
    expect_refused(path, "multiple data files");
    /* Fuzz regression: Teem read past its line buffer when the last name of a
     * list had no newline; the list is refused before Teem sees it. */
    write_nhdr(path, "list-unterminated.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
               "data file: LIST\nslice1-with-a-long-name.raw");
    expect_refused(path, "multiple data files");
}

static void test_bad_sizes(void **state) {
    (void)state;
    char path[IVR_PATH_LEN];
    write_nhdr(path, "overflow.nhdr",
               "type: uint8\ndimension: 3\nsizes: 4294967296 4294967296 4294967296\n"
               "encoding: raw\ndata file: overflow.raw\n");
    expect_refused(path, "too large");
    /* Fits size_t, but not ivr's int dims (Teem opens the data file first). */
    char raw[IVR_PATH_LEN];
    write_file(raw, "wide.raw", "", 0, NULL, 0);
    write_nhdr(path, "wide.nhdr",
               "type: uint8\ndimension: 3\nsizes: 3000000000 1 1\nencoding: raw\n"
               "data file: wide.raw\n");
    expect_refused(path, "out of range");
    /* Fits size_t as voxels, not as bytes of float. */
    write_file(raw, "bytes.raw", "", 0, NULL, 0);
    write_nhdr(path, "bytes.nhdr",
               "type: float\ndimension: 3\nsizes: 2147483647 2147483647 2\nendian: little\n"
               "encoding: raw\ndata file: bytes.raw\n");
    expect_refused(path, "too large");
    write_nhdr(path, "zero.nhdr",
               "type: uint8\ndimension: 3\nsizes: 2 0 2\nencoding: raw\ndata file: zero.raw\n");
    expect_refused(path, "size");
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_type_helpers),
        cmocka_unit_test(test_box_voxels),
        cmocka_unit_test(test_voxels_to_memory),
        cmocka_unit_test(test_attached_u8),
        cmocka_unit_test(test_big_endian_u16),
        cmocka_unit_test(test_little_endian_i16),
        cmocka_unit_test(test_float32_both_endians),
        cmocka_unit_test(test_detached_relative),
        cmocka_unit_test(test_detached_in_cwd),
        cmocka_unit_test(test_detached_absolute),
        cmocka_unit_test(test_byte_skip_detached),
        cmocka_unit_test(test_byte_skip_attached),
        cmocka_unit_test(test_byte_skip_from_end),
        cmocka_unit_test(test_line_skip),
        cmocka_unit_test(test_spacings),
        cmocka_unit_test(test_space_directions),
        cmocka_unit_test(test_request),
        cmocka_unit_test(test_read_boxes),
        cmocka_unit_test(test_read_large_i16),
        cmocka_unit_test(test_read_box_outside),
        cmocka_unit_test(test_read_box_short_file),
        cmocka_unit_test(test_missing_file),
        cmocka_unit_test(test_wrong_magic),
        cmocka_unit_test(test_wrong_dimension),
        cmocka_unit_test(test_compressed_and_text_encodings),
        cmocka_unit_test(test_oblique_directions),
        cmocka_unit_test(test_flipped_or_permuted),
        cmocka_unit_test(test_left_handed_space),
        cmocka_unit_test(test_fix_command_quotes_the_path),
        cmocka_unit_test(test_unsupported_types),
        cmocka_unit_test(test_missing_endian),
        cmocka_unit_test(test_truncated),
        cmocka_unit_test(test_stdin_data_file),
        cmocka_unit_test(test_missing_data_file),
        cmocka_unit_test(test_multiple_data_files),
        cmocka_unit_test(test_bad_sizes),
    };
    return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
