/* The frame-parameter protocol of --serve (docs/design.md: Serving): the JSON
 * body of POST /frame becomes a serve_frame, refusing anything unexpected,
 * and the rank tint. Pure: no MPI, no HTTP. */
#include <cjson/cJSON.h>
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "front/serve.h"

/* A finite number field within [lo, hi] (lo_open: lo itself refused). */
static int take_number(const cJSON *item, double lo, double hi, int lo_open, double *out,
                       ivr_err *err) {
    if (!cJSON_IsNumber(item) || !isfinite(item->valuedouble))
        return ivr_fail(err, "\"%s\" must be a number", item->string);
    double v = item->valuedouble;
    if (v < lo || v > hi || (lo_open && v == lo))
        return ivr_fail(err, "\"%s\": %g is outside %s%g, %g]", item->string, v,
                        lo_open ? "(" : "[", lo, hi);
    *out = v;
    return 0;
}

static int take_int(const cJSON *item, int lo, int hi, int32_t *out, ivr_err *err) {
    double v;
    if (take_number(item, lo, hi, 0, &v, err))
        return -1;
    if (v != floor(v))
        return ivr_fail(err, "\"%s\" must be an integer", item->string);
    *out = (int32_t)v;
    return 0;
}

static int take_bool(const cJSON *item, int32_t *out, ivr_err *err) {
    if (!cJSON_IsBool(item))
        return ivr_fail(err, "\"%s\" must be true or false", item->string);
    *out = cJSON_IsTrue(item) ? 1 : 0;
    return 0;
}

/* [x, y, z] world units (as --center), or null for the volume's centre. */
static int take_center(const cJSON *item, serve_frame *f, ivr_err *err) {
    if (cJSON_IsNull(item)) {
        f->has_center = 0;
        memset(f->center, 0, sizeof f->center);
        return 0;
    }
    if (!cJSON_IsArray(item) || cJSON_GetArraySize(item) != 3)
        return ivr_fail(err, "\"center\" must be [x, y, z] (world units) or null");
    double c[3];
    int i = 0;
    for (const cJSON *x = item->child; x; x = x->next, i++)
        if (!cJSON_IsNumber(x) || !isfinite(x->valuedouble) || fabs(x->valuedouble) > 1e9)
            return ivr_fail(err, "\"center\"[%d] must be a number in [-1e9, 1e9]", i);
        else
            c[i] = x->valuedouble;
    memcpy(f->center, c, sizeof c);
    f->has_center = 1;
    return 0;
}

static void set_points(serve_frame *f, const tf_function *tf) {
    f->points = tf->count;
    for (int p = 0; p < tf->count; p++) {
        f->tf[p][0] = tf->points[p].value;
        for (int c = 0; c < 4; c++)
            f->tf[p][1 + c] = tf->points[p].rgba[c];
    }
}

/* A preset stretched over the value range, as --tf NAME does. */
static int take_preset(const cJSON *item, double lo, double hi, const tf_auto_spec *autos,
                       serve_frame *f, ivr_err *err) {
    if (!cJSON_IsString(item))
        return ivr_fail(err, "\"preset\" must be a name");
    int known = 0;
    for (const char *const *p = tf_preset_names(); *p; p++)
        known |= !strcmp(*p, item->valuestring);
    if (!known)
        return ivr_fail(err, "\"preset\": no preset named '%.64s'", item->valuestring);
    /* Large, and handler threads parse at once: one of its own each time. */
    tf_function *tf = malloc(sizeof *tf);
    if (!tf)
        return ivr_fail(err, "out of memory for the preset");
    int rc = tf_preset_with(item->valuestring, lo, hi, autos, tf, err);
    if (rc == 0 && tf->count > SERVE_MAX_POINTS)
        rc = ivr_fail(err, "preset '%s' has more than %d points", item->valuestring,
                      SERVE_MAX_POINTS);
    if (rc == 0)
        set_points(f, tf);
    free(tf);
    return rc;
}

/* [[value, r, g, b, a], ...]: ascending values, colours and opacities in
 * [0, 1], as a text transfer function (docs/design.md: Transfer functions). */
