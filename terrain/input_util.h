/*
 * input_util.h — internal helper shared by the file readers of terrain/ (not installed).
 */
#ifndef TERRAMC_INPUT_UTIL_H
#define TERRAMC_INPUT_UTIL_H

#include <stdio.h>

#include "terramc/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Open path for reading as a regular file of at most max_bytes bytes (what names the
 * format in messages, e.g. "a profile CSV file"). Never blocks: a FIFO, a device, a socket
 * or a directory is refused without being read. Statuses: TM_EINVAL when the path cannot
 * be used (missing, not permitted, not a regular file), TM_ELIMIT when the file is larger
 * than max_bytes, TM_EIO / TM_ENOMEM when the machine fails. The reader must still count
 * the bytes it reads against max_bytes (a file may grow, and /proc files report size 0).
 */
tm_status tm__open_input(const char *path, const char *what, long long max_bytes, FILE **fp,
                         tm_error *err);

/** The "over the limit" message for a reader that has read more than max_bytes bytes. */
tm_status tm__input_too_large(const char *path, const char *what, long long max_bytes,
                              tm_error *err);

#ifdef __cplusplus
}
#endif

#endif
