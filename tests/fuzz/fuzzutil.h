/*
 * fuzzutil.h — what the fuzz harnesses of tests/fuzz/ share (tests/fuzz/README.md).
 *
 * Every harness defines LLVMFuzzerInitialize (set-up once per process) and
 * LLVMFuzzerTestOneInput (one input). They are linked either with libFuzzer (`make fuzz`,
 * clang -fsanitize=fuzzer) or, renamed by the preprocessor to fuzz_NAME_init / fuzz_NAME_one,
 * into the corpus replay test tests/test_fuzz_corpus.c (`make check`, gcc).
 *
 * Files: the readers under test take paths, so a harness writes its input into a private
 * directory $TMPDIR/terramc-fuzz-XXXXXX (TMPDIR default /tmp) created on first use and
 * removed with everything in it when the process exits normally; each harness removes the
 * files of one input before it returns. Nothing is written anywhere else.
 *
 * A failure of the harness itself (no temp directory, a write to it failing, an example file
 * missing) is not a finding: fz_die() prints the reason and aborts, which libFuzzer reports
 * as a crash whose stack names fz_die.
 */
#ifndef TERRAMC_FUZZUTIL_H
#define TERRAMC_FUZZUTIL_H

#include "terramc/core.h"

#include <stddef.h>
#include <stdint.h>

/** Print "fuzz harness: <message>" on stderr and abort (a harness failure, not a finding). */
void fz_die(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2), noreturn))
#endif
    ;

/** The private directory (created on first call, removed at exit). */
const char *fz_dir(void);

/** fz_dir()/name into buf (fz_die when it does not fit). */
void fz_path(const char *name, char *buf, size_t len);

/** Write data[0..len) to fz_dir()/name (its parent directories created); the full path
 *  into path (may be NULL). */
void fz_write(const char *name, const void *data, size_t len, char *path, size_t plen);

/** Remove fz_dir()/name and, when it is a directory, everything under it (no error when it
 *  does not exist). */
void fz_remove(const char *name);

/** Copy every regular file of the source tree's directory srcdir (relative to the source
 *  tree, e.g. "examples/vehicles") whose name ends in suffix into fz_dir()/dest. Returns
 *  the number copied (fz_die when the directory cannot be read or holds none). */
size_t fz_copy_dir(const char *srcdir, const char *suffix, const char *dest);

/** The source tree: $TM_SOURCE_DIR, else the directory the harness was compiled in
 *  (TM_FUZZ_SRCDIR, set by the Makefile). */
const char *fz_source_dir(void);

/** A NUL-terminated malloc'ed copy of data[0..len) (fz_die when out of memory). */
char *fz_strndup(const void *data, size_t len);

/**
 * Check the error contract of a library call that returned s with err: a failure carries
 * the same status in err and a non-empty, NUL-terminated message; a success an empty one.
 * A breach aborts (a finding: the CLI would print nothing useful). what names the call.
 */
void fz_check_error(tm_status s, const tm_error *err, const char *what);

/**
 * The parts of a text input: lines that are exactly a marker ("--set", "--file", ...) split
 * the input; part 0 is the text before the first marker line. fz_split finds the first line
 * exactly equal to marker in [data, data + len) and returns the offset of that line's start
 * (len when there is none) and, in *next, the offset just after the marker line.
 */
size_t fz_split(const uint8_t *data, size_t len, const char *marker, size_t *next);

#endif
