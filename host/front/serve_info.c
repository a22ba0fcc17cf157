/* GET /info of --serve (docs/design.md: Serving): what the page needs to
 * know of the volume, the ranks and the limits, as one JSON document made
 * at start, with a cheap histogram for the transfer-function editor. Of the
 * server's shared state (serve_internal.h) it makes info_json, once, in
 * serve_start. */
#include <cjson/cJSON.h>
#include <stdlib.h>
#include <string.h>

#include "front/serve_internal.h"

int serve_histogram(const ivr_volume_info *v, double lo, double hi, double *bins, ivr_err *err) {
    memset(bins, 0, SERVE_HISTOGRAM_BINS * sizeof *bins);
    ivr_voxel_type t = voxel_memory_type(v->type);
    size_t plane = (size_t)v->dims[0] * v->dims[1];
    void *buf = malloc(plane * voxel_type_size(t));
    if (!buf)
        return ivr_fail(err, "--serve: out of memory for the histogram");
    int planes = v->dims[2] < 32 ? v->dims[2] : 32;
    double scale = hi > lo ? SERVE_HISTOGRAM_BINS / (hi - lo) : 0;
    for (int k = 0; k < planes; k++) {
        int z = (int)((long long)k * v->dims[2] / planes);
        ivr_box3i box = {{0, 0, z}, {v->dims[0], v->dims[1], z + 1}};
        if (volume_read_box(v, &box, buf, err)) {
            free(buf);
            return -1;
        }
        for (size_t i = 0; i < plane; i++) {
            double x = t == IVR_U8    ? ((unsigned char *)buf)[i]
                       : t == IVR_U16 ? ((uint16_t *)buf)[i]
                                      : ((float *)buf)[i];
            if (!(x >= lo && x <= hi))
                continue;
            int b = (int)((x - lo) * scale);
            bins[b < SERVE_HISTOGRAM_BINS ? b : SERVE_HISTOGRAM_BINS - 1] += 1;
        }
    }
    free(buf);
    return 0;
}

static cJSON *serve_points_json(const serve_frame *f) {
    cJSON *points = cJSON_CreateArray();
    for (int p = 0; p < f->points; p++)
        cJSON_AddItemToArray(points, cJSON_CreateDoubleArray(f->tf[p], 5));
    return points;
}

static cJSON *serve_frame_json(const serve_frame *f) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "azimuth", f->azimuth);
    cJSON_AddNumberToObject(o, "elevation", f->elevation);
    cJSON_AddNumberToObject(o, "zoom", f->zoom);
    if (f->has_center)
        cJSON_AddItemToObject(o, "center", cJSON_CreateDoubleArray(f->center, 3));
    else
        cJSON_AddNullToObject(o, "center");
    cJSON_AddNumberToObject(o, "width", f->width);
    cJSON_AddNumberToObject(o, "height", f->height);
    cJSON_AddNumberToObject(o, "step", f->step);
    cJSON_AddBoolToObject(o, "shade", f->shade);
    cJSON_AddBoolToObject(o, "tint", f->tint);
    const char *by[] = {"rank", "group", "member"};
    cJSON_AddStringToObject(o, "tint_by", by[f->tint_by >= 0 && f->tint_by < 3 ? f->tint_by : 0]);
    cJSON_AddNumberToObject(o, "time", f->time);
    cJSON_AddItemToObject(o, "points", serve_points_json(f));
    return o;
}

static cJSON *serve_presets_json(double lo, double hi, const tf_auto_spec *autos) {
    cJSON *presets = cJSON_CreateObject();
    static tf_function tf; /* large; built once at start */
    serve_frame f;
    for (const char *const *p = tf_preset_names(); *p; p++) {
        if (tf_preset_with(*p, lo, hi, autos, &tf, NULL) || tf.count > SERVE_MAX_POINTS)
            continue;
        f.points = tf.count;
        for (int i = 0; i < tf.count; i++) {
            f.tf[i][0] = tf.points[i].value;
            memcpy(&f.tf[i][1], tf.points[i].rgba, sizeof tf.points[i].rgba);
        }
        cJSON_AddItemToObject(presets, *p, serve_points_json(&f));
    }
    return presets;
}

static char *serve_info_json(const serve_info *info, const double *bins) {
    cJSON *o = cJSON_CreateObject();
    const ivr_volume_info *v = info->volume;
    cJSON_AddItemToObject(o, "dims", cJSON_CreateIntArray(v->dims, 3));
    cJSON_AddItemToObject(o, "spacing", cJSON_CreateDoubleArray(v->spacing, 3));
    cJSON_AddStringToObject(o, "type", voxel_type_name(v->type));
    double range[2] = {info->range_lo, info->range_hi}, data[2] = {info->data_min, info->data_max};
    cJSON_AddItemToObject(o, "range", cJSON_CreateDoubleArray(range, 2));
    cJSON_AddItemToObject(o, "data_range", cJSON_CreateDoubleArray(data, 2));
    cJSON_AddItemToObject(o, "histogram", cJSON_CreateDoubleArray(bins, SERVE_HISTOGRAM_BINS));
    cJSON_AddItemToObject(o, "presets",
                          serve_presets_json(info->range_lo, info->range_hi, &info->autos));
    cJSON_AddItemToObject(o, "initial", serve_frame_json(&info->initial));
    cJSON_AddNumberToObject(o, "ranks", info->ranks);
    cJSON_AddNumberToObject(o, "groups", info->groups);
    cJSON_AddNumberToObject(o, "members", info->members);
    cJSON *palette = cJSON_AddArrayToObject(o, "tint_palette");
    for (int k = 0; k < SERVE_TINT_COLOURS; k++) {
        unsigned char c[3];
        serve_tint_colour(k, c);
        int rgb[3] = {c[0], c[1], c[2]};
        cJSON_AddItemToArray(palette, cJSON_CreateIntArray(rgb, 3));
    }
    cJSON_AddStringToObject(o, "device", info->device ? info->device : "");
    cJSON_AddNumberToObject(o, "max_side", SERVE_MAX_SIDE);
    cJSON_AddNumberToObject(o, "max_points", SERVE_MAX_POINTS);
    cJSON *limits = cJSON_AddObjectToObject(o, "limits");
    cJSON_AddNumberToObject(limits, "max_samples", info->max_samples);
    cJSON_AddNumberToObject(limits, "mem_limit", info->mem_limit);
    cJSON_AddNumberToObject(limits, "diagonal", info->diagonal);
    cJSON *world = cJSON_AddObjectToObject(o, "world");
    cJSON_AddItemToObject(world, "lo", cJSON_CreateDoubleArray(info->world_lo, 3));
    cJSON_AddItemToObject(world, "hi", cJSON_CreateDoubleArray(info->world_hi, 3));
    cJSON_AddNumberToObject(o, "steps", info->steps > 0 ? info->steps : 1);
    cJSON *numbers = cJSON_AddArrayToObject(o, "step_numbers");
    for (int k = 0; info->step_numbers && k < info->steps; k++)
        cJSON_AddItemToArray(numbers, cJSON_CreateNumber((double)info->step_numbers[k]));
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}

int serve_info_document(const serve_info *info, char **json, ivr_err *err) {
    *json = NULL;
    double *bins = calloc(SERVE_HISTOGRAM_BINS, sizeof *bins);
    if (!bins)
        return ivr_fail(err, "--serve: out of memory");
    int rc = serve_histogram(info->volume, info->data_min, info->data_max, bins, err);
    if (rc == 0 && !(*json = serve_info_json(info, bins)))
        rc = ivr_fail(err, "--serve: out of memory");
    free(bins);
    return rc;
}
