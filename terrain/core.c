/*
 * core.c — status names, error records, Philox streams and atomic file output.
 *
 * terrain/ is the bottom layer of terramc (terrain <- vehicle <- montecarlo), so the few
 * utilities every layer needs live here: they know nothing about roads.
 *
 * Random numbers: Random123 Philox4x64-10 (Salmon et al., SC'11), used through its C
 * header; the u01 conversion is Random123's u01fixedpt.
 */
#include "terramc/core.h"
#include "terramc/terrain.h"
#include "input_util.h"

#include <Random123/philox.h>
#include <Random123/u01fixedpt.h>

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <sys/stat.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

const char *tm_strerror(tm_status status)
{
    switch (status) {
    case TM_OK: return "success";
    case TM_EINVAL: return "invalid argument";
    case TM_ENOMEM: return "out of memory";
    case TM_ELIMIT: return "resource limit exceeded";
    case TM_EIO: return "input/output error";
    case TM_EFORMAT: return "malformed input";
    case TM_ESOLVER: return "solver failure";
    case TM_EINTERNAL: return "internal error";
    case TM_ECANCELED: return "cancelled";
    }
    return "unknown status";
}

void tm_error_clear(tm_error *err)
{
    if (err) {
        err->status = TM_OK;
        err->message[0] = '\0';
    }
}

tm_status tm_error_set(tm_error *err, tm_status status, const char *fmt, ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
        err->status = status;
    }
    return status;
}

/* ------------------------------------------------------------------ Philox streams */

void tm_rng_init(tm_rng *rng, uint64_t seed, uint64_t trial, uint64_t stream)
{
    rng->key[0] = seed;
    rng->key[1] = trial;
    rng->ctr[0] = stream;
    rng->ctr[1] = 0;
    rng->ctr[2] = 0;
    rng->ctr[3] = 0;
    rng->pos = 4;
}

uint64_t tm_rng_u64(tm_rng *rng)
{
    if (rng->pos >= 4) {
        philox4x64_ctr_t c = {{rng->ctr[0], rng->ctr[1], rng->ctr[2], rng->ctr[3]}};
        philox4x64_key_t k = {{rng->key[0], rng->key[1]}};
        philox4x64_ctr_t r = philox4x64(c, k);
        memcpy(rng->buf, r.v, sizeof rng->buf);
        rng->ctr[1]++;
        rng->pos = 0;
    }
    return rng->buf[rng->pos++];
}

double tm_rng_uniform(tm_rng *rng)
{
    return u01fixedpt_closed_open_64_double(tm_rng_u64(rng));
}

double tm_rng_uniform_open(tm_rng *rng)
{
    return u01fixedpt_open_open_64_double(tm_rng_u64(rng));
}

/* ------------------------------------------------------------------ atomic files */

/* What a file type is called in a message. */
static const char *file_kind(mode_t m)
{
    if (S_ISDIR(m))
        return "a directory";
    if (S_ISCHR(m))
        return "a character device";
    if (S_ISBLK(m))
        return "a block device";
    if (S_ISFIFO(m))
        return "a FIFO";
    if (S_ISSOCK(m))
        return "a socket";
    return "not a regular file";
}

/* errno values of creating a file that say the path cannot be used (bad input), as opposed
 * to a failure of the machine (no space, I/O error, too many open files, ...). */
static int path_errno(int e)
{
    return e == EACCES || e == EPERM || e == EROFS || e == ENOENT || e == ENOTDIR ||
           e == EISDIR || e == ELOOP || e == ENAMETOOLONG || e == ETXTBSY;
}

/* The temporary name "<dir>/.<base>.XXXXXX" of path into tmp (len >= strlen(path) + 16);
 * NULL when path ends in '/', else the base name. */
static const char *temp_name(const char *path, char *tmp)
{
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    if (!*base)
        return NULL;
    size_t dirlen = (size_t)(base - path); /* includes the '/' */
    size_t baselen = strlen(base);
    memcpy(tmp, path, dirlen);
    tmp[dirlen] = '.';
    memcpy(tmp + dirlen + 1, base, baselen);
    memcpy(tmp + dirlen + 1 + baselen, ".XXXXXX", 8);
    return base;
}

