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

#include <Random123/philox.h>
#include <Random123/u01fixedpt.h>

#include <errno.h>
#include <fcntl.h>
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

tm_status tm_atomic_open(tm_atomic_file *f, const char *path, tm_error *err)
{
    memset(f, 0, sizeof *f);
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "empty output path");
    if (strlen(path) + 16 >= sizeof f->tmp)
        return tm_error_set(err, TM_EINVAL, "output path too long (%zu characters, at most %zu)",
                            strlen(path), sizeof f->tmp - 16);
    snprintf(f->path, sizeof f->path, "%s", path);
    /* The temporary lives in the target's directory so that rename() is atomic:
     * "<dir>/.<base>.XXXXXX". */
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    if (!*base)
        return tm_error_set(err, TM_EINVAL, "output path '%s' names a directory, not a file", path);
    size_t dirlen = (size_t)(base - path); /* includes the '/' */
    size_t baselen = strlen(base);
    memcpy(f->tmp, path, dirlen);
    f->tmp[dirlen] = '.';
    memcpy(f->tmp + dirlen + 1, base, baselen);
    memcpy(f->tmp + dirlen + 1 + baselen, ".XXXXXX", 8);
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

tm_status tm_atomic_commit(tm_atomic_file *f, tm_error *err)
{
    if (!f->fp)
        return tm_error_set(err, TM_EINTERNAL, "atomic file '%s' is not open", f->path);
    int bad = ferror(f->fp);
    if (fflush(f->fp) != 0)
        bad = 1;
    if (!bad && fsync(fileno(f->fp)) != 0)
        bad = 1;
    int e = errno;
    if (fclose(f->fp) != 0)
        bad = 1;
    f->fp = NULL;
    if (bad) {
        unlink(f->tmp);
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", f->path,
                            e ? strerror(e) : "write error");
    }
    if (rename(f->tmp, f->path) != 0) {
        e = errno;
        unlink(f->tmp);
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", f->path, strerror(e));
    }
    return TM_OK;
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
