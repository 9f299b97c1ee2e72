"""The compiled binding (cffi API mode), the exception classes and the small helpers every
module of the package shares: errors from tm_error, configurations from INI paths or dicts,
numpy arrays as C buffers."""
import os

import numpy as np

try:
    from terramc._terramc import ffi, lib
except ImportError as e:  # pragma: no cover - a clear message instead of a bare ImportError
    raise ImportError(
        "terramc: the compiled binding terramc._terramc is missing or cannot load "
        "libterramc.so.0 (%s); build it with `make python` in the terramc tree, or "
        "`pip install --no-build-isolation ./python` (docs/python.md)" % e) from e

__all__ = [
    "Error", "InvalidArgument", "OutOfMemory", "LimitExceeded", "FileError", "FormatError",
    "SolverError", "InternalError", "Cancelled",
]


class Error(Exception):
    """A failure reported by libterramc.

    Attributes:
        status: the library's status name, e.g. "invalid argument" (tm_strerror).
        code: the tm_status number (1 TM_EINVAL ... 8 TM_ECANCELED).
        message: the library's one-line message (str(err) is the same text) -- the message
            `terramc CMD` prints after "terramc CMD: " for the same input.
    Subclasses per status: InvalidArgument (also a ValueError), OutOfMemory (MemoryError),
    LimitExceeded, FileError (OSError), FormatError (ValueError), SolverError, InternalError,
    Cancelled.
    """

    code = None

    def __init__(self, message, code=None):
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.status = ffi.string(lib.tm_strerror(self.code)).decode() if self.code else ""


class InvalidArgument(Error, ValueError):
    """TM_EINVAL: a value outside its valid range (the message names it and the range)."""
    code = lib.TM_EINVAL


class OutOfMemory(Error, MemoryError):
    """TM_ENOMEM: memory allocation failed."""
    code = lib.TM_ENOMEM


class LimitExceeded(Error):
    """TM_ELIMIT: the request exceeds a configured resource limit (e.g. max_memory)."""
    code = lib.TM_ELIMIT


class FileError(Error, OSError):
    """TM_EIO: a file could not be read or written."""
    code = lib.TM_EIO


class FormatError(Error, ValueError):
    """TM_EFORMAT: an input file is malformed (the message names file and line)."""
    code = lib.TM_EFORMAT


class SolverError(Error):
    """TM_ESOLVER: a numerical solver failed."""
    code = lib.TM_ESOLVER


class InternalError(Error):
    """TM_EINTERNAL: an internal invariant was violated (a bug in terramc)."""
    code = lib.TM_EINTERNAL


class Cancelled(Error):
    """TM_ECANCELED: the operation was cancelled on request (Study.cancel())."""
    code = lib.TM_ECANCELED


for _c in [Error, InvalidArgument, OutOfMemory, LimitExceeded, FileError, FormatError,
           SolverError, InternalError, Cancelled]:
    _c.__module__ = "terramc"  # tracebacks say terramc.InvalidArgument

_BY_CODE = {c.code: c for c in (InvalidArgument, OutOfMemory, LimitExceeded, FileError,
                                FormatError, SolverError, InternalError, Cancelled)}


def error_for(status, message):
    """The exception for a tm_status and a message (the status name when it is empty)."""
    status = int(status)
    if not message:
        message = ffi.string(lib.tm_strerror(status)).decode()
    cls = _BY_CODE.get(status, Error)
    return cls(message) if cls is not Error else Error(message, status)


def new_error():
    """A cleared tm_error to pass to the library."""
    return ffi.new("tm_error *")


_MEMORY_TAIL = "raise the memory limit"


def check(status, err=None, limit_hint=None):
    """Raise the exception of status (with err's message) unless it is TM_OK.

    limit_hint: the keyword that sets the memory limit of the call (e.g. "max_memory (MiB)").
    The library's memory-limit messages end in "raise the memory limit" and name no option;
    the CLI appends "with --max-memory MiB", the package appends "with " + limit_hint."""
    if status != lib.TM_OK:
        msg = ffi.string(err.message).decode("utf-8", "replace") if err is not None else ""
        if limit_hint and status == lib.TM_ELIMIT and msg.endswith(_MEMORY_TAIL):
            msg += " with " + limit_hint
        raise error_for(status, msg)