/* What is at an output path now: TM_OK when nothing or a regular file is there, else a
 * message with status st. */
static tm_status check_target(const char *path, tm_status st, tm_error *err)
{
    struct stat sb;
    if (stat(path, &sb) != 0)
        return TM_OK;
    if (S_ISDIR(sb.st_mode))
        return tm_error_set(err, st, "output '%s' is a directory; expected a file name", path);
    if (!S_ISREG(sb.st_mode))
        return tm_error_set(err, st, "output '%s' is %s; expected a regular file (outputs "
                            "are replaced as a whole)", path, file_kind(sb.st_mode));
    return TM_OK;
}

tm_status tm_atomic_check_path(const char *path, tm_error *err)
{
    char tmp[sizeof ((tm_atomic_file *)0)->tmp];
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "empty output path");
    if (strlen(path) + 16 >= sizeof tmp)
        return tm_error_set(err, TM_EINVAL, "output path too long (%zu characters, at most %zu)",
                            strlen(path), sizeof tmp - 16);
    if (!temp_name(path, tmp))
        return tm_error_set(err, TM_EINVAL, "output path '%s' names a directory, not a file", path);
    tm_status st = check_target(path, TM_EINVAL, err);
    if (st != TM_OK)
        return st;
    if (access(path, F_OK) == 0 && access(path, W_OK) != 0 &&
        (errno == EACCES || errno == EPERM || errno == EROFS)) {
        int e = errno;
        return tm_error_set(err, TM_EINVAL, "output '%s' is read-only (%s); make it writable or "
                            "choose another name", path, strerror(e));
    }
    /* The directory: create (and remove) a temporary the way tm_atomic_open will. */
    int fd = mkstemp(tmp);
    if (fd < 0) {
        int e = errno;
        return tm_error_set(err, path_errno(e) ? TM_EINVAL : e == ENOMEM ? TM_ENOMEM : TM_EIO,
                            "cannot write '%s': %s", path, strerror(e));
    }
    close(fd);
    unlink(tmp);
    return TM_OK;
}

tm_status tm_atomic_open(tm_atomic_file *f, const char *path, tm_error *err)
{
    memset(f, 0, sizeof *f);
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "empty output path");
    if (strlen(path) + 16 >= sizeof f->tmp)
        return tm_error_set(err, TM_EINVAL, "output path too long (%zu characters, at most %zu)",
                            strlen(path), sizeof f->tmp - 16);
    snprintf(f->path, sizeof f->path, "%s", path);
    /* The temporary lives in the target's directory so that rename() is atomic. */
    if (!temp_name(path, f->tmp)) {
        f->tmp[0] = '\0';
        return tm_error_set(err, TM_EINVAL, "output path '%s' names a directory, not a file", path);
    }
    /* rename() fails only at the end on a directory, and would replace a device node or a
     * FIFO: refuse those now. */
    tm_status st = check_target(path, TM_EIO, err);
    if (st != TM_OK) {
        f->tmp[0] = '\0';
        return st;
    }
    int fd = mkstemp(f->tmp);
    if (fd < 0) {
        int e = errno;
        f->tmp[0] = '\0';
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(e));
    }
    /* mkstemp creates 0600; give the file the usual permissions under the umask. */
    mode_t um = umask(0);
    umask(um);
    (void)fchmod(fd, 0666 & ~um);
    f->fp = fdopen(fd, "w");
    if (!f->fp) {
        int e = errno;
        close(fd);
        unlink(f->tmp);
        f->tmp[0] = '\0';
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path, strerror(e));
    }
    return TM_OK;
}

/* Flush, fsync and close f's stream; 0, or the errno of the first failure (EIO when the
 * stream's error flag was set without one). */
