/*
 * checkpoint.c — the files of a study directory and resuming from them.
 *
 *   study.json    the identity of the study (seed, fingerprint text and its FNV-1a hash,
 *                 parameter names and distributions, metric names), written atomically at the
 *                 start; a resume must match it.
 *   trials.csv    journal, one row per finished trial in finishing order:
 *                 trial,seed,status,<params>,<metrics>   (status ok | failed; numbers in the
 *                 shortest form that reads back exactly, so a resumed study reduces the same
 *                 doubles). Each row is one write() on an O_APPEND descriptor, so concurrent
 *                 rows never interleave and a kill can only leave a torn *last* line, which a
 *                 resume cuts off. fdatasync about once a second (scheduler.c).
 *   failures.csv  journal of failed trials, trial,seed,"message" (RFC 4180 quoting), each line
 *                 written before the trial's row; rewritten sorted by trial at the end.
 *   summary.json  written at the end by temp file + rename (study.c builds the text).
 *   .terramc.lock the directory's lock: flock(2) LOCK_EX held from the start of the run to
 *                 tm_study_free, the holder's pid inside; removed on release.
 * A failed row whose message is missing from failures.csv (possible only when the machine
 * lost power between the two writes) is run again.
 *
 * The directory: these files and the caller's extra_files (trajectories, figures) are the
 * study's files. A directory holding any of them is another study: refused unless resume
 * (finish it; the derived files — summary.json, the extra files — are removed first) or
 * force (every study file is removed first). Nothing else in the directory is ever opened.
 * The journals are opened at the directory's descriptor with O_NOFOLLOW and created with
 * O_EXCL, so a symbolic link in their place is refused instead of written through.
 *
 * References: RFC 4180 (CSV); FNV-1a, Fowler/Noll/Vo (IETF draft-eastlake-fnv).
 */
#include "mc_internal.h"
#include "terramc/terrain.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <fnmatch.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#define MC_FORMAT_NAME "terramc-study"
#define MC_FORMAT_VERSION 1

static const char *const f_study = "study.json";
static const char *const f_trials = "trials.csv";
static const char *const f_fail = "failures.csv";
static const char *const f_summary = "summary.json";

static void join(char *buf, size_t len, const char *dir, const char *name)
{
    snprintf(buf, len, "%s/%s", dir, name);
}

int mc_write_all(int fd, const char *buf, size_t len)
{
    while (len > 0) {
        ssize_t w = write(fd, buf, len);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        buf += w;
        len -= (size_t)w;
    }
    return 0;
}

size_t mc_row_max(const tm_study *st)
{
    return 96 + (st->np + st->nm) * 32;
}

size_t mc_fail_max(void)
{
    return 64 + 2 * MC_MSG_LEN;
}

size_t mc_format_row(const tm_study *st, uint64_t trial, int ok, const double *params,
                     const double *metrics, char *buf, size_t len)
{
    size_t n = (size_t)snprintf(buf, len, "%" PRIu64 ",%" PRIu64 ",%s", trial, st->seed,
                                ok ? "ok" : "failed");
    for (size_t j = 0; j < st->np + st->nm && n + 34 < len; j++) {
        buf[n++] = ',';
        double v = j < st->np ? params[j] : metrics[j - st->np];
        n += (size_t)mc_fmt_double(buf + n, len - n, v);
    }
    buf[n++] = '\n';
    buf[n] = '\0';
    return n;
}

size_t mc_format_failure(const tm_study *st, uint64_t trial, const char *msg, char *buf,
                         size_t len)
{
    size_t n = (size_t)snprintf(buf, len, "%" PRIu64 ",%" PRIu64 ",\"", trial, st->seed);
    for (const char *c = msg; *c && n + 4 < len; c++) {
        char ch = (unsigned char)*c < 0x20 || *c == 0x7f ? ' ' : *c;
        if (ch == '"')
            buf[n++] = '"';
        buf[n++] = ch;
    }
    buf[n++] = '"';
    buf[n++] = '\n';
    buf[n] = '\0';
    return n;
}

/* Next comma-separated field of [*p, end): start and length; returns 0 at the end. */
static int next_field(const char **p, const char *end, const char **f, size_t *flen)
{
    if (*p > end)
        return 0;
    const char *s = *p, *c = s;
    while (c < end && *c != ',')
        c++;
    *f = s;
    *flen = (size_t)(c - s);
    *p = c + 1;
    return 1;
}

static int field_u64(const char *f, size_t n, uint64_t *v)
{
    if (n == 0 || n > 20)
        return 0;
    uint64_t x = 0;
    for (size_t i = 0; i < n; i++) {
        if (f[i] < '0' || f[i] > '9')
            return 0;
        uint64_t d = (uint64_t)(f[i] - '0');
        if (x > (UINT64_MAX - d) / 10)
            return 0;
        x = x * 10 + d;
    }
    *v = x;
    return 1;
}

static int field_double(const char *f, size_t n, double *v)
{
    char buf[64];
    if (n == 0 || n >= sizeof buf)
        return 0;
    memcpy(buf, f, n);
    buf[n] = '\0';
    char *stop;
    *v = strtod(buf, &stop);
    return *stop == '\0';
}

