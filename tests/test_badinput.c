/*
 * test_badinput.c — the bad-input catalogue (issue #16): a data-driven table of command lines,
 * the input files they are given, the exit status and message they must produce, and the rule
 * that a refused command creates, changes or removes no file.
 *
 * The cases live in tests/badinput/[name].cases, one block per case, blocks separated by a
 * blank line, '#' starts a comment line:
 *
 *   case:    a short unique name (the cmocka test name)
 *   setup:   a shell command run in the case's fresh directory before the snapshot (repeatable)
 *   run:     the shell command line under test, run in the same directory; $TERRAMC is the
 *            binary under test, $SRC the source tree (examples/), $DIR the case directory
 *   exit:    the expected exit status (default 2)
 *   stderr:  a fragment the standard error must contain (repeatable; all must appear)
 *   stdout:  a fragment the standard output must contain (repeatable)
 *   lines:   the number of lines on standard error (default 1 when exit is 2, else unchecked)
 *   files:   "unchanged" (default): the directory tree, every file's type, size and checksum,
 *            is the same after the command as before; "any": not checked
 *   exists:  a path that must exist afterwards (repeatable; implies files: any)
 *   absent:  a path that must not exist afterwards (repeatable)
 *   timeout: seconds before the command counts as hung (default 30; x4 under ASan)
 *   memory:  address-space limit in MiB (ulimit -v); not applied under ASan, which reserves
 *            terabytes of shadow memory
 *   asan:    "skip" runs the case only in the optimised build (e.g. a timing-bound case)
 *
 * Every case also checks that standard error holds no control byte other than newline (a
 * message must not echo raw bytes of a file to the terminal).
 */
#include "testutil.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>

#if defined(__SANITIZE_ADDRESS__)
#define TU_ASAN 1
#else
#define TU_ASAN 0
#endif

#define MAX_MULTI 16

typedef struct {
    char name[128];
    char file[64];
    int line;
    char *setup[MAX_MULTI];
    int n_setup;
    char *run;
    int exit_code;
    char *err[MAX_MULTI];
    int n_err;
    char *out[MAX_MULTI];
    int n_out;
    int lines; /* -1: unchecked */
    int files_unchanged;
    char *exists[MAX_MULTI];
    int n_exists;
    char *absent[MAX_MULTI];
    int n_absent;
    int timeout_s;
    int memory_mib;
    int skip_asan;
} bad_case;

static char src_dir[PATH_MAX];
static char *case_err, *case_out;
static char bin_abs[PATH_MAX];

static char *trim(char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    char *e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = '\0';
    return s;
}

static void add_multi(char **arr, int *n, const char *v, const bad_case *c)
{
    if (*n >= MAX_MULTI) {
        fprintf(stderr, "%s:%d: too many values in case %s\n", c->file, c->line, c->name);
        exit(1);
    }
    arr[(*n)++] = strdup(v);
}

static void case_init(bad_case *c, const char *file, int line)
{
    memset(c, 0, sizeof *c);
    snprintf(c->file, sizeof c->file, "%s", file);
    c->line = line;
    c->exit_code = 2;
    c->lines = INT_MIN; /* default resolved at the end of the block */
    c->files_unchanged = 1;
    c->timeout_s = 30;
}

static int case_finish(bad_case *c)
{
    if (!c->name[0] || !c->run) {
        fprintf(stderr, "%s:%d: a case needs 'case:' and 'run:'\n", c->file, c->line);
        exit(1);
    }
    if (c->lines == INT_MIN)
        c->lines = c->exit_code == 2 ? 1 : -1;
    if (c->n_exists)
        c->files_unchanged = 0;
    return 1;
}

