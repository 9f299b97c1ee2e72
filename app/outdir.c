/*
 * outdir.c — staging the outputs of a command that writes a directory (trial, plot): every
 * file is written into a private staging directory first and moved into place only when all
 * are complete, so that a failure (bad input found late, a full disk) leaves the target as it
 * was, and the files are never written through a link or over a file the command does not
 * own.
 */
#include "cli.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int cli_errno_exit(int e)
{
    return e == ENOSPC || e == EDQUOT || e == EIO || e == ENOMEM || e == EMFILE || e == ENFILE
               ? TM_EXIT_FAIL
               : TM_EXIT_USAGE;
}

int cli_stage_create(const char *parent, const char *name, char *stage, size_t len)
{
    if (snprintf(stage, len, "%s/.%s.XXXXXX", parent, name) >= (int)len) {
        errno = ENAMETOOLONG;
        return -1;
    }
    if (!mkdtemp(stage))
        return -1;
    /* mkdtemp makes 0700: give it the permissions of a directory made by mkdir */
    mode_t um = umask(0);
    umask(um);
    (void)chmod(stage, 0777 & ~um);
    return 0;
}

void cli_stage_remove(const char *stage)
{
    DIR *d = opendir(stage);
    if (d) {
        struct dirent *de;
        while ((de = readdir(d))) {
            char p[4608];
            if (!strcmp(de->d_name, ".") || !strcmp(de->d_name, ".."))
                continue;
            snprintf(p, sizeof p, "%s/%s", stage, de->d_name);
            unlink(p);
        }
        closedir(d);
    }
    rmdir(stage);
}

int cli_stage_clash(const char *stage, const char *dir, char *name, size_t len)
{
    DIR *d = opendir(stage);
    if (!d)
        return 0;
    int clash = 0;
    struct dirent *de;
    while (!clash && (de = readdir(d))) {
        char src[4608], dst[4608];
        struct stat sb;
        snprintf(src, sizeof src, "%s/%s", stage, de->d_name);
        if (lstat(src, &sb) != 0 || !S_ISREG(sb.st_mode))
            continue;
        snprintf(dst, sizeof dst, "%s/%s", dir, de->d_name);
        if (lstat(dst, &sb) == 0) {
            clash = 1;
            snprintf(name, len, "%s", de->d_name);
        }
    }
    closedir(d);
    return clash;
}

int cli_stage_commit(const char *stage, const char *dir, char *failed, size_t len)
{
    DIR *d = opendir(stage);
    if (!d) {
        snprintf(failed, len, "%s", stage);
        return -1;
    }
    int rc = 0;
    struct dirent *de;
    while (rc == 0 && (de = readdir(d))) {
        char src[4608], dst[4608];
        struct stat sb;
        snprintf(src, sizeof src, "%s/%s", stage, de->d_name);
        if (lstat(src, &sb) != 0 || !S_ISREG(sb.st_mode))
            continue;
        snprintf(dst, sizeof dst, "%s/%s", dir, de->d_name);
        if (rename(src, dst) != 0) {
            int e = errno;
            snprintf(failed, len, "%s", dst);
            errno = e;
            rc = -1;
        }
    }
    int e = errno;
    closedir(d);
    errno = e;
    return rc;
}

void cli_unstage_paths(char *msg, size_t len, const char *stage, const char *dir)
{
    char out[1024];
    size_t n = 0, sl = strlen(stage), dl = strlen(dir);
    for (const char *p = msg; *p && n + 1 < sizeof out;) {
        if (sl && !strncmp(p, stage, sl)) {
            size_t k = dl < sizeof out - 1 - n ? dl : sizeof out - 1 - n;
            memcpy(out + n, dir, k);
            n += k;
            p += sl;
        } else {
            out[n++] = *p++;
        }
    }
    if (n >= len)
        n = len - 1;
    memcpy(msg, out, n);
    msg[n] = '\0';
}