def cstr(s):
    """A Python str (or os.PathLike) as bytes for a const char * argument."""
    if isinstance(s, bytes):
        return s
    return os.fsencode(s) if isinstance(s, os.PathLike) else str(s).encode()


def pystr(p):
    """A const char * as str ('' for NULL)."""
    return ffi.string(p).decode("utf-8", "replace") if p != ffi.NULL else ""


def value_text(v):
    """A configuration value as the INI text the library parses: numbers in the shortest form
    that reads back exactly (repr), booleans as 1/0, everything else as str()."""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _free_config(cfg):
    lib.tm_config_free(cfg)


def load_config(config, set=None):
    """A tm_config (garbage-collected cdata) from an INI path or a dict of sections.

    config: path of an INI file (str or os.PathLike; a [vehicle] file = ... include is
        resolved relative to it), or a dict {section: {key: value}} (values as in the INI:
        numbers, strings, distributions such as "normal(1.5, 0.05)"; a list repeats the key,
        e.g. {"study": {"criterion": ["x <= 6", "x >= -6"]}}). In a dict, a
        [vehicle] file is read first and relative to the current directory, as a relative
        .tir path is; messages name such values "config".
    set: optional dict {"section.key": value} or iterable of "section.key=value" strings,
        applied after config exactly as `--set` does.
    """
    err = new_error()
    pp = ffi.new("tm_config **")
    if isinstance(config, dict):
        vehicle = config.get("vehicle", {}) or {}
        vfile = vehicle.get("file")
        if vfile is not None:
            # the vehicle file's entries first, so the dict's [vehicle] keys override them
            check(lib.tm_config_load(cstr(vfile), pp, err), err)
            cfg = ffi.gc(pp[0], _free_config)
            for i in range(lib.tm_config_count(cfg)):
                sec = ffi.new("const char **")
                where = ffi.new("const char **")
                lib.tm_config_entry(cfg, i, sec, ffi.NULL, ffi.NULL, where)
                if pystr(sec[0]) != "vehicle":
                    raise FormatError("config: [vehicle] file: %s: a vehicle file holds only a "
                                      "[vehicle] section (found [%s])"
                                      % (pystr(where[0]), pystr(sec[0])))
        else:
            if lib.tm_config_create(pp) != lib.TM_OK:
                raise OutOfMemory("out of memory")
            cfg = ffi.gc(pp[0], _free_config)
        for section, keys in config.items():
            if not isinstance(keys, dict):
                raise InvalidArgument("config: section '%s' must be a dict of keys and values, "
                                      "not %s" % (section, type(keys).__name__))
            for key, value in keys.items():
                if section == "vehicle" and key == "file":
                    continue
                # a list gives the key once per item (repeatable keys: [study] criterion)
                for v in (value if isinstance(value, (list, tuple)) else [value]):
                    if lib.tm_config_set_value(cfg, cstr(section), cstr(key), cstr(value_text(v)),
                                               b"config") != lib.TM_OK:
                        raise OutOfMemory("out of memory")
    else:
        check(lib.tm_config_load(cstr(config), pp, err), err)
        cfg = ffi.gc(pp[0], _free_config)
    if set:
        items = set.items() if isinstance(set, dict) else None
        assignments = (["%s=%s" % (k, value_text(v)) for k, v in items] if items is not None
                       else [str(a) for a in set])
        for a in assignments:
            check(lib.tm_config_set(cfg, cstr(a), err), err)
    return cfg


def as_double_array(a, name):
    """a as a C-contiguous float64 array (a view when it already is one)."""
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 1:
        raise InvalidArgument("%s must be a 1-D array, not %d-D" % (name, arr.ndim))
    return arr


def dptr(arr):
    """double * into a numpy float64 array's memory (no copy; arr must stay alive)."""
    return ffi.from_buffer("double[]", arr, require_writable=False)


def dptr_w(arr):
    """Writable double * into a numpy float64 array's memory (the library writes into it)."""
    return ffi.from_buffer("double[]", arr, require_writable=True)