static int take_points(const cJSON *item, serve_frame *f, ivr_err *err) {
    int n = cJSON_IsArray(item) ? cJSON_GetArraySize(item) : -1;
    if (n < 1 || n > SERVE_MAX_POINTS)
        return ivr_fail(err, "\"points\" must be an array of 1 to %d points", SERVE_MAX_POINTS);
    int p = 0;
    for (const cJSON *point = item->child; point; point = point->next, p++) {
        if (!cJSON_IsArray(point) || cJSON_GetArraySize(point) != 5)
            return ivr_fail(err, "\"points\"[%d] must be [value, r, g, b, a]", p);
        int c = 0;
        for (const cJSON *x = point->child; x; x = x->next, c++) {
            double lo = c ? 0 : -1e30, hi = c ? 1 : 1e30;
            if (!cJSON_IsNumber(x) || !isfinite(x->valuedouble) || x->valuedouble < lo ||
                x->valuedouble > hi)
                return ivr_fail(err, "\"points\"[%d][%d] must be a number in [%g, %g]", p, c, lo,
                                hi);
            f->tf[p][c] = x->valuedouble;
        }
        if (p > 0 && !(f->tf[p][0] > f->tf[p - 1][0]))
            return ivr_fail(err, "\"points\": values must ascend (point %d)", p);
    }
    f->points = n;
    return 0;
}

/* "rank", "group" or "member": what the tint's colours stand for. */
static int take_tint_by(const cJSON *item, serve_frame *f, ivr_err *err) {
    const char *names[] = {"rank", "group", "member"};
    for (int i = 0; i < 3 && cJSON_IsString(item); i++)
        if (!strcmp(item->valuestring, names[i])) {
            f->tint_by = i;
            return 0;
        }
    return ivr_fail(err, "\"tint_by\" must be \"rank\", \"group\" or \"member\"");
}

static int take_format(const cJSON *item, serve_request *req, ivr_err *err) {
    if (cJSON_IsString(item) && !strcmp(item->valuestring, "png"))
        req->format = SERVE_PNG;
    else if (cJSON_IsString(item) && !strcmp(item->valuestring, "jpeg"))
        req->format = SERVE_JPEG;
    else
        return ivr_fail(err, "\"format\" must be \"png\" or \"jpeg\"");
    return 0;
}

/* One field of the body; unknown names are refused (a typo would otherwise
 * be ignored without a word). */
static int take_field(const cJSON *item, double lo, double hi, const tf_auto_spec *autos,
                      serve_request *req, ivr_err *err) {
    serve_frame *f = &req->frame;
    const char *k = item->string;
    if (!strcmp(k, "azimuth"))
        return take_number(item, -1e6, 1e6, 0, &f->azimuth, err);
    if (!strcmp(k, "elevation"))
        return take_number(item, -1e6, 1e6, 0, &f->elevation, err);
    if (!strcmp(k, "zoom"))
        return take_number(item, 1e-6, 1e6, 0, &f->zoom, err);
    if (!strcmp(k, "center"))
        return take_center(item, f, err);
    if (!strcmp(k, "width"))
        return take_int(item, 1, SERVE_MAX_SIDE, &f->width, err);
    if (!strcmp(k, "height"))
        return take_int(item, 1, SERVE_MAX_SIDE, &f->height, err);
    if (!strcmp(k, "step")) /* the bounds of --step */
        return take_number(item, 0, 1000, 1, &f->step, err);
    if (!strcmp(k, "shade"))
        return take_bool(item, &f->shade, err);
    if (!strcmp(k, "tint"))
        return take_bool(item, &f->tint, err);
    if (!strcmp(k, "tint_by"))
        return take_tint_by(item, f, err);
    if (!strcmp(k, "time")) /* the step count is the driver's check */
        return take_int(item, 0, 1000000, &f->time, err);
    if (!strcmp(k, "preset"))
        return take_preset(item, lo, hi, autos, f, err);
    if (!strcmp(k, "points"))
        return take_points(item, f, err);
    if (!strcmp(k, "format"))
        return take_format(item, req, err);
    if (!strcmp(k, "quality")) {
        int32_t q;
        if (take_int(item, 1, 100, &q, err))
            return -1;
        req->quality = q;
        return 0;
    }
    return ivr_fail(err, "unknown field \"%.64s\"", k);
}