static size_t strip_newline(const char *line, size_t len)
{
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        len--;
    return len;
}

/* The "trial,seed," prefix of a row or failure line; the seed must be this study's. */
static int parse_key(const tm_study *st, const char **p, const char *end, uint64_t *trial)
{
    const char *f;
    size_t n;
    uint64_t seed;
    return next_field(p, end, &f, &n) && field_u64(f, n, trial) &&
           next_field(p, end, &f, &n) && field_u64(f, n, &seed) && seed == st->seed;
}

tm_status mc_parse_row(const tm_study *st, const char *line, size_t len, uint64_t *trial,
                       int *ok, double *metrics)
{
    len = strip_newline(line, len);
    const char *p = line, *end = line + len, *f;
    size_t n;
    if (!parse_key(st, &p, end, trial) || !next_field(&p, end, &f, &n))
        return TM_EFORMAT;
    if (n == 2 && memcmp(f, "ok", 2) == 0)
        *ok = 1;
    else if (n == 6 && memcmp(f, "failed", 6) == 0)
        *ok = 0;
    else
        return TM_EFORMAT;
    for (size_t j = 0; j < st->np + st->nm; j++) {
        double v;
        if (!next_field(&p, end, &f, &n) || !field_double(f, n, &v))
            return TM_EFORMAT;
        if (j >= st->np && metrics)
            metrics[j - st->np] = v;
    }
    return p > end ? TM_OK : TM_EFORMAT; /* no extra field */
}

tm_status mc_parse_failure(const tm_study *st, const char *line, size_t len, uint64_t *trial,
                           char *msg)
{
    len = strip_newline(line, len);
    const char *p = line, *end = line + len;
    if (!parse_key(st, &p, end, trial))
        return TM_EFORMAT;
    if (p >= end || *p != '"' || end[-1] != '"' || end - p < 2)
        return TM_EFORMAT;
    size_t m = 0;
    for (const char *c = p + 1; c < end - 1; c++) {
        if (*c == '"') {
            if (c + 1 >= end - 1 || c[1] != '"')
                return TM_EFORMAT;
            c++;
        }
        if (m + 1 < MC_MSG_LEN)
            msg[m++] = *c;
    }
    msg[m] = '\0';
    return TM_OK;
}

uint64_t mc_result_bytes(const tm_study *st, uint64_t n)
{
    /* per trial: its metrics (8 x nm) and state byte; its index in the checkpoint's list of
     * missing trials and in the queue (2 x 8); the summary's copy and sorted copy of one
     * metric (2 x 8) */
    uint64_t per = 8 * (uint64_t)st->nm + 33;
    return n > UINT64_MAX / per ? UINT64_MAX : n * per;
}

