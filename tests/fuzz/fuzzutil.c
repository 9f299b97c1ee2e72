/*
 * fuzzutil.c — the private temp directory and small helpers of the fuzz harnesses
 * (fuzzutil.h).
 */
#define _XOPEN_SOURCE 700
#include "fuzzutil.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#ifndef TM_FUZZ_SRCDIR
#define TM_FUZZ_SRCDIR "."
#endif

static char g_dir[4096];
static pid_t g_owner; /* the process that created g_dir (a forked child must not remove it) */

void fz_die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fuzz harness: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort();
}

static int rm_one(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    remove(path);
    return 0;
}

static void rm_tree(const char *path)
{
    struct stat sb;
    if (lstat(path, &sb) != 0)
        return;
    if (S_ISDIR(sb.st_mode))
        nftw(path, rm_one, 16, FTW_DEPTH | FTW_PHYS);
    else
        remove(path);
}

static void remove_dir_at_exit(void)
{
    if (g_dir[0] && getpid() == g_owner)
        rm_tree(g_dir);
}

const char *fz_dir(void)
{
    if (g_dir[0])
        return g_dir;
    const char *tmp = getenv("TMPDIR");
    if (!tmp || !*tmp)
        tmp = "/tmp";
    if ((size_t)snprintf(g_dir, sizeof g_dir, "%s/terramc-fuzz-XXXXXX", tmp) >= sizeof g_dir)
        fz_die("TMPDIR '%s' is too long", tmp);
    if (!mkdtemp(g_dir))
        fz_die("cannot create a directory in '%s': %s", tmp, strerror(errno));
    g_owner = getpid();
    atexit(remove_dir_at_exit);
    return g_dir;
}

void fz_path(const char *name, char *buf, size_t len)
{
    if ((size_t)snprintf(buf, len, "%s/%s", fz_dir(), name) >= len)
        fz_die("path of '%s' too long", name);
}

/* Create the parent directories of path (below fz_dir()). */
static void make_parents(char *path)
{
    size_t base = strlen(fz_dir());
    for (char *c = path + base + 1; *c; c++) {
        if (*c != '/')
            continue;
        *c = '\0';
        if (mkdir(path, 0777) != 0 && errno != EEXIST)
            fz_die("cannot create '%s': %s", path, strerror(errno));
        *c = '/';
    }
}

void fz_write(const char *name, const void *data, size_t len, char *path, size_t plen)
{
    char p[4096];
    fz_path(name, p, sizeof p);
    make_parents(p);
    int fd = open(p, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    if (fd < 0)
        fz_die("cannot create '%s': %s", p, strerror(errno));
    const char *b = data;
    while (len > 0) {
        ssize_t w = write(fd, b, len);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            fz_die("cannot write '%s': %s", p, strerror(errno));
        b += w;
        len -= (size_t)w;
    }
    if (close(fd) != 0)
        fz_die("cannot close '%s': %s", p, strerror(errno));
    if (path && (size_t)snprintf(path, plen, "%s", p) >= plen)
        fz_die("path buffer too small for '%s'", p);
}

void fz_remove(const char *name)
{
    char p[4096];
    fz_path(name, p, sizeof p);
    rm_tree(p);
}

const char *fz_source_dir(void)
{
    const char *s = getenv("TM_SOURCE_DIR");
    return s && *s ? s : TM_FUZZ_SRCDIR;
}

static char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fz_die("cannot read '%s': %s", path, strerror(errno));
    size_t cap = 1 << 16, n = 0;
    char *b = malloc(cap);
    for (;;) {
        if (!b)
            fz_die("out of memory reading '%s'", path);
        n += fread(b + n, 1, cap - n, f);
        if (n < cap)
            break;
        cap *= 2;
        b = realloc(b, cap);
    }
    if (ferror(f))
        fz_die("cannot read '%s'", path);
    fclose(f);
    *len = n;
    return b;
}

size_t fz_copy_dir(const char *srcdir, const char *suffix, const char *dest)
{
    char dir[4096];
    if ((size_t)snprintf(dir, sizeof dir, "%s/%s", fz_source_dir(), srcdir) >= sizeof dir)
        fz_die("source path too long");
    DIR *d = opendir(dir);
    if (!d)
        fz_die("cannot open '%s' (set TM_SOURCE_DIR to the source tree): %s", dir,
               strerror(errno));
    size_t copied = 0, sl = strlen(suffix);
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        size_t nl = strlen(e->d_name);
        if (nl <= sl || strcmp(e->d_name + nl - sl, suffix) != 0)
            continue;
        char src[4096 + 256], to[4096 + 256];
        snprintf(src, sizeof src, "%s/%s", dir, e->d_name);
        snprintf(to, sizeof to, "%s/%s", dest, e->d_name);
        size_t len;
        char *b = read_all(src, &len);
        fz_write(to, b, len, NULL, 0);
        free(b);
        copied++;
    }
    closedir(d);
    if (copied == 0)
        fz_die("no *%s file in '%s'", suffix, dir);
    return copied;
}

char *fz_strndup(const void *data, size_t len)
{
    char *s = malloc(len + 1);
    if (!s)
        fz_die("out of memory");
    if (len)
        memcpy(s, data, len);
    s[len] = '\0';
    return s;
}

void fz_check_error(tm_status s, const tm_error *err, const char *what)
{
    const char *nul = memchr(err->message, '\0', sizeof err->message);
    if (!nul)
        fz_die("%s: the error message is not NUL-terminated", what);
    if (s == TM_OK)
        return;
    if (s == TM_EINTERNAL) {
        fprintf(stderr, "%s returned TM_EINTERNAL (an internal invariant failed): '%s'\n", what,
                err->message);
        abort();
    }
    if (err->status != s) {
        fprintf(stderr, "%s returned %s (%d) but err.status is %d: '%s'\n", what,
                tm_strerror(s), (int)s, (int)err->status, err->message);
        abort();
    }
    if (err->message[0] == '\0') {
        fprintf(stderr, "%s returned %s (%d) with an empty message\n", what, tm_strerror(s),
                (int)s);
        abort();
    }
}

size_t fz_split(const uint8_t *data, size_t len, const char *marker, size_t *next)
{
    size_t ml = strlen(marker);
    for (size_t i = 0; i < len;) {
        const uint8_t *nl = memchr(data + i, '\n', len - i);
        size_t end = nl ? (size_t)(nl - data) : len;
        size_t ll = end - i;
        if (ll > 0 && data[end - 1] == '\r')
            ll--;
        if (ll == ml && memcmp(data + i, marker, ml) == 0) {
            *next = nl ? end + 1 : len;
            return i;
        }
        i = nl ? end + 1 : len;
    }
    *next = len;
    return len;
}
