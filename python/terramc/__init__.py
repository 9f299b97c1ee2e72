"""terramc: random road surfaces graded to ISO 8608, vehicle trials on SUNDIALS CVODE and
seeded Monte Carlo studies -- the C library libterramc with numpy arrays.

    import terramc
    r = terramc.road("B", length=400, dx=0.05, seed=1)      # r.x, r.z [m]; r.fit; r.psd()
    t = terramc.trial("examples/tractor_straight_B.ini", seed=7)
    t.metrics["offset_front_m"], t.trajectory["y_m"]          # [m]
    s = terramc.study("examples/study_straight_B.ini", trials=200, out="study-B")
    s.summary["metrics"]["deviation_front_pct"]["ci95"], s.table["offset_front_m"]

Functions: road, classify, trial, study, resume, wilson_interval, iso8608_class,
iso8608_classify.
Classes: Road, Field, Mesh, Fit, TrialSetup, Trial, Study, Replay, Progress.
Errors: Error and one subclass per library status (InvalidArgument, FileError, ...);
StudyInterrupted (a KeyboardInterrupt) after Ctrl-C in a study.
SI units throughout (m, s, kg, N, rad; spatial frequency in cycles/m, Gd in m^3).
Nothing is printed by the library; see docs/python.md in the terramc tree.
"""
from terramc._lib import (Error, InvalidArgument, OutOfMemory, LimitExceeded, FileError,
                          FormatError, SolverError, InternalError, Cancelled, ffi, lib)
from terramc._road import (road, Road, Field, Mesh, Fit, classify, iso8608_class,
                          iso8608_classify)
from terramc._trial import trial, TrialSetup, Trial, Channel
from terramc._study import (study, resume, Study, Replay, Progress, StudyInterrupted,
                           wilson_interval)

__version__ = ffi.string(lib.TM_VERSION_STRING).decode()  # the library's version

__all__ = [
    "road", "Road", "Field", "Mesh", "Fit", "classify", "iso8608_class", "iso8608_classify",
    "trial", "TrialSetup", "Trial", "Channel",
    "study", "resume", "Study", "Replay", "Progress", "StudyInterrupted", "wilson_interval",
    "Error", "InvalidArgument", "OutOfMemory", "LimitExceeded", "FileError", "FormatError",
    "SolverError", "InternalError", "Cancelled",
]

for _name in __all__:  # help() and tracebacks name the package, not its private modules
    _obj = globals()[_name]
    if getattr(_obj, "__module__", "").startswith("terramc."):
        try:
            _obj.__module__ = "terramc"
        except (AttributeError, TypeError):
            pass
del _name, _obj
