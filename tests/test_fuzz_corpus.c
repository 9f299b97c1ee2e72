/*
 * test_fuzz_corpus.c — every fuzz harness of tests/fuzz/ over its seed corpus, once, without
 * libFuzzer (issue #16: `make check` runs the harnesses, `make fuzz` fuzzes them;
 * tests/fuzz/README.md).
 *
 * The Makefile compiles each harness tests/fuzz/fuzz_NAME.c with its two entry points renamed
 * to fuzz_NAME_one / fuzz_NAME_init and passes the list of names as FUZZ_HARNESSES
 * (X(ini) X(csv) ...). One cmocka test per harness and corpus file
 * (tests/fuzz/corpus/NAME/FILE): the input is fed to the harness in a forked child, which
 * calls the harness's initialiser, then the harness, then exit(0) — so a crash, an abort (a
 * harness's own check), a sanitizer report (ASan build: LeakSanitizer runs at that exit) or a
 * hang (alarm after 60 s, 240 s under ASan) fails that one test and the others still run.
 * Also: every harness source has a non-empty corpus and is in the list, and every corpus
 * directory belongs to a harness.
 *
 * The children get TMPDIR set to a fresh directory that is removed at the end, so a crashed
 * child leaves nothing behind.
 */
#include "testutil.h"

#include <dirent.h>
#include <errno.h>
#include <signal.h>

#if defined(__SANITIZE_ADDRESS__)
#define FC_TIMEOUT 240
#else
#define FC_TIMEOUT 60
#endif

#ifndef FUZZ_HARNESSES
#error "FUZZ_HARNESSES is set by the Makefile: X(ini) X(csv) ..."
#endif

#define X(n)                                                   \
    int fuzz_##n##_one(const uint8_t *data, size_t size);      \
    int fuzz_##n##_init(int *argc, char ***argv);
FUZZ_HARNESSES
#undef X

typedef struct harness {
    const char *name;
    int (*one)(const uint8_t *, size_t);
    int (*init)(int *, char ***);
} harness;

static const harness harnesses[] = {
#define X(n) {#n, fuzz_##n##_one, fuzz_##n##_init},
    FUZZ_HARNESSES
#undef X
};
#define NHARNESS (sizeof harnesses / sizeof *harnesses)

typedef struct fcase {
    const harness *h;
    char path[2048];
    char name[512];
} fcase;

#ifndef TM_FUZZ_SRCDIR
#define TM_FUZZ_SRCDIR "."
#endif

/* The corpora of the source tree: $TM_SOURCE_DIR, else the tree the test was built in. */
static const char *corpus_root(void)
{
    const char *s = getenv("TM_SOURCE_DIR");
    static char buf[512];
    snprintf(buf, sizeof buf, "%s/tests/fuzz/corpus", s && *s ? s : TM_FUZZ_SRCDIR);
    return buf;
}

static int is_regular(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 && S_ISREG(sb.st_mode);
}

static void run_one(void **state)
{
    const fcase *c = *state;
    FILE *f = fopen(c->path, "rb");
    if (!f)
        fail_msg("cannot read %s: %s", c->path, strerror(errno));
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *buf = malloc(n > 0 ? (size_t)n : 1);
    assert_non_null(buf);
    size_t got = fread(buf, 1, (size_t)n, f);
    fclose(f);
    assert_int_equal(got, (size_t)n);
    fflush(NULL);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        alarm(FC_TIMEOUT);
        int argc = 1;
        char arg0[] = "test_fuzz_corpus", *argv0[] = {arg0, NULL}, **argv = argv0;
        if (c->h->init(&argc, &argv) != 0)
            _exit(90);
        int rc = c->h->one(buf, got);
        free(buf);
        /* libFuzzer: 0 = input done, -1 = input rejected from the corpus; nothing else */
        exit(rc == 0 || rc == -1 ? 0 : 91);
    }
    free(buf);
    int status;
    while (waitpid(pid, &status, 0) < 0)
        assert_int_equal(errno, EINTR);
    if (WIFSIGNALED(status))
        fail_msg("%s on %s: killed by signal %d%s", c->h->name, c->path, WTERMSIG(status),
                 WTERMSIG(status) == SIGALRM ? " (timed out)" : "");
    if (WEXITSTATUS(status) != 0)
        fail_msg("%s on %s: exit status %d (a sanitizer report or a harness check above)",
                 c->h->name, c->path, WEXITSTATUS(status));
}