uint64_t mc_memory_limit(void)
{
    uint64_t lim = UINT64_MAX;
    long pages = sysconf(_SC_PHYS_PAGES), psize = sysconf(_SC_PAGESIZE);
    if (pages > 0 && psize > 0)
        lim = (uint64_t)pages * (uint64_t)psize;
    struct rlimit rl;
    if (getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < lim)
        lim = rl.rlim_cur;
    if (getrlimit(RLIMIT_DATA, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < lim)
        lim = rl.rlim_cur;
    return lim;
}

uint64_t mc_capacity_for(const mc_run *r, uint64_t n)
{
    if (n <= r->cap)
        return r->cap;
    uint64_t cap = r->cap * 2 > n ? r->cap * 2 : n;
    return cap > r->st->trials ? r->st->trials : cap;
}

tm_status mc_ensure_capacity(mc_run *r, uint64_t n)
{
    if (n <= r->cap)
        return TM_OK;
    uint64_t cap = mc_capacity_for(r, n);
    size_t nm = r->st->nm;
    if (cap > SIZE_MAX / (nm * sizeof(double) + 1))
        return TM_ENOMEM;
    double *m = realloc(r->metrics, (size_t)cap * nm * sizeof *m);
    if (!m)
        return TM_ENOMEM;
    r->metrics = m;
    uint8_t *s = realloc(r->state, (size_t)cap);
    if (!s)
        return TM_ENOMEM;
    memset(s + r->cap, MC_PENDING, (size_t)(cap - r->cap));
    r->state = s;
    r->cap = cap;
    return TM_OK;
}

/* The status of a failed use of an output path: failures of the machine (a full disk, an I/O
 * error, no memory or descriptors) are TM_EIO; anything else (permission, a read-only file
 * system, a missing parent, not a directory, a name too long, a link) is a path that cannot
 * be used: bad input, TM_EINVAL. */
static tm_status path_status(int e)
{
    switch (e) {
    case ENOSPC:
    case EDQUOT:
    case EIO:
    case ENOMEM:
    case EMFILE:
    case ENFILE:
        return TM_EIO;
    default:
        return TM_EINVAL;
    }
}

/* Create dir and its parents; *created_len receives the length of the first component this
 * call created (0: none), so that a failed fresh start can remove what it made. */
static tm_status mkdir_p(const char *dir, size_t *created_len, tm_error *err)
{
    char p[4096];
    *created_len = 0;
    if (strlen(dir) >= sizeof p)
        return tm_error_set(err, TM_EINVAL, "output directory path too long (%zu characters, "
                            "at most %zu)", strlen(dir), sizeof p - 1);
    snprintf(p, sizeof p, "%s", dir);
    for (char *c = p + 1;; c++) {
        if (*c == '/' || *c == '\0') {
            char save = *c;
            *c = '\0';
            if (mkdir(p, 0777) == 0) {
                if (!*created_len)
                    *created_len = strlen(p);
            } else if (errno != EEXIST) {
                int e = errno;
                return tm_error_set(err, path_status(e), "cannot create output directory '%s': %s",
                                    dir, strerror(e));
            }
            *c = save;
            if (!save)
                break;
        }
    }
    struct stat sb;
    if (stat(dir, &sb) != 0 || !S_ISDIR(sb.st_mode))
        return tm_error_set(err, TM_EINVAL, "output directory '%s' is not a directory", dir);
    if (access(dir, W_OK | X_OK) != 0) {
        int e = errno;
        return tm_error_set(err, path_status(e), "output directory '%s' is not writable: %s", dir,
                            strerror(e));
    }
    return TM_OK;
}

/* Remove the directories mkdir_p created (innermost first), when they are empty. */
static void rmdir_created(const char *dir, size_t created_len)
{
    char p[4096];
    if (!created_len || strlen(dir) >= sizeof p)
        return;
    snprintf(p, sizeof p, "%s", dir);
    for (size_t n = strlen(p); n >= created_len;) {
        while (n > 1 && p[n - 1] == '/')
            p[--n] = '\0';
        if (rmdir(p) != 0)
            return;
        char *slash = strrchr(p, '/');
        if (!slash)
            return;
        *slash = '\0';
        n = strlen(p);
    }
}

/* ------------------------------------------------------------------ the directory's lock */

/* Take the exclusive lock of the output directory (dfd) for st: create or open the lock file
 * (never through a link), flock it without waiting, make sure it is still the file of that
 * name (a releasing holder removes it), write our pid. */
static tm_status lock_dir(tm_study *st, int dfd, tm_error *err)
{
    for (int attempt = 0; attempt < 100; attempt++) {
        int fd = openat(dfd, TM_STUDY_LOCK_FILE, O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0666);
        if (fd < 0) {
            int e = errno;
            if (e == ELOOP)
                return tm_error_set(err, TM_EINVAL, "'%s/%s' is a symbolic link: refused (the "
                                    "lock file of a study directory)", st->dir, TM_STUDY_LOCK_FILE);
            return tm_error_set(err, path_status(e), "cannot create the lock file '%s/%s': %s",
                                st->dir, TM_STUDY_LOCK_FILE, strerror(e));
        }
        struct stat a, b;
        if (fstat(fd, &a) != 0 || !S_ISREG(a.st_mode)) {
            close(fd);
            return tm_error_set(err, TM_EINVAL, "'%s/%s' is not a regular file (the lock file of "
                                "a study directory)", st->dir, TM_STUDY_LOCK_FILE);
        }
        if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
            int e = errno;
            char pid[32] = "";
            ssize_t n = e == EWOULDBLOCK ? pread(fd, pid, sizeof pid - 1, 0) : -1;
            close(fd);
            if (e != EWOULDBLOCK)
                return tm_error_set(err, TM_EIO, "cannot lock '%s/%s': %s", st->dir,
                                    TM_STUDY_LOCK_FILE, strerror(e));
            pid[n > 0 ? n : 0] = '\0';
            pid[strcspn(pid, " \n")] = '\0';
            for (char *c = pid; *c; c++)
                if (*c < '0' || *c > '9')
                    *c = '?';
            return tm_error_set(err, TM_EINVAL, "output directory '%s' is in use by another "
                                "study (pid %s holds %s/%s): wait for it to finish, or choose "
                                "another directory", st->dir, pid[0] ? pid : "unknown", st->dir,
                                TM_STUDY_LOCK_FILE);
        }
        if (fstatat(dfd, TM_STUDY_LOCK_FILE, &b, AT_SYMLINK_NOFOLLOW) != 0 || a.st_ino != b.st_ino ||
            a.st_dev != b.st_dev) {
            close(fd); /* released and removed meanwhile: lock the file there now */
            continue;
        }
        char pid[32];
        int len = snprintf(pid, sizeof pid, "%ld\n", (long)getpid());
        if (ftruncate(fd, 0) != 0 || pwrite(fd, pid, (size_t)len, 0) != len) {
            int e = errno;
            unlinkat(dfd, TM_STUDY_LOCK_FILE, 0);
            close(fd);
            return tm_error_set(err, path_status(e), "cannot write the lock file '%s/%s': %s",
                                st->dir, TM_STUDY_LOCK_FILE, strerror(e));
        }
        st->lock_fd = fd;
        return TM_OK;
    }
    return tm_error_set(err, TM_EIO, "cannot lock '%s/%s': it keeps being replaced", st->dir,
                        TM_STUDY_LOCK_FILE);
}