int serve_parse_request(const char *body, size_t length, double range_lo, double range_hi,
                        const tf_auto_spec *autos, serve_request *req, ivr_err *err) {
    if (length > SERVE_MAX_BODY)
        return ivr_fail(err, "the body is larger than %d bytes", SERVE_MAX_BODY);
    cJSON *root = cJSON_ParseWithLength(body, length);
    if (!root)
        return ivr_fail(err, "the body is not JSON");
    int rc = 0;
    if (!cJSON_IsObject(root))
        rc = ivr_fail(err, "the body must be a JSON object");
    int preset = 0, points = 0;
    for (const cJSON *item = root->child; item && rc == 0; item = item->next) {
        preset += !strcmp(item->string, "preset");
        points += !strcmp(item->string, "points");
        rc = take_field(item, range_lo, range_hi, autos, req, err);
    }
    if (rc == 0 && (preset > 1 || points > 1 || (preset && points)))
        rc = ivr_fail(err, "give one \"preset\" or one \"points\"");
    cJSON_Delete(root);
    return rc;
}

/* ---- what a frame costs (docs/design.md: Serving) ---- */

double serve_frame_samples(const serve_frame *f, double diagonal) {
    return (double)f->width * (double)f->height * ceil(diagonal / f->step);
}

typedef struct {
    double diagonal, step, budget;
} serve_sample_fit;

static int serve_samples_fit(int w, int h, void *user) {
    const serve_sample_fit *s = user;
    serve_frame f = {.width = w, .height = h, .step = s->step};
    return serve_frame_samples(&f, s->diagonal) <= s->budget;
}

void serve_largest_fit(int width, int height, int (*fits)(int w, int h, void *user), void *user,
                       int *fit_w, int *fit_h) {
    double lo = 0, hi = 1;
    *fit_w = *fit_h = 0;
    for (int i = 0; i < 40; i++) {
        double t = i == 0 ? 1 : (lo + hi) / 2;
        int w = (int)floor(width * t), h = (int)floor(height * t);
        w = w > 0 ? w : 1, h = h > 0 ? h : 1;
        if (fits(w, h, user)) {
            if (w > *fit_w || h > *fit_h)
                *fit_w = w, *fit_h = h;
            lo = t;
            if (i == 0)
                return;
        } else {
            hi = t;
        }
    }
}

/* x rounded up to 3 significant digits: a step that is shown as it is used. */
static double serve_round_up(double x) {
    double unit = pow(10, floor(log10(x)) - 2);
    return ceil(x / unit * (1 - 1e-12)) * unit;
}

int serve_check_samples(const serve_frame *f, double diagonal, double budget, serve_refusal *why,
                        ivr_err *err) {
    double samples = serve_frame_samples(f, diagonal);
    if (samples <= budget)
        return 0;
    *why = (serve_refusal){.limit = "serve-max-samples"};
    double per_ray = floor(budget / ((double)f->width * f->height));
    if (per_ray >= 1) {
        double step = serve_round_up(diagonal / per_ray);
        serve_frame g = *f;
        g.step = step;
        why->step = serve_frame_samples(&g, diagonal) <= budget ? step : 0;
    }
    serve_sample_fit fit = {diagonal, f->step, budget};
    serve_largest_fit(f->width, f->height, serve_samples_fit, &fit, &why->width, &why->height);
    char at_size[96] = "no step fits this size", at_step[96] = "no size fits this step";
    if (why->step > 0)
        snprintf(at_size, sizeof at_size, "at %dx%d a step of at least %g fits", f->width,
                 f->height, why->step);
    if (why->width > 0)
        snprintf(at_step, sizeof at_step, "at step %g a size of up to %dx%d fits", f->step,
                 why->width, why->height);
    return ivr_fail(err,
                    "the frame could take %.4g samples (%dx%d rays of up to %.0f samples at "
                    "step %g), more than --serve-max-samples %.4g: %s; %s",
                    samples, f->width, f->height, ceil(diagonal / f->step), f->step, budget,
                    at_size, at_step);
}

/* ---- who may ask (docs/design.md: Serving) ---- */

/* "name[:port]" into name (lower case) and port (80 when absent); 0 when
 * it is not of that form. */
static int serve_split_host(const char *host, char *name, size_t size, int *port) {
    const char *colon = strrchr(host, ':');
    size_t n = colon ? (size_t)(colon - host) : strlen(host);
    if (n == 0 || n >= size)
        return 0;
    for (size_t i = 0; i < n; i++)
        name[i] = (char)tolower((unsigned char)host[i]);
    name[n] = 0;
    *port = 80;
    if (!colon)
        return 1;
    const char *p = colon + 1;
    long v = 0;
    if (!*p || strlen(p) > 5)
        return 0;
    for (; *p; p++) {
        if (!isdigit((unsigned char)*p))
            return 0;
        v = 10 * v + (*p - '0');
    }
    *port = (int)v;
    return 1;
}

