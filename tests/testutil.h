/*
 * testutil.h — shared helpers for the cmocka test programs.
 */
#ifndef TERRAMC_TESTUTIL_H
#define TERRAMC_TESTUTIL_H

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
#include <sys/wait.h>
#include <unistd.h>

/** assert |a - b| <= eps in double precision (cmocka 1.1's float assertion is single). */
#define assert_double_equal(a, b, eps)                                                    \
    do {                                                                                  \
        double tu_a_ = (a), tu_b_ = (b), tu_e_ = (eps);                                   \
        if (!(fabs(tu_a_ - tu_b_) <= tu_e_))                                              \
            fail_msg("%s = %.17g, expected %.17g within %.3g", #a, tu_a_, tu_b_, tu_e_); \
    } while (0)

/** Directory of the build under test (set by scripts/run-tests.sh; default "build"). */
static inline const char *tu_build(void)
{
    const char *b = getenv("TM_BUILD");
    return (b && *b) ? b : "build";
}

/** Fresh temporary directory, path written into buf. */
static inline void tu_tmpdir(char *buf, size_t len)
{
    snprintf(buf, len, "/tmp/terramc-test-XXXXXX");
    assert_non_null(mkdtemp(buf));
}

static inline int tu_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/** Run a shell command line; returns its exit status (or 128+signal). */
static inline int tu_system(const char *fmt, ...)
{
    char cmd[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    int rc = system(cmd);
    if (rc == -1)
        return -1;
    if (WIFEXITED(rc))
        return WEXITSTATUS(rc);
    return 128 + WTERMSIG(rc);
}

/** Read a whole file into a malloc'ed NUL-terminated string (NULL if unreadable). */
static inline char *tu_slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = malloc((size_t)n + 1);
    if (s && fread(s, 1, (size_t)n, f) != (size_t)n) {
        free(s);
        s = NULL;
    }
    if (s)
        s[n] = '\0';
    fclose(f);
    return s;
}

/* ------------------------------------------------------------------ command-line fixture */

/** Fresh directory in dir and the path of the terramc under test in bin (fails if unbuilt). */
static inline void tu_cli_open(char *dir, size_t dlen, char *bin, size_t blen)
{
    tu_tmpdir(dir, dlen);
    snprintf(bin, blen, "%s/terramc", tu_build());
    if (!tu_exists(bin))
        fail_msg("%s not built", bin);
}

/** Remove the fixture directory. */
static inline void tu_cli_close(const char *dir)
{
    tu_system("rm -rf '%s'", dir);
}

/** Run `bin args`; stdout and stderr go to dir/out.txt and dir/err.txt. The exit status. */
static inline int tu_cli_run(const char *bin, const char *dir, const char *args)
{
    return tu_system("%s %s >'%s/out.txt' 2>'%s/err.txt'", bin, args, dir, dir);
}

/** dir/name read whole (NULL if unreadable). */
static inline char *tu_slurp_in(const char *dir, const char *name)
{
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return tu_slurp(p);
}

/** DIR/summary.json, DIR given printf-style, without the lines that describe the run
 *  ("wall_s", "threads", "ranks"), malloc'ed; fails the test when the file is missing. */
static inline char *tu_summary_core(const char *fmt, ...)
{
    char dir[900];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(dir, sizeof dir, fmt, ap);
    va_end(ap);
    char *s = tu_slurp_in(dir, "summary.json");
    if (!s)
        fail_msg("%s/summary.json missing", dir);
    char *out = malloc(strlen(s) + 1), *w = out;
    for (char *line = s; *line;) {
        char *nl = strchr(line, '\n');
        size_t n = nl ? (size_t)(nl - line + 1) : strlen(line);
        if (!(strstr(line, "\"wall_s\"") && strstr(line, "\"wall_s\"") < line + n) &&
            !(strstr(line, "\"threads\"") && strstr(line, "\"threads\"") < line + n) &&
            !(strstr(line, "\"ranks\"") && strstr(line, "\"ranks\"") < line + n)) {
            memcpy(w, line, n);
            w += n;
        }
        line += n;
    }
    *w = '\0';
    free(s);
    return out;
}

#endif