void mc_lock_release(tm_study *st)
{
    if (!st || st->lock_fd < 0)
        return;
    /* remove the file while holding the lock, but only when it is still ours */
    char p[4200];
    struct stat a, b;
    snprintf(p, sizeof p, "%s/%s", st->dir, TM_STUDY_LOCK_FILE);
    if (fstat(st->lock_fd, &a) == 0 && lstat(p, &b) == 0 && a.st_ino == b.st_ino &&
        a.st_dev == b.st_dev)
        unlink(p);
    close(st->lock_fd);
    st->lock_fd = -1;
}

/* ------------------------------------------------------------------ the study's files */

static const char *const own_files[] = {"study.json", "trials.csv", "failures.csv", "summary.json",
                                        NULL};

/* 1: name is one of the study's files; 2: the temporary of an interrupted atomic write of
 * one (".name.XXXXXX"); 0: another file (never touched). */
static int study_file_kind(const tm_study *st, const char *name, int temp)
{
    for (size_t k = 0; own_files[k]; k++)
        if (!strcmp(name, own_files[k]))
            return 1;
    for (size_t k = 0; st->extra && st->extra[k]; k++)
        if (fnmatch(st->extra[k], name, FNM_PERIOD) == 0)
            return 1;
    size_t n = strlen(name);
    if (temp && name[0] == '.' && n > 8 && name[n - 7] == '.') {
        char inner[256];
        if (n - 8 >= sizeof inner)
            return 0;
        memcpy(inner, name + 1, n - 8);
        inner[n - 8] = '\0';
        return study_file_kind(st, inner, 0) ? 2 : 0;
    }
    return 0;
}

/* What the directory holds of a study: the study files found (names, comma-separated, the
 * first few, into list), whether study.json / trials.csv are there; refuse a study file that
 * is a directory or anything but a regular file or a link. remove: 1 = every study file and
 * temporary, 2 = the derived ones (summary.json, extra files, temporaries). */
typedef struct dir_scan {
    int n_study;         /* study files found */
    int have_study, have_trials;
    int own[4];          /* own_files[k] found */
    char extra[2][256];  /* the first other study files found */
    char list[600];      /* the message's list: own files in order, then the others */
} dir_scan;

static tm_status scan_dir(const tm_study *st, int dfd, int remove, dir_scan *ds, tm_error *err)
{
    memset(ds, 0, sizeof *ds);
    int fd2 = dup(dfd);
    DIR *d = fd2 >= 0 ? fdopendir(fd2) : NULL;
    if (!d) {
        int e = errno;
        if (fd2 >= 0)
            close(fd2);
        return tm_error_set(err, path_status(e), "cannot list output directory '%s': %s", st->dir,
                            strerror(e));
    }
    rewinddir(d);
    tm_status s = TM_OK;
    struct dirent *de;
    while (s == TM_OK && (de = readdir(d))) {
        int kind = study_file_kind(st, de->d_name, 1);
        if (!kind)
            continue;
        struct stat sb;
        if (fstatat(dfd, de->d_name, &sb, AT_SYMLINK_NOFOLLOW) != 0)
            continue; /* gone meanwhile */
        if (!S_ISREG(sb.st_mode) && !S_ISLNK(sb.st_mode)) {
            s = tm_error_set(err, TM_EINVAL, "'%s/%s' is not a regular file: a study writes a "
                             "file of that name there (remove it, or choose another directory)",
                             st->dir, de->d_name);
            break;
        }
        int own_journal = kind == 1 && (!strcmp(de->d_name, "study.json") ||
                                        !strcmp(de->d_name, "trials.csv") ||
                                        !strcmp(de->d_name, "failures.csv"));
        if (remove == 1 || (remove == 2 && (kind == 2 || !own_journal))) {
            if (unlinkat(dfd, de->d_name, 0) != 0 && errno != ENOENT) {
                int e = errno;
                s = tm_error_set(err, path_status(e), "cannot remove '%s/%s': %s", st->dir,
                                 de->d_name, strerror(e));
            }
            continue;
        }
        if (kind != 1)
            continue;
        int k = 0;
        while (own_files[k] && strcmp(own_files[k], de->d_name))
            k++;
        if (own_files[k])
            ds->own[k] = 1;
        else if (ds->n_study - (ds->own[0] + ds->own[1] + ds->own[2] + ds->own[3]) < 2)
            snprintf(ds->extra[ds->n_study - (ds->own[0] + ds->own[1] + ds->own[2] + ds->own[3])],
                     sizeof ds->extra[0], "%s", de->d_name);
        ds->n_study++;
    }
    closedir(d);
    ds->have_study = ds->own[0];
    ds->have_trials = ds->own[1];
    int listed = 0, nown = ds->own[0] + ds->own[1] + ds->own[2] + ds->own[3];
    for (int k = 0; k < 4 + 2 && listed < 3; k++) {
        const char *name = k < 4 ? (ds->own[k] ? own_files[k] : NULL)
                                 : (k - 4 < ds->n_study - nown ? ds->extra[k - 4] : NULL);
        if (!name)
            continue;
        size_t l = strlen(ds->list);
        snprintf(ds->list + l, sizeof ds->list - l, "%s%s", l ? ", " : "", name);
        listed++;
    }
    if (ds->n_study > listed) {
        size_t l = strlen(ds->list);
        snprintf(ds->list + l, sizeof ds->list - l, ", ...");
    }
    return s;
}

