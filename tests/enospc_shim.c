/*
 * enospc_shim.c — a full disk for the tests, by LD_PRELOAD: after TM_ENOSPC_AFTER bytes have
 * been written to regular files (all files of the process together), every further write to
 * a regular file fails with ENOSPC; the write that crosses the limit is short (as on a disk
 * that fills up), the next one fails. Pipes, terminals and /dev/null are not counted (stderr
 * stays readable).
 *
 * glibc's stdio writes through an internal write() that LD_PRELOAD cannot replace, so the
 * streams a program opens for writing (fopen, fdopen) are handed out as fopencookie(3) streams
 * whose output goes through write() below; fileno() of such a stream is its descriptor.
 *
 *   LD_PRELOAD=build/tests/enospc_shim.so TM_ENOSPC_AFTER=4096 build/terramc run ...
 *
 * Under AddressSanitizer add ASAN_OPTIONS=verify_asan_link_order=0 (the shim comes first).
 * Without TM_ENOSPC_AFTER the shim does nothing.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

static pthread_mutex_t mu = PTHREAD_MUTEX_INITIALIZER;
static long long left = -2; /* -2: not read yet, -1: no limit */

static ssize_t (*real_write)(int, const void *, size_t);
static ssize_t (*real_pwrite)(int, const void *, size_t, off_t);
static ssize_t (*real_writev)(int, const struct iovec *, int);
static FILE *(*real_fdopen)(int, const char *);
static FILE *(*real_fopen)(const char *, const char *);
static int (*real_fileno)(FILE *);

static void init(void)
{
    if (!real_write) {
        real_write = (ssize_t(*)(int, const void *, size_t))dlsym(RTLD_NEXT, "write");
        real_pwrite = (ssize_t(*)(int, const void *, size_t, off_t))dlsym(RTLD_NEXT, "pwrite");
        real_writev = (ssize_t(*)(int, const struct iovec *, int))dlsym(RTLD_NEXT, "writev");
        real_fdopen = (FILE * (*)(int, const char *)) dlsym(RTLD_NEXT, "fdopen");
        real_fopen = (FILE * (*)(const char *, const char *)) dlsym(RTLD_NEXT, "fopen");
        real_fileno = (int (*)(FILE *))dlsym(RTLD_NEXT, "fileno");
    }
}

/* Bytes of n that may go to fd now (n when fd is not a regular file or there is no limit). */
static size_t allow(int fd, size_t n)
{
    struct stat sb;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode))
        return n;
    pthread_mutex_lock(&mu);
    if (left == -2) {
        const char *v = getenv("TM_ENOSPC_AFTER");
        left = v && *v ? atoll(v) : -1;
    }
    size_t a = n;
    if (left >= 0) {
        a = (unsigned long long)left < n ? (size_t)left : n;
        left -= (long long)a;
    }
    pthread_mutex_unlock(&mu);
    return a;
}

ssize_t write(int fd, const void *buf, size_t n)
{
    init();
    size_t a = allow(fd, n);
    if (a == 0 && n > 0) {
        errno = ENOSPC;
        return -1;
    }
    return real_write(fd, buf, a);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t off)
{
    init();
    size_t a = allow(fd, n);
    if (a == 0 && n > 0) {
        errno = ENOSPC;
        return -1;
    }
    return real_pwrite(fd, buf, a, off);
}

ssize_t writev(int fd, const struct iovec *iov, int cnt)
{
    init();
    if (!getenv("TM_ENOSPC_AFTER"))
        return real_writev(fd, iov, cnt);
    /* the parts one by one through write() (short at the limit, then ENOSPC) */
    ssize_t done = 0;
    for (int i = 0; i < cnt; i++) {
        ssize_t w = write(fd, iov[i].iov_base, iov[i].iov_len);
        if (w < 0)
            return done ? done : -1;
        done += w;
        if ((size_t)w < iov[i].iov_len)
            break;
    }
    return done;
}

/* ---- stdio streams for writing: cookies whose output goes through write() above */

#define MAX_STREAMS 512
static struct {
    FILE *fp;
    int fd;
} streams[MAX_STREAMS];

static ssize_t ck_write(void *c, const char *buf, size_t n)
{
    int fd = (int)(intptr_t)c;
    size_t done = 0;
    while (done < n) {
        ssize_t w = write(fd, buf + done, n - done);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return 0; /* an error (errno set) */
        }
        done += (size_t)w;
    }
    return (ssize_t)done;
}

static ssize_t ck_read(void *c, char *buf, size_t n)
{
    return read((int)(intptr_t)c, buf, n);
}

static int ck_seek(void *c, off64_t *pos, int whence)
{
    off_t r = lseek((int)(intptr_t)c, (off_t)*pos, whence);
    if (r < 0)
        return -1;
    *pos = r;
    return 0;
}

static int ck_close(void *c)
{
    int fd = (int)(intptr_t)c;
    pthread_mutex_lock(&mu);
    for (int i = 0; i < MAX_STREAMS; i++)
        if (streams[i].fp && streams[i].fd == fd)
            streams[i].fp = NULL;
    pthread_mutex_unlock(&mu);
    return close(fd);
}

static int writing(const char *mode)
{
    return strchr(mode, 'w') || strchr(mode, 'a') || strchr(mode, '+');
}

static FILE *wrap(int fd, const char *mode)
{
    cookie_io_functions_t io = {ck_read, ck_write, ck_seek, ck_close};
    FILE *fp = fopencookie((void *)(intptr_t)fd, mode, io);
    if (!fp)
        return NULL;
    pthread_mutex_lock(&mu);
    for (int i = 0; i < MAX_STREAMS; i++)
        if (!streams[i].fp) {
            streams[i].fp = fp;
            streams[i].fd = fd;
            break;
        }
    pthread_mutex_unlock(&mu);
    return fp;
}

FILE *fdopen(int fd, const char *mode)
{
    init();
    if (!writing(mode) || !getenv("TM_ENOSPC_AFTER"))
        return real_fdopen(fd, mode);
    return wrap(fd, mode);
}

FILE *fopen(const char *path, const char *mode)
{
    init();
    if (!writing(mode) || !getenv("TM_ENOSPC_AFTER"))
        return real_fopen(path, mode);
    int flags = strchr(mode, '+') ? O_RDWR : O_WRONLY;
    if (mode[0] == 'w')
        flags |= O_CREAT | O_TRUNC;
    else if (mode[0] == 'a')
        flags |= O_CREAT | O_APPEND;
    if (mode[0] == 'r')
        flags = O_RDWR;
    if (strchr(mode, 'x'))
        flags |= O_EXCL;
    if (strchr(mode, 'e'))
        flags |= O_CLOEXEC;
    int fd = open(path, flags, 0666);
    if (fd < 0)
        return NULL;
    FILE *fp = wrap(fd, mode);
    if (!fp)
        close(fd);
    return fp;
}

FILE *fopen64(const char *path, const char *mode)
{
    return fopen(path, mode);
}

int fileno(FILE *fp)
{
    init();
    pthread_mutex_lock(&mu);
    for (int i = 0; i < MAX_STREAMS; i++)
        if (streams[i].fp == fp) {
            int fd = streams[i].fd;
            pthread_mutex_unlock(&mu);
            return fd;
        }
    pthread_mutex_unlock(&mu);
    return real_fileno(fp);
}
