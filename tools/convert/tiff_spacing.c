/* The voxel size a TIFF stack states, from the richest source it has:
 * OME-XML (the OME-TIFF of microscopes: <Pixels PhysicalSizeX="0.2"
 * PhysicalSizeXUnit="µm" ...>), ImageJ's description ("ImageJ=...\nunit=
 * micron\nspacing=2.0\n", with the pixels per unit in XResolution), the
 * resolution tags with a real unit (inch, centimetre), else 1. Lengths are
 * given in micrometres wherever the file names a unit. */
#include "tiff_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* TIFF ResolutionUnit values. */
#define TIFF_RES_INCH 2
#define TIFF_RES_CM 3

/* The text of attribute `name` ("name=\"value\"") in xml, into value. */
static int tiff_xml_attr(const char *xml, const char *name, char *value, size_t len) {
    size_t n = strlen(name);
    for (const char *p = strstr(xml, name); p; p = strstr(p + 1, name)) {
        int starts = p == xml || p[-1] == ' ' || p[-1] == '\t' || p[-1] == '\n' || p[-1] == '\r';
        const char *q = p + n;
        if (!starts || q[0] != '=' || (q[1] != '"' && q[1] != '\''))
            continue;
        const char *end = strchr(q + 2, q[1]);
        if (!end || (size_t)(end - (q + 2)) >= len)
            return -1;
        memcpy(value, q + 2, (size_t)(end - (q + 2)));
        value[end - (q + 2)] = '\0';
        return 0;
    }
    return -1;
}

/* Micrometres per `unit` (OME's UnitsLength symbols); 0 when unknown. */
static double tiff_unit_um(const char *unit) {
    static const struct {
        const char *symbol;
        double um;
    } units[] = {{"m", 1e6},    {"cm", 1e4},     {"mm", 1e3},    {"µm", 1},   {"um", 1},
                 {"micron", 1}, {"nm", 1e-3},    {"pm", 1e-6},   {"Å", 1e-4}, {"\xc5", 1e-4},
                 {"in", 25400}, {"inch", 25400}, {"microns", 1}, {"\xb5m", 1}};
    for (size_t i = 0; i < sizeof units / sizeof units[0]; i++)
        if (strcmp(unit, units[i].symbol) == 0)
            return units[i].um;
    return 0;
}

/* The <Pixels> element's text (from "<Pixels" on; OME-XML puts it once per
 * image, the first one is ours). */
static const char *tiff_ome_pixels(const char *description) {
    if (!description || !strstr(description, "<OME"))
        return NULL;
    const char *p = strstr(description, "<Pixels");
    if (!p) {
        p = strstr(description, ":Pixels "); /* a namespace prefix */
        if (p)
            p++;
    }
    return p;
}

/* PhysicalSizeX/Y/Z in micrometres; returns how many were there. */
static int tiff_ome_spacing(const char *pixels, double spacing[3]) {
    static const char *names[3] = {"PhysicalSizeX", "PhysicalSizeY", "PhysicalSizeZ"};
    int found = 0;
    const char *end = strchr(pixels, '>');
    size_t len = end ? (size_t)(end - pixels) : strlen(pixels);
    char *elem = malloc(len + 1);
    if (!elem)
        return 0;
    memcpy(elem, pixels, len);
    elem[len] = '\0';
    for (int a = 0; a < 3; a++) {
        char value[64], unit[32], unit_name[32];
        if (tiff_xml_attr(elem, names[a], value, sizeof value) != 0)
            continue;
        char *stop;
        double v = strtod(value, &stop);
        snprintf(unit_name, sizeof unit_name, "%sUnit", names[a]);
        double scale =
            tiff_xml_attr(elem, unit_name, unit, sizeof unit) == 0 ? tiff_unit_um(unit) : 1.0;
        if (stop == value || !(v > 0) || !isfinite(v * scale) || !(scale > 0))
            continue;
        spacing[a] = v * scale;
        found++;
    }
    free(elem);
    return found;
}