/* Parse one .cases file, appending to *cases. */
static void load_file(const char *path, const char *base, bad_case **cases, int *n, int *cap)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot read %s: %s\n", path, strerror(errno));
        exit(1);
    }
    char buf[8192];
    int lineno = 0, open_case = 0;
    bad_case cur;
    for (;;) {
        char *got = fgets(buf, sizeof buf, f);
        lineno++;
        char *l = got ? trim(buf) : NULL;
        if (!got || !*l) {
            if (open_case) {
                case_finish(&cur);
                if (*n == *cap) {
                    *cap = *cap ? 2 * *cap : 64;
                    *cases = realloc(*cases, (size_t)*cap * sizeof **cases);
                }
                (*cases)[(*n)++] = cur;
                open_case = 0;
            }
            if (!got)
                break;
            continue;
        }
        if (*l == '#')
            continue;
        char *colon = strchr(l, ':');
        if (!colon) {
            fprintf(stderr, "%s:%d: expected 'key: value'\n", path, lineno);
            exit(1);
        }
        *colon = '\0';
        char *k = trim(l), *v = trim(colon + 1);
        if (!open_case) {
            case_init(&cur, base, lineno);
            open_case = 1;
        }
        if (!strcmp(k, "case"))
            snprintf(cur.name, sizeof cur.name, "%s/%s", base, v);
        else if (!strcmp(k, "setup"))
            add_multi(cur.setup, &cur.n_setup, v, &cur);
        else if (!strcmp(k, "run"))
            cur.run = strdup(v);
        else if (!strcmp(k, "exit"))
            cur.exit_code = atoi(v);
        else if (!strcmp(k, "stderr"))
            add_multi(cur.err, &cur.n_err, v, &cur);
        else if (!strcmp(k, "stdout"))
            add_multi(cur.out, &cur.n_out, v, &cur);
        else if (!strcmp(k, "lines"))
            cur.lines = atoi(v);
        else if (!strcmp(k, "files"))
            cur.files_unchanged = !strcmp(v, "unchanged");
        else if (!strcmp(k, "exists"))
            add_multi(cur.exists, &cur.n_exists, v, &cur);
        else if (!strcmp(k, "absent"))
            add_multi(cur.absent, &cur.n_absent, v, &cur);
        else if (!strcmp(k, "timeout"))
            cur.timeout_s = atoi(v);
        else if (!strcmp(k, "memory"))
            cur.memory_mib = atoi(v);
        else if (!strcmp(k, "asan"))
            cur.skip_asan = !strcmp(v, "skip");
        else {
            fprintf(stderr, "%s:%d: unknown key '%s'\n", path, lineno, k);
            exit(1);
        }
    }
    fclose(f);
}

/* A listing of dir: every entry's path, type, size and link target, then every regular
 * file's checksum, sorted — written to snap. */
static void snapshot(const char *dir, const char *snap)
{
    int rc = tu_system("cd '%s' && { find . -path ./.case -prune -o -printf '%%p %%y %%s %%l\\n'; "
                       "find . -path ./.case -prune -o -type f -exec cksum {} +; } "
                       "| LC_ALL=C sort >'%s'",
                       dir, snap);
    if (rc != 0)
        fail_msg("snapshot of %s failed (%d)", dir, rc);
}

static int has_control_bytes(const char *s)
{
    for (const unsigned char *p = (const unsigned char *)s; *p; p++)
        if ((*p < 0x20 && *p != '\n') || *p == 0x7f)
            return 1;
    return 0;
}

/* DIR/.case/cmd.sh holds one command line (no quoting through a second shell). */
static void write_script(const char *dir, const char *cmd)
{
    char p[512];
    snprintf(p, sizeof p, "%s/.case/cmd.sh", dir);
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fprintf(f, "%s\n", cmd);
    assert_int_equal(fclose(f), 0);
}

static void run_case(void **state)
{
    const bad_case *c = *state;
    if (TU_ASAN && c->skip_asan) {
        skip();
        return;
    }
    char dir[256];
    tu_tmpdir(dir, sizeof dir);
    /* the captured streams and snapshots live in DIR/.case, outside the snapshot */
    assert_int_equal(tu_system("mkdir '%s/.case'", dir), 0);
    char env[3 * PATH_MAX];
    snprintf(env, sizeof env, "TERRAMC='%s' SRC='%s' DIR='%s'", bin_abs, src_dir, dir);
    for (int i = 0; i < c->n_setup; i++) {
        write_script(dir, c->setup[i]);
        int rc = tu_system("cd '%s' && export %s && sh .case/cmd.sh", dir, env);
        if (rc != 0)
            fail_msg("%s (%s:%d): setup '%s' exited %d", c->name, c->file, c->line, c->setup[i], rc);
    }
    char before[512], after[512];
    snprintf(before, sizeof before, "%s/.case/before", dir);
    snprintf(after, sizeof after, "%s/.case/after", dir);
    snapshot(dir, before);
    int timeout = c->timeout_s * (TU_ASAN ? 4 : 1);
    char limit[64] = "";
    if (c->memory_mib > 0 && !TU_ASAN)
        snprintf(limit, sizeof limit, "ulimit -v %d; ", c->memory_mib * 1024);
    /* the command runs in its own shell so that ulimit and a timeout kill stay there */
    write_script(dir, c->run);
    int rc = tu_system("cd '%s' && export %s && %stimeout -k 5 %d sh .case/cmd.sh "
                       ">.case/out 2>.case/err </dev/null",
                       dir, env, limit, timeout);
    /* kept in statics: a failing assertion leaves run_case by longjmp, the next case or main
     * frees them (no leak report from a failed case) */
    free(case_err);
    free(case_out);
    char *err = case_err = tu_slurp_in(dir, ".case/err");
    char *out = case_out = tu_slurp_in(dir, ".case/out");
    if (!err || !out)
        fail_msg("%s: the captured streams are missing", c->name);
    if (rc == 124 || rc == 137)
        fail_msg("%s (%s:%d): '%s' still running after %d s (killed)", c->name, c->file, c->line,
                 c->run, timeout);
    if (rc != c->exit_code)
        fail_msg("%s (%s:%d): '%s' exited %d, expected %d; stderr: %s", c->name, c->file, c->line,
                 c->run, rc, c->exit_code, err);
    for (int i = 0; i < c->n_err; i++)
        if (!strstr(err, c->err[i]))
            fail_msg("%s (%s:%d): stderr lacks '%s': %s", c->name, c->file, c->line, c->err[i], err);
    for (int i = 0; i < c->n_out; i++)
        if (!strstr(out, c->out[i]))
            fail_msg("%s (%s:%d): stdout lacks '%s': %s", c->name, c->file, c->line, c->out[i], out);
    if (c->lines >= 0) {
        int n = 0;
        for (const char *p = err; *p; p++)
            n += *p == '\n';
        if (n != c->lines)
            fail_msg("%s (%s:%d): %d lines on stderr, expected %d: %s", c->name, c->file, c->line, n,
                     c->lines, err);
    }
    if (has_control_bytes(err))
        fail_msg("%s (%s:%d): stderr holds control bytes: %s", c->name, c->file, c->line, err);
    if (c->files_unchanged) {
        snapshot(dir, after);
        if (tu_system("cmp -s '%s' '%s'", before, after) != 0) {
            tu_system("diff '%s' '%s' >&2", before, after);
            fail_msg("%s (%s:%d): '%s' changed files in its directory (diff above)", c->name,
                     c->file, c->line, c->run);
        }
    }
    for (int i = 0; i < c->n_exists; i++)
        if (tu_system("cd '%s' && test -e '%s'", dir, c->exists[i]) != 0)
            fail_msg("%s (%s:%d): %s does not exist", c->name, c->file, c->line, c->exists[i]);
    for (int i = 0; i < c->n_absent; i++)
        if (tu_system("cd '%s' && test -e '%s' -o -L '%s'", dir, c->absent[i], c->absent[i]) == 0)
            fail_msg("%s (%s:%d): %s exists", c->name, c->file, c->line, c->absent[i]);
    tu_system("chmod -R u+rwX '%s' 2>/dev/null; rm -rf '%s'", dir, dir);
}

