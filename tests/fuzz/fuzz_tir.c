/*
 * fuzz_tir.c — the .tir tyre property file reader (vehicle/tir.c): tm_tir_read on the input
 * written as tyre.tir (what `[vehicle] tyre_file =` loads), the same text through
 * tm_tir_parse_string when it holds no NUL byte (both readers must agree on success or
 * failure), and, for a file that was accepted, the Magic Formula evaluated at a few loads,
 * slip and camber angles with its parameters (tm_mf_lateral).
 *
 * Input: the .tir file's bytes.
 */
#include "fuzzutil.h"

#include "terramc/tyre.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    return 0;
}

static void evaluate(const tm_tir *tir)
{
    tm_mf_params p;
    if (tm_tir_get_params(tir, &p) != TM_OK)
        fz_die("tm_tir_get_params failed on a read file");
    static const double fz[] = {0.0, 1000.0, 4000.0, 12000.0};
    static const double alpha[] = {-0.3, -0.02, 0.0, 0.05, 1.2};
    static const double gamma[] = {0.0, 0.05};
    for (size_t i = 0; i < sizeof fz / sizeof *fz; i++)
        for (size_t j = 0; j < sizeof alpha / sizeof *alpha; j++)
            for (size_t k = 0; k < sizeof gamma / sizeof *gamma; k++) {
                tm_mf_out out;
                (void)tm_mf_lateral(&p, fz[i] * (p.fnomin > 0 ? p.fnomin / 4000.0 : 1.0),
                                    alpha[j], gamma[k], &out);
            }
    (void)tm_tir_line_of(tir, "FNOMIN");
    (void)tm_tir_line_of(tir, "pdy1");
    (void)tm_tir_name(tir);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[4096];
    fz_write("tyre.tir", data, size, path, sizeof path);
    tm_tir *tir = NULL;
    tm_error err;
    tm_status s = tm_tir_read(path, &tir, &err);
    fz_check_error(s, &err, "tm_tir_read");
    if ((s == TM_OK) != (tir != NULL)) {
        fprintf(stderr, "tm_tir_read returned %d with tir %p\n", (int)s, (void *)tir);
        abort();
    }
    if (tir)
        evaluate(tir);
    if (!memchr(data, '\0', size)) {
        char *text = fz_strndup(data, size);
        tm_tir *t2 = NULL;
        tm_error e2;
        tm_status s2 = tm_tir_parse_string(text, path, &t2, &e2);
        fz_check_error(s2, &e2, "tm_tir_parse_string");
        /* a file limit (TM_ELIMIT: too large) applies to the file reader only */
        if ((s == TM_OK) != (s2 == TM_OK) && s != TM_ELIMIT) {
            fprintf(stderr, "tm_tir_read: %s '%s'; tm_tir_parse_string: %s '%s'\n",
                    tm_strerror(s), err.message, tm_strerror(s2), e2.message);
            abort();
        }
        tm_tir_free(t2);
        free(text);
    }
    tm_tir_free(tir);
    fz_remove("tyre.tir");
    return 0;
}