static int atomic_finish(tm_atomic_file *f)
{
    /* After a failed write the data stays buffered, so this flush fails again and errno
     * then holds the reason (errno from the first failure may have been overwritten since). */
    int e = 0;
    errno = 0;
    if (fflush(f->fp) != 0)
        e = errno ? errno : EIO;
    else if (ferror(f->fp))
        e = EIO;
    if (!e && fsync(fileno(f->fp)) != 0)
        e = errno ? errno : EIO;
    errno = 0;
    if (fclose(f->fp) != 0 && !e)
        e = errno ? errno : EIO;
    f->fp = NULL;
    return e;
}

tm_status tm_atomic_commit(tm_atomic_file *f, tm_error *err)
{
    if (!f->fp)
        return tm_error_set(err, TM_EINTERNAL, "atomic file '%s' is not open", f->path);
    return tm_atomic_commit_all(f, 1, err);
}

tm_status tm_atomic_commit_all(tm_atomic_file *files, size_t n, tm_error *err)
{
    /* Phase 1: every temporary file complete and on disk, before any is renamed. */
    tm_status st = TM_OK;
    for (size_t k = 0; k < n; k++) {
        tm_atomic_file *f = &files[k];
        if (!f->fp) {
            if (f->tmp[0] && st == TM_OK)
                st = tm_error_set(err, TM_EINTERNAL, "atomic file '%s' is not open", f->path);
            continue;
        }
        int e = atomic_finish(f);
        if (e && st == TM_OK)
            st = tm_error_set(err, TM_EIO, "cannot write '%s': %s", f->path, strerror(e));
    }
    if (st != TM_OK) {
        for (size_t k = 0; k < n; k++)
            tm_atomic_abort(&files[k]);
        return st;
    }
    /* Phase 2: rename them all. A file that is replaced keeps a hard link to its old
     * contents until the end, so that a failed rename (which the checks at open time make
     * unlikely) can put back every file renamed before it: all or nothing. */
    enum { BAK_NONE, BAK_LINK, BAK_NEW };
    char (*bak)[sizeof files->tmp + 8] = n ? calloc(n, sizeof *bak) : NULL;
    unsigned char *kind = n ? calloc(n, 1) : NULL;
    if (n && (!bak || !kind)) {
        free(bak);
        free(kind);
        for (size_t k = 0; k < n; k++)
            tm_atomic_abort(&files[k]);
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    }
    size_t done = 0;
    for (; done < n; done++) {
        tm_atomic_file *f = &files[done];
        if (!f->tmp[0])
            continue;
        struct stat sb;
        kind[done] = BAK_NEW;
        if (lstat(f->path, &sb) == 0) {
            kind[done] = BAK_NONE;
            snprintf(bak[done], sizeof bak[done], "%s.old", f->tmp);
            if (link(f->path, bak[done]) == 0)
                kind[done] = BAK_LINK;
        }
        if (rename(f->tmp, f->path) != 0) {
            int e = errno;
            st = tm_error_set(err, TM_EIO, "cannot write '%s': %s", f->path, strerror(e));
            if (kind[done] == BAK_LINK)
                unlink(bak[done]);
            break;
        }
        f->tmp[0] = '\0';
    }
    if (st != TM_OK) {
        for (size_t k = 0; k < done; k++) {
            if (kind[k] == BAK_LINK)
                rename(bak[k], files[k].path);
            else if (kind[k] == BAK_NEW)
                unlink(files[k].path);
        }
        for (size_t k = done; k < n; k++)
            tm_atomic_abort(&files[k]);
    } else {
        for (size_t k = 0; k < n; k++)
            if (kind[k] == BAK_LINK)
                unlink(bak[k]);
    }
    free(bak);
    free(kind);
    return st;
}

void tm_atomic_abort(tm_atomic_file *f)
{
    if (f->fp) {
        fclose(f->fp);
        f->fp = NULL;
    }
    if (f->tmp[0])
        unlink(f->tmp);
    f->tmp[0] = '\0';
}

/* ------------------------------------------------------------------ bounded input files */