int main(int argc, char **argv)
{
    /* the source tree: TM_SRC, else the current directory (make check runs from the top) */
    const char *src = getenv("TM_SRC");
    if (!realpath(src && *src ? src : ".", src_dir)) {
        fprintf(stderr, "test_badinput: cannot resolve the source directory\n");
        return 1;
    }
    char bin[PATH_MAX];
    snprintf(bin, sizeof bin, "%s/terramc", tu_build());
    if (!realpath(bin, bin_abs)) {
        fprintf(stderr, "test_badinput: %s not built\n", bin);
        return 1;
    }
    /* the case files: those named on the command line, else every tests/badinput/ *.cases */
    bad_case *cases = NULL;
    int n = 0, cap = 0;
    char list[PATH_MAX + 64];
    snprintf(list, sizeof list, "ls '%s'/tests/badinput/*.cases", src_dir);
    FILE *ls = argc > 1 ? NULL : popen(list, "r");
    char path[PATH_MAX];
    for (int a = 1;; a++) {
        if (argc > 1) {
            if (a >= argc)
                break;
            snprintf(path, sizeof path, "%s", argv[a]);
        } else if (!fgets(path, sizeof path, ls)) {
            break;
        }
        char *p = trim(path);
        const char *slash = strrchr(p, '/');
        char base[64];
        snprintf(base, sizeof base, "%s", slash ? slash + 1 : p);
        char *dot = strstr(base, ".cases");
        if (dot)
            *dot = '\0';
        load_file(p, base, &cases, &n, &cap);
    }
    if (ls)
        pclose(ls);
    if (n == 0) {
        fprintf(stderr, "test_badinput: no cases found\n");
        return 1;
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < i; j++)
            if (!strcmp(cases[i].name, cases[j].name)) {
                fprintf(stderr, "test_badinput: case %s defined twice\n", cases[i].name);
                return 1;
            }
    struct CMUnitTest *tests = calloc((size_t)n, sizeof *tests);
    for (int i = 0; i < n; i++) {
        tests[i].name = cases[i].name;
        tests[i].test_func = run_case;
        tests[i].initial_state = &cases[i];
    }
    int rc = _cmocka_run_group_tests("bad-input catalogue", tests, (size_t)n, NULL, NULL);
    free(tests);
    free(case_err);
    free(case_out);
    for (int i = 0; i < n; i++) {
        bad_case *c = &cases[i];
        for (int k = 0; k < c->n_setup; k++)
            free(c->setup[k]);
        for (int k = 0; k < c->n_err; k++)
            free(c->err[k]);
        for (int k = 0; k < c->n_out; k++)
            free(c->out[k]);
        for (int k = 0; k < c->n_exists; k++)
            free(c->exists[k]);
        for (int k = 0; k < c->n_absent; k++)
            free(c->absent[k]);
        free(c->run);
    }
    free(cases);
    return rc;
}