/* Every harness source is in the list and every list entry has a source. */
static void harness_list(void **state)
{
    (void)state;
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/..", corpus_root());
    DIR *d = opendir(dir);
    if (!d)
        fail_msg("cannot open %s", dir);
    size_t sources = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (strncmp(e->d_name, "fuzz_", 5) != 0 || l < 8 || strcmp(e->d_name + l - 2, ".c"))
            continue;
        sources++;
        int found = 0;
        for (size_t i = 0; i < NHARNESS; i++)
            found |= strlen(harnesses[i].name) == l - 7 &&
                     strncmp(harnesses[i].name, e->d_name + 5, l - 7) == 0;
        if (!found)
            fail_msg("tests/fuzz/%s is not in the replay list", e->d_name);
    }
    closedir(d);
    assert_int_equal(sources, NHARNESS);
}

/* Every corpus directory belongs to a harness. */
static void corpus_dirs(void **state)
{
    (void)state;
    DIR *d = opendir(corpus_root());
    if (!d)
        fail_msg("cannot open %s", corpus_root());
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.')
            continue;
        int found = 0;
        for (size_t i = 0; i < NHARNESS; i++)
            found |= strcmp(harnesses[i].name, e->d_name) == 0;
        if (!found)
            fail_msg("tests/fuzz/corpus/%s belongs to no harness", e->d_name);
    }
    closedir(d);
}

/* Every harness has at least one corpus file (one without replays nothing). */
static size_t g_counts[NHARNESS];

static void corpora_present(void **state)
{
    (void)state;
    for (size_t i = 0; i < NHARNESS; i++)
        if (g_counts[i] == 0)
            fail_msg("tests/fuzz/corpus/%s/ holds no input", harnesses[i].name);
}

static int cmp_name(const void *a, const void *b)
{
    return strcmp(((const fcase *)a)->name, ((const fcase *)b)->name);
}

static char g_tmp[256];
static pid_t g_parent;

/* at the exit of the test program (a child's exit runs this too: it must not remove it) */
static void cleanup(void)
{
    if (g_tmp[0] && getpid() == g_parent)
        tu_system("rm -rf '%s'", g_tmp);
}

int main(void)
{
    snprintf(g_tmp, sizeof g_tmp, "/tmp/terramc-fuzzreplay-XXXXXX");
    if (!mkdtemp(g_tmp)) {
        perror("mkdtemp");
        return 1;
    }
    g_parent = getpid();
    atexit(cleanup);
    setenv("TMPDIR", g_tmp, 1);
    size_t cap = 64, n = 0;
    fcase *cases = malloc(cap * sizeof *cases);
    for (size_t i = 0; i < NHARNESS; i++) {
        char dir[1024];
        snprintf(dir, sizeof dir, "%.511s/%.256s", corpus_root(), harnesses[i].name);
        DIR *d = opendir(dir);
        size_t before = n;
        struct dirent *e;
        while (d && (e = readdir(d)) != NULL) {
            if (e->d_name[0] == '.')
                continue;
            if (n == cap)
                cases = realloc(cases, (cap *= 2) * sizeof *cases);
            fcase *c = &cases[n];
            c->h = &harnesses[i];
            snprintf(c->path, sizeof c->path, "%s/%s", dir, e->d_name);
            if (!is_regular(c->path))
                continue;
            snprintf(c->name, sizeof c->name, "fuzz_%.200s/%.256s", harnesses[i].name, e->d_name);
            n++;
        }
        if (d)
            closedir(d);
        g_counts[i] = n - before;
    }
    qsort(cases, n, sizeof *cases, cmp_name);
    struct CMUnitTest *tests = calloc(n + 3, sizeof *tests);
    tests[0] = (struct CMUnitTest)cmocka_unit_test(harness_list);
    tests[1] = (struct CMUnitTest)cmocka_unit_test(corpus_dirs);
    tests[2] = (struct CMUnitTest)cmocka_unit_test(corpora_present);
    for (size_t i = 0; i < n; i++) {
        tests[i + 3].name = cases[i].name;
        tests[i + 3].test_func = run_one;
        tests[i + 3].initial_state = &cases[i];
    }
    int rc = _cmocka_run_group_tests("fuzz corpus replay", tests, n + 3, NULL, NULL);
    free(tests);
    free(cases);
    return rc;
}