static uint64_t fnv1a64(const char *s)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (; *s; s++) {
        h ^= (unsigned char)*s;
        h *= 0x100000001b3ull;
    }
    return h;
}

static char *csv_header(const tm_study *st)
{
    size_t len = 32;
    for (size_t j = 0; j < st->np; j++)
        len += strlen(st->pnames[j]) + 1;
    for (size_t j = 0; j < st->nm; j++)
        len += strlen(st->mnames[j]) + 1;
    char *h = malloc(len + 2);
    if (!h)
        return NULL;
    strcpy(h, "trial,seed,status");
    for (size_t j = 0; j < st->np; j++) {
        strcat(h, ",");
        strcat(h, st->pnames[j]);
    }
    for (size_t j = 0; j < st->nm; j++) {
        strcat(h, ",");
        strcat(h, st->mnames[j]);
    }
    strcat(h, "\n");
    return h;
}

static const char *const fail_header = "trial,seed,message\n";

static cJSON *study_identity(const tm_study *st)
{
    cJSON *root = cJSON_CreateObject();
    char buf[64];
    cJSON_AddStringToObject(root, "format", MC_FORMAT_NAME);
    cJSON_AddNumberToObject(root, "version", MC_FORMAT_VERSION);
    snprintf(buf, sizeof buf, "%" PRIu64, st->seed);
    cJSON_AddStringToObject(root, "seed", buf);
    snprintf(buf, sizeof buf, "%016" PRIx64, fnv1a64(st->fingerprint));
    cJSON_AddStringToObject(root, "fingerprint_fnv1a64", buf);
    cJSON_AddStringToObject(root, "fingerprint", st->fingerprint);
    cJSON *params = cJSON_AddArrayToObject(root, "parameters");
    for (size_t j = 0; j < st->np; j++) {
        char d[160];
        tm_dist_format(&st->dists[j], d, sizeof d);
        cJSON *p = cJSON_CreateObject();
        cJSON_AddStringToObject(p, "name", st->pnames[j]);
        cJSON_AddStringToObject(p, "dist", d);
        cJSON_AddItemToArray(params, p);
    }
    cJSON *metrics = cJSON_AddArrayToObject(root, "metrics");
    for (size_t j = 0; j < st->nm; j++)
        cJSON_AddItemToArray(metrics, cJSON_CreateString(st->mnames[j]));
    return root;
}

static tm_status write_text_atomic(const char *path, const char *text, tm_error *err)
{
    tm_atomic_file f;
    tm_status s = tm_atomic_open(&f, path, err);
    if (s != TM_OK)
        return s;
    if (fputs(text, f.fp) == EOF) {
        tm_atomic_abort(&f);
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(errno));
    }
    return tm_atomic_commit(&f, err);
}