long tiff_ome_planes_per_z(const char *description) {
    const char *pixels = tiff_ome_pixels(description);
    if (!pixels)
        return 1;
    const char *end = strchr(pixels, '>');
    size_t len = end ? (size_t)(end - pixels) : strlen(pixels);
    char elem[4096], value[32];
    snprintf(elem, sizeof elem, "%.*s", (int)(len < sizeof elem ? len : sizeof elem - 1), pixels);
    long planes = 1;
    static const char *sizes[2] = {"SizeC", "SizeT"};
    for (int i = 0; i < 2; i++) {
        if (tiff_xml_attr(elem, sizes[i], value, sizeof value) != 0)
            continue;
        long n = strtol(value, NULL, 10);
        if (n > 1 && n < 1000000)
            planes *= n;
    }
    return planes;
}

/* "key=value" on a line of ImageJ's description, into value. */
static int tiff_imagej_key(const char *description, const char *key, char *value, size_t len) {
    size_t n = strlen(key);
    for (const char *p = description; p && *p; p = strchr(p, '\n'), p = p ? p + 1 : NULL) {
        if (strncmp(p, key, n) != 0 || p[n] != '=')
            continue;
        size_t v = strcspn(p + n + 1, "\r\n");
        snprintf(value, len, "%.*s", (int)(v < len ? v : len - 1), p + n + 1);
        return 0;
    }
    return -1;
}

/* ImageJ: pixels per `unit` in the resolution tags, z step `spacing`. */
static int tiff_imagej_spacing(const char *description, double xres, double yres,
                               double spacing[3]) {
    if (!description || strncmp(description, "ImageJ=", 7) != 0)
        return 0;
    char unit[32] = "", value[64];
    double scale = 1;
    if (tiff_imagej_key(description, "unit", unit, sizeof unit) == 0) {
        scale = tiff_unit_um(unit);
        if (!(scale > 0))
            return 0; /* "pixel" or a unit we do not know: no length */
    }
    if (!(xres > 0) || !(yres > 0))
        return 0;
    spacing[0] = scale / xres;
    spacing[1] = scale / yres;
    if (tiff_imagej_key(description, "spacing", value, sizeof value) == 0) {
        double z = strtod(value, NULL);
        if (z > 0 && isfinite(z * scale))
            spacing[2] = z * scale;
    }
    return isfinite(spacing[0]) && isfinite(spacing[1]);
}

void tiff_spacing(const char *description, double xres, double yres, int res_unit,
                  double spacing[3], char *source, size_t source_len) {
    spacing[0] = spacing[1] = spacing[2] = 1;
    const char *pixels = tiff_ome_pixels(description);
    int n = pixels ? tiff_ome_spacing(pixels, spacing) : 0;
    if (n > 0) {
        snprintf(source, source_len, "from the OME-XML PhysicalSize%s, in micrometres%s",
                 n == 3 ? "X/Y/Z" : " attributes", n == 3 ? "" : " (1 where missing)");
        return;
    }
    double keep[3] = {1, 1, 1};
    if (tiff_imagej_spacing(description, xres, yres, keep)) {
        memcpy(spacing, keep, sizeof keep);
        snprintf(source, source_len,
                 "from ImageJ's description and XResolution/YResolution, in micrometres");
        return;
    }
    double per = res_unit == TIFF_RES_INCH ? 25400 : res_unit == TIFF_RES_CM ? 10000 : 0;
    if (per > 0 && xres > 0 && yres > 0 && isfinite(per / xres) && isfinite(per / yres)) {
        spacing[0] = per / xres;
        spacing[1] = per / yres;
        snprintf(source, source_len,
                 "x, y from XResolution/YResolution, in micrometres; z unknown: 1 (give "
                 "--spacing)");
        return;
    }
    snprintf(source, source_len, "none in the file: 1,1,1 (give --spacing)");
}