/* A byte count as "1 GiB (1073741824 bytes)", "64 KiB (65536 bytes)" or "N bytes". */
static void size_text(long long b, char *buf, size_t len)
{
    static const char *const unit[] = {"GiB", "MiB", "KiB"};
    for (int k = 0; k < 3; k++) {
        long long u = 1LL << (30 - 10 * k);
        if (b >= u && b % u == 0) {
            snprintf(buf, len, "%lld %s (%lld bytes)", b / u, unit[k], b);
            return;
        }
    }
    snprintf(buf, len, "%lld bytes", b);
}

tm_status tm__input_too_large(const char *path, const char *what, long long max_bytes,
                              tm_error *err)
{
    char lim[64], q[600];
    size_text(max_bytes, lim, sizeof lim);
    tm_text_escape(path, q, sizeof q);
    return tm_error_set(err, TM_ELIMIT, "'%s' holds more than the limit of %s for %s", q, lim,
                        what);
}

tm_status tm__open_input(const char *path, const char *what, long long max_bytes, FILE **out,
                         tm_error *err)
{
    *out = NULL;
    char q[600]; /* the path as quoted in messages: control bytes escaped */
    tm_text_escape(path, q, sizeof q);
    /* O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer. */
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) {
        int e = errno;
        tm_status st = e == ENOMEM ? TM_ENOMEM : path_errno(e) ? TM_EINVAL : TM_EIO;
        return tm_error_set(err, st, "cannot read '%s': %s", q, strerror(e));
    }
    struct stat sb;
    if (fstat(fd, &sb) != 0) {
        int e = errno;
        close(fd);
        return tm_error_set(err, TM_EIO, "cannot read '%s': %s", q, strerror(e));
    }
    if (!S_ISREG(sb.st_mode)) {
        close(fd);
        return tm_error_set(err, TM_EINVAL, "'%s' is %s, not a regular file (expected %s)", q,
                            file_kind(sb.st_mode), what);
    }
    if ((long long)sb.st_size > max_bytes) {
        close(fd);
        char lim[64];
        size_text(max_bytes, lim, sizeof lim);
        return tm_error_set(err, TM_ELIMIT, "'%s' is %lld bytes, over the limit of %s for %s", q,
                            (long long)sb.st_size, lim, what);
    }
    int fl = fcntl(fd, F_GETFL);
    if (fl != -1)
        (void)fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
    FILE *fp = fdopen(fd, "rb");
    if (!fp) {
        int e = errno;
        close(fd);
        return tm_error_set(err, e == ENOMEM ? TM_ENOMEM : TM_EIO, "cannot read '%s': %s", q,
                            strerror(e));
    }
    *out = fp;
    return TM_OK;
}

tm_status tm_read_input_file(const char *path, const char *what, size_t max_bytes, char **text,
                             size_t *len, tm_error *err)
{
    *text = NULL;
    if (len)
        *len = 0;
    long long lim = max_bytes > (size_t)LLONG_MAX ? LLONG_MAX : (long long)max_bytes;
    FILE *fp = NULL;
    tm_status st = tm__open_input(path, what, lim, &fp, err);
    if (st != TM_OK)
        return st;
    char q[600];
    tm_text_escape(path, q, sizeof q);
    size_t n = 0, cap = 0;
    char *buf = NULL;
    for (;;) {
        if (n + 4096 + 1 > cap) {
            size_t nc = cap ? 2 * cap : 8192;
            char *nb = realloc(buf, nc);
            if (!nb) {
                free(buf);
                fclose(fp);
                return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", q);
            }
            buf = nb;
            cap = nc;
        }
        size_t got = fread(buf + n, 1, 4096, fp);
        n += got;
        /* counted as read, not as fstat saw it: a file that grows is caught */
        if (n > max_bytes) {
            free(buf);
            fclose(fp);
            return tm__input_too_large(path, what, lim, err);
        }
        if (got < 4096) {
            if (ferror(fp)) {
                int e = errno;
                free(buf);
                fclose(fp);
                return tm_error_set(err, TM_EIO, "cannot read '%s': %s", q, strerror(e));
            }
            break;
        }
    }
    fclose(fp);
    buf[n] = '\0';
    *text = buf;
    if (len)
        *len = n;
    return TM_OK;
}