/* A study file of the directory read whole (never through a link); NULL with errno set. */
static char *slurp_at(int dfd, const char *name)
{
    int fd = openat(dfd, name, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    FILE *f = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (!f) {
        int e = errno;
        if (fd >= 0)
            close(fd);
        errno = e;
        return NULL;
    }
    char *s = NULL;
    size_t cap = 0, n = 0;
    for (;;) {
        if (n + 4096 + 1 > cap) {
            cap = cap ? 2 * cap : 8192;
            char *t = realloc(s, cap);
            if (!t) {
                free(s);
                fclose(f);
                errno = ENOMEM;
                return NULL;
            }
            s = t;
        }
        size_t got = fread(s + n, 1, 4096, f);
        n += got;
        if (got < 4096)
            break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(s);
        errno = EIO;
        return NULL;
    }
    s[n] = '\0';
    return s;
}

/* Compare the existing study.json with this study: TM_EINVAL naming the difference. */
static tm_status verify_identity(const tm_study *st, int dfd, const char *path, tm_error *err)
{
    char *text = slurp_at(dfd, "study.json");
    if (!text) {
        int e = errno;
        if (e == ELOOP)
            return tm_error_set(err, TM_EINVAL, "cannot resume: '%s' is a symbolic link (a "
                                "study's files are never read through one)", path);
        return tm_error_set(err, e == ENOMEM ? TM_ENOMEM : TM_EIO, "cannot read '%s': %s", path,
                            strerror(e));
    }
    cJSON *old = cJSON_Parse(text);
    free(text);
    if (!old)
        return tm_error_set(err, TM_EFORMAT, "cannot resume: '%s' is not JSON", path);
    tm_status s = TM_OK;
    cJSON *now = study_identity(st);
    const cJSON *fmt = cJSON_GetObjectItemCaseSensitive(old, "format");
    const char *keys[] = {"seed", "fingerprint", "parameters", "metrics"};
    const char *what[] = {"seed", "configuration (fingerprint)", "parameters or distributions",
                          "metrics"};
    if (!cJSON_IsString(fmt) || strcmp(fmt->valuestring, MC_FORMAT_NAME) != 0) {
        s = tm_error_set(err, TM_EFORMAT, "cannot resume: '%s' is not a terramc study file",
                         path);
    } else {
        for (size_t k = 0; k < 4 && s == TM_OK; k++) {
            const cJSON *a = cJSON_GetObjectItemCaseSensitive(old, keys[k]);
            const cJSON *b = cJSON_GetObjectItemCaseSensitive(now, keys[k]);
            if (a && cJSON_Compare(a, b, 1))
                continue;
            if (k == 0)
                s = tm_error_set(err, TM_EINVAL, "cannot resume: the study in '%s' has seed %s, "
                                 "this run seed %s (use the same seed, or another directory)",
                                 st->dir, cJSON_IsString(a) ? a->valuestring : "?",
                                 b->valuestring);
            else if (k == 1) {
                const cJSON *h = cJSON_GetObjectItemCaseSensitive(old, "fingerprint_fnv1a64");
                s = tm_error_set(err, TM_EINVAL, "cannot resume: the study in '%s' was run with "
                                 "a different configuration (fingerprint %s, this run %s)",
                                 st->dir, cJSON_IsString(h) ? h->valuestring : "?",
                                 cJSON_GetObjectItemCaseSensitive(now, "fingerprint_fnv1a64")
                                     ->valuestring);
            } else
                s = tm_error_set(err, TM_EINVAL, "cannot resume: the study in '%s' has other %s "
                                 "than this run", st->dir, what[k]);
        }
    }
    cJSON_Delete(now);
    cJSON_Delete(old);
    return s;
}

/*
 * Open a journal of the directory for reading and appending (never through a link) and read
 * it line by line. The header line must equal `header` (an empty file or one whose header is
 * torn is rewritten); a torn last line is cut off with ftruncate. Each complete line is
 * passed to fn; its failure stops with TM_EFORMAT naming the line. On success *fd_out is the
 * append descriptor and *len_out the journal's length.
 */
typedef tm_status (*line_fn)(mc_run *r, const char *line, size_t len);

static tm_status load_journal(mc_run *r, int dfd, const char *name, const char *path,
                              const char *header, line_fn fn, int *fd_out, off_t *len_out,
                              tm_error *err)
{
    int fd = openat(dfd, name, O_RDWR | O_APPEND | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        int e = errno;
        if (e == ELOOP)
            return tm_error_set(err, TM_EINVAL, "cannot resume: '%s' is a symbolic link (a "
                                "study's journals are never opened through one)", path);
        return tm_error_set(err, path_status(e), "cannot open '%s': %s", path, strerror(e));
    }
    int rfd = dup(fd);
    FILE *f = rfd >= 0 ? fdopen(rfd, "rb") : NULL;
    if (!f) {
        int e = errno;
        if (rfd >= 0)
            close(rfd);
        close(fd);
        return tm_error_set(err, TM_EIO, "cannot read '%s': %s", path, strerror(e));
    }
    char *line = NULL;
    size_t cap = 0;
    ssize_t n;
    off_t good = 0;
    size_t lineno = 0;
    tm_status s = TM_OK;
    errno = 0;
    while ((n = getline(&line, &cap, f)) > 0) {
        if (line[n - 1] != '\n')
            break; /* torn last line */
        lineno++;
        if (lineno == 1) {
            if (strcmp(line, header) != 0) {
                s = tm_error_set(err, TM_EINVAL, "cannot resume: the header of '%s' differs "
                                 "from this study's columns", path);
                break;
            }
        } else {
            tm_status ls = fn(r, line, (size_t)n);
            if (ls == TM_ENOMEM) {
                s = tm_error_set(err, TM_ENOMEM, "out of memory reading '%s' (line %zu)", path,
                                 lineno);
                break;
            }
            if (ls != TM_OK) {
                s = tm_error_set(err, TM_EFORMAT, "cannot resume: '%s' line %zu is not a row of "
                                 "this study", path, lineno);
                break;
            }
        }
        good += n;
    }
    int rerr = ferror(f), e = errno;
    free(line);
    fclose(f);
    if (s == TM_OK && rerr)
        s = tm_error_set(err, e == ENOMEM ? TM_ENOMEM : TM_EIO, "cannot read '%s': %s", path,
                         strerror(e ? e : EIO));
    if (s != TM_OK) {
        close(fd);
        return s;
    }
    *fd_out = fd;
    *len_out = good; /* journal_repair cuts the rest once every check has passed */
    return TM_OK;
}

/* After a journal was loaded: cut its torn last line off (ftruncate to *len, the length of
 * its complete lines), or start it again when not even the header was complete. */
static tm_status journal_repair(int fd, const char *path, const char *header, off_t *len,
                                tm_error *err)
{
    if (ftruncate(fd, *len) != 0) {
        int e = errno;
        return tm_error_set(err, TM_EIO, "cannot cut the torn last line of '%s': %s", path,
                            strerror(e));
    }
    if (*len == 0) {
        if (mc_write_all(fd, header, strlen(header)) != 0) {
            int e = errno;
            return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(e));
        }
        *len = (off_t)strlen(header);
    }
    return TM_OK;
}