static int serve_ipv4_literal(const char *s) {
    int parts = 0, digits = 0;
    for (; *s; s++) {
        if (isdigit((unsigned char)*s) && digits < 3) {
            digits++;
        } else if (*s == '.' && digits > 0 && parts < 3) {
            parts++, digits = 0;
        } else {
            return 0;
        }
    }
    return parts == 3 && digits > 0;
}

int serve_host_ok(const char *host, const char *bind, int port) {
    char name[256];
    int given;
    if (!host || !serve_split_host(host, name, sizeof name, &given) || given != port)
        return 0;
    int any = !strcmp(bind, "0.0.0.0"), loopback = !strncmp(bind, "127.", 4);
    if (!strcmp(name, bind))
        return 1;
    if (!strcmp(name, "localhost"))
        return any || loopback;
    return any && serve_ipv4_literal(name);
}

int serve_origin_ok(const char *origin, const char *host) {
    if (!origin)
        return 1;
    return !strncmp(origin, "http://", 7) && !strcasecmp(origin + 7, host);
}

int serve_json_type(const char *type) {
    const char *json = "application/json";
    size_t n = strlen(json);
    return type && !strncasecmp(type, json, n) &&
           (type[n] == 0 || type[n] == ';' || type[n] == ' ');
}

int serve_token_parse(const char *text, size_t length, const char *what, char *token,
                      ivr_err *err) {
    while (length > 0 && isspace((unsigned char)text[length - 1]))
        length--;
    while (length > 0 && isspace((unsigned char)*text))
        text++, length--;
    if (length < SERVE_TOKEN_MIN || length > SERVE_TOKEN_MAX)
        return ivr_fail(err, "%s: the token has %zu characters; give %d to %d", what, length,
                        SERVE_TOKEN_MIN, SERVE_TOKEN_MAX);
    for (size_t i = 0; i < length; i++) {
        unsigned char c = (unsigned char)text[i];
        if (!isalnum(c) && (c == 0 || !strchr("._~-", c)))
            return ivr_fail(err,
                            "%s: character %zu of the token is not one of A-Z a-z 0-9 . _ ~ - "
                            "(a token goes into the page's URL as it is)",
                            what, i + 1);
    }
    memcpy(token, text, length);
    token[length] = 0;
    return 0;
}

void serve_frame_tf(const serve_frame *f, tf_function *tf) {
    tf->count = f->points;
    for (int p = 0; p < f->points; p++) {
        tf->points[p].value = f->tf[p][0];
        for (int c = 0; c < 4; c++)
            tf->points[p].rgba[c] = f->tf[p][1 + c];
    }
}

/* Distinct colours for the first ranks; later ones repeat them. */
static const unsigned char serve_palette[8][3] = {
    {230, 25, 75},  {60, 180, 75},  {0, 130, 200},  {255, 225, 25},
    {145, 30, 180}, {70, 240, 240}, {245, 130, 48}, {240, 50, 230},
};

/* Each rank's tile is a rectangle of its local ID's compact image (the
 * part binary swap left it); its pixel (u, v) is screen pixel (stride u +
 * offset per axis; docs/design.md: Pixel interleaving). */
void serve_tint_colour(int k, unsigned char rgb[3]) {
    memcpy(rgb, serve_palette[k % SERVE_TINT_COLOURS], 3);
}

void serve_tint(serve_image *image, int by) {
    int members = image->members > 0 ? image->members : 1;
    for (int q = 0; q < image->ranks; q++) {
        const int *t = image->tiles + GATHER_HEADER_INTS * q;
        const ivr_pixel_lattice lat = image->lattice[t[0]];
        int k = by == SERVE_TINT_GROUP ? q / members : by == SERVE_TINT_MEMBER ? t[0] : q;
        const unsigned char *c = serve_palette[k % SERVE_TINT_COLOURS];
        for (int v = t[2]; v < t[4]; v++)
            for (int u = t[1]; u < t[3]; u++) {
                int x = lat.stride[0] * u + lat.offset[0], y = lat.stride[1] * v + lat.offset[1];
                if (x >= image->width || y >= image->height)
                    continue;
                unsigned char *p = image->rgb + 3 * ((size_t)y * image->width + x);
                for (int k = 0; k < 3; k++)
                    p[k] = (unsigned char)((p[k] + c[k] + 1) / 2);
            }
    }
}
