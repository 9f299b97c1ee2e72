/*
 * fuzz_heightmap16.c — the 16-bit heightmap read-back (output/heightmap16.c,
 * tm_heightmap16_read: the JSON sidecar with cJSON, the 16-bit PNG with OpenCV). The CLI
 * only writes these files (`terramc road --png16`); the reader is public API
 * (include/terramc/output.h) for programs that load a written heightmap.
 *
 * Input: the sidecar's JSON text followed by the PNG's bytes, which start at the first PNG
 * signature (89 50 4E 47 0D 0A 1A 0A); without a signature the whole input is the sidecar
 * and the PNG is empty. Written as map.json and map.png.
 * Checks: a failure carries a message; a read heightmap has the sidecar's nx x ny and, written
 * back with tm_heightmap16_write and read again, the same grid with heights within half the
 * new quantisation step.
 */
#include "fuzzutil.h"

#include "terramc/output.h"
#include "terramc/terrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    return 0;
}

static size_t find_sig(const uint8_t *data, size_t size)
{
    for (size_t i = 0; i + sizeof png_sig <= size; i++)
        if (data[i] == png_sig[0] && memcmp(data + i, png_sig, sizeof png_sig) == 0)
            return i;
    return size;
}

static void roundtrip(const tm_grid *g)
{
    char path[4096];
    fz_path("back.png", path, sizeof path);
    tm_error err;
    tm_status s = tm_heightmap16_write(g, path, &err);
    fz_check_error(s, &err, "tm_heightmap16_write");
    if (s == TM_OK) {
        tm_heightmap16 *b = NULL;
        s = tm_heightmap16_read(path, &b, &err);
        if (s != TM_OK) {
            fprintf(stderr, "a heightmap read and written back is refused: %s\n", err.message);
            abort();
        }
        const tm_grid *h = tm_heightmap16_grid(b);
        double q = tm_heightmap16_scale(b);
        if (h->nx != g->nx || h->ny != g->ny) {
            fprintf(stderr, "round trip: %zu x %zu became %zu x %zu\n", g->nx, g->ny, h->nx,
                    h->ny);
            abort();
        }
        for (size_t i = 0; i < g->nx * g->ny; i++) {
            double tol = 0.5 * q * (1.0 + 1e-6) + 1e-12 * fabs(g->z[i]);
            if (!(fabs(h->z[i] - g->z[i]) <= tol)) {
                fprintf(stderr, "round trip: z[%zu] %.17g became %.17g (step %.17g)\n", i,
                        g->z[i], h->z[i], q);
                abort();
            }
        }
        tm_heightmap16_free(b);
    }
    fz_remove("back.png");
    fz_remove("back.json");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t at = find_sig(data, size);
    char png[4096];
    fz_write("map.json", data, at, NULL, 0);
    fz_write("map.png", data + at, size - at, png, sizeof png);
    tm_heightmap16 *hm = NULL;
    tm_error err;
    tm_status s = tm_heightmap16_read(png, &hm, &err);
    fz_check_error(s, &err, "tm_heightmap16_read");
    if ((s == TM_OK) != (hm != NULL)) {
        fprintf(stderr, "tm_heightmap16_read returned %d with %p\n", (int)s, (void *)hm);
        abort();
    }
    if (hm) {
        const tm_grid *g = tm_heightmap16_grid(hm);
        if (g->nx < 1 || g->ny < 1 || !g->z || !(tm_heightmap16_scale(hm) > 0.0)) {
            fprintf(stderr, "tm_heightmap16_read accepted %zu x %zu, step %g\n", g->nx, g->ny,
                    tm_heightmap16_scale(hm));
            abort();
        }
        int finite = 1;
        for (size_t i = 0; i < g->nx * g->ny && finite; i++)
            finite = isfinite(g->z[i]);
        if (finite)
            roundtrip(g);
    }
    tm_heightmap16_free(hm);
    fz_remove("map.json");
    fz_remove("map.png");
    return 0;
}