static tm_status load_row(mc_run *r, const char *line, size_t len)
{
    uint64_t trial;
    int ok;
    tm_status s = mc_parse_row(r->st, line, len, &trial, &ok, NULL);
    if (s != TM_OK)
        return s;
    if (trial >= r->st->trials)
        return TM_OK; /* beyond this run's trial count: kept in the file, not used */
    if (mc_ensure_capacity(r, trial + 1) != TM_OK)
        return TM_ENOMEM;
    if (r->state[trial] != MC_PENDING)
        return TM_OK; /* a duplicate (a rerun after a lost failure message) */
    s = mc_parse_row(r->st, line, len, &trial, &ok, r->metrics + trial * r->st->nm);
    r->state[trial] = ok ? MC_OK : MC_FAILED;
    return s;
}

tm_status mc_add_failure(mc_run *r, uint64_t trial, const char *msg)
{
    if (r->nfails == r->capfails) {
        size_t cap = r->capfails ? 2 * r->capfails : 64;
        mc_failure *f = realloc(r->fails, cap * sizeof *f);
        if (!f)
            return TM_ENOMEM;
        r->fails = f;
        r->capfails = cap;
    }
    char *m = strdup(msg);
    if (!m)
        return TM_ENOMEM;
    r->fails[r->nfails].trial = trial;
    r->fails[r->nfails].msg = m;
    r->nfails++;
    return TM_OK;
}

static tm_status load_failure(mc_run *r, const char *line, size_t len)
{
    uint64_t trial;
    char msg[MC_MSG_LEN];
    tm_status s = mc_parse_failure(r->st, line, len, &trial, msg);
    if (s != TM_OK)
        return s;
    return mc_add_failure(r, trial, msg) == TM_OK ? TM_OK : TM_ENOMEM;
}

/* By trial (a repeated trial carries the same message: trials are deterministic). */
static int cmp_failure(const void *a, const void *b)
{
    const mc_failure *x = a, *y = b;
    return (x->trial > y->trial) - (x->trial < y->trial);
}

/* Sort the failures by trial and drop repeated trials. */
static void sort_failures(mc_run *r)
{
    if (r->nfails == 0)
        return;
    qsort(r->fails, r->nfails, sizeof *r->fails, cmp_failure);
    size_t k = 0;
    for (size_t i = 0; i < r->nfails; i++) {
        if (k > 0 && r->fails[k - 1].trial == r->fails[i].trial) {
            free(r->fails[i].msg);
            continue;
        }
        r->fails[k++] = r->fails[i];
    }
    r->nfails = k;
}

static int has_failure(const mc_run *r, uint64_t trial)
{
    size_t lo = 0, hi = r->nfails;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (r->fails[mid].trial < trial)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < r->nfails && r->fails[lo].trial == trial;
}

/* Create a journal of the directory (O_EXCL: never an existing file or a link) with its
 * header; *fd_out is the append descriptor. */
static tm_status create_journal(int dfd, const char *name, const char *path, const char *header,
                                int *fd_out, off_t *len_out, tm_error *err)
{
    int fd = openat(dfd, name, O_WRONLY | O_APPEND | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC,
                    0666);
    if (fd < 0) {
        int e = errno;
        return tm_error_set(err, path_status(e), "cannot create '%s': %s", path, strerror(e));
    }
    if (mc_write_all(fd, header, strlen(header)) != 0) {
        int e = errno;
        close(fd);
        unlinkat(dfd, name, 0);
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(e));
    }
    *fd_out = fd;
    *len_out = (off_t)strlen(header);
    return TM_OK;
}

/* The identity of a fresh study into study.json (temp file + rename). */
static tm_status write_identity(const tm_study *st, const char *path, tm_error *err)
{
    cJSON *id = study_identity(st);
    char *text = id ? cJSON_Print(id) : NULL;
    cJSON_Delete(id);
    if (!text)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    size_t tl = strlen(text);
    char *t2 = realloc(text, tl + 2);
    if (!t2) {
        free(text);
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    }
    strcpy(t2 + tl, "\n");
    tm_status s = write_text_atomic(path, t2, err);
    free(t2);
    return s;
}

tm_status mc_outputs_open(mc_run *r, tm_error *err)
{
    tm_study *st = r->st;
    char p_study[4200], p_trials[4200], p_fail[4200];
    size_t created = 0;
    tm_status s = mkdir_p(st->dir, &created, err);
    if (s != TM_OK)
        return s;
    join(p_study, sizeof p_study, st->dir, f_study);
    join(p_trials, sizeof p_trials, st->dir, f_trials);
    join(p_fail, sizeof p_fail, st->dir, f_fail);
    r->dir_fd = open(st->dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (r->dir_fd < 0) {
        int e = errno;
        rmdir_created(st->dir, created);
        return tm_error_set(err, path_status(e), "cannot open output directory '%s': %s",
                            st->dir, strerror(e));
    }
    int dfd = r->dir_fd;
    if ((s = lock_dir(st, dfd, err)) != TM_OK) {
        rmdir_created(st->dir, created);
        return s;
    }
    dir_scan ds;
    if ((s = scan_dir(st, dfd, st->force ? 1 : 0, &ds, err)) != TM_OK)
        return s;
    if (ds.n_study && !st->resume)
        return tm_error_set(err, TM_EINVAL, "output directory '%s' already holds the files of a "
                            "study (%s): resume it to finish that study, force to replace it "
                            "(terramc run --resume / --force), or choose another directory",
                            st->dir, ds.list);
    char *header = csv_header(st);
    if (!header)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    int fresh = 0;
    if (st->resume && !ds.have_study && ds.have_trials) {
        s = tm_error_set(err, TM_EINVAL, "cannot resume: '%s' exists but '%s' is missing, so "
                         "the configuration cannot be checked", p_trials, p_study);
    } else if (st->resume && ds.have_study) {
        /* every check first (identity, both journals parse), then the changes: nothing is
         * touched by a refused resume */
        s = verify_identity(st, dfd, p_study, err);
        int have_fail = faccessat(dfd, f_fail, F_OK, AT_SYMLINK_NOFOLLOW) == 0;
        if (s == TM_OK && ds.have_trials)
            s = load_journal(r, dfd, f_trials, p_trials, header, load_row, &r->csv_fd,
                             &r->csv_len, err);
        if (s == TM_OK && have_fail)
            s = load_journal(r, dfd, f_fail, p_fail, fail_header, load_failure, &r->fail_fd,
                             &r->fail_len, err);
        /* this study: its derived files (summary, trajectories, figures) are made again */
        dir_scan d2;
        if (s == TM_OK)
            s = scan_dir(st, dfd, 2, &d2, err);
        if (s == TM_OK)
            s = ds.have_trials ? journal_repair(r->csv_fd, p_trials, header, &r->csv_len, err)
                               : create_journal(dfd, f_trials, p_trials, header, &r->csv_fd,
                                                &r->csv_len, err);
        if (s == TM_OK)
            s = have_fail ? journal_repair(r->fail_fd, p_fail, fail_header, &r->fail_len, err)
                          : create_journal(dfd, f_fail, p_fail, fail_header, &r->fail_fd,
                                           &r->fail_len, err);
        if (s == TM_OK) {
            sort_failures(r);
            for (uint64_t i = 0; i < r->cap; i++) {
                if (r->state[i] == MC_FAILED && !has_failure(r, i))
                    r->state[i] = MC_PENDING; /* message lost: run it again */
                if (r->state[i] != MC_PENDING)
                    r->resumed++;
                if (r->state[i] == MC_FAILED)
                    r->failed_before++;
            }
        }
    } else {
        /* a fresh start: a resume without study files removes the stray ones first */
        fresh = 1;
        dir_scan d2;
        if (ds.n_study)
            s = scan_dir(st, dfd, 1, &d2, err);
        if (s == TM_OK)
            s = write_identity(st, p_study, err);
        if (s == TM_OK)
            s = create_journal(dfd, f_trials, p_trials, header, &r->csv_fd, &r->csv_len, err);
        if (s == TM_OK)
            s = create_journal(dfd, f_fail, p_fail, fail_header, &r->fail_fd, &r->fail_len, err);
    }
    free(header);
    if (s != TM_OK && fresh) {
        /* nothing of a study that never started stays behind */
        mc_outputs_close(r);
        unlinkat(dfd, f_fail, 0);
        unlinkat(dfd, f_trials, 0);
        unlinkat(dfd, f_study, 0);
        if (created) {
            mc_lock_release(st);
            rmdir_created(st->dir, created);
        }
    }
    return s;
}

void mc_outputs_sync(mc_run *r)
{
    if (r->csv_fd >= 0)
        (void)fdatasync(r->csv_fd);
    if (r->fail_fd >= 0)
        (void)fdatasync(r->fail_fd);
}

void mc_outputs_close(mc_run *r)
{
    if (r->csv_fd >= 0)
        close(r->csv_fd);
    if (r->fail_fd >= 0)
        close(r->fail_fd);
    r->csv_fd = r->fail_fd = -1;
}

tm_status mc_outputs_finish(mc_run *r, const char *summary, tm_error *err)
{
    const tm_study *st = r->st;
    char path[4200];
    /* the journals must be on disk before the summary says the study is complete (a full
     * disk may only show here, with delayed allocation) */
    int fds[2] = {r->csv_fd, r->fail_fd};
    const char *names[2] = {f_trials, f_fail};
    for (int k = 0; k < 2; k++)
        if (fds[k] >= 0 && fdatasync(fds[k]) != 0 && errno != EINVAL && errno != EROFS) {
            int e = errno;
            join(path, sizeof path, st->dir, names[k]);
            mc_outputs_close(r);
            return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(e));
        }
    mc_outputs_close(r);
    /* failures.csv: every failure of the journal, sorted by trial */
    sort_failures(r);
    join(path, sizeof path, st->dir, f_fail);
    tm_atomic_file f;
    tm_status s = tm_atomic_open(&f, path, err);
    if (s != TM_OK)
        return s;
    fputs(fail_header, f.fp);
    char line[64 + 2 * MC_MSG_LEN];
    for (size_t i = 0; i < r->nfails; i++) {
        mc_format_failure(st, r->fails[i].trial, r->fails[i].msg, line, sizeof line);
        fputs(line, f.fp);
    }
    /* (a write error is sticky in the stream: tm_atomic_commit reports it) */
    s = tm_atomic_commit(&f, err);
    if (s != TM_OK)
        return s;
    join(path, sizeof path, st->dir, f_summary);
    return write_text_atomic(path, summary, err);
}
