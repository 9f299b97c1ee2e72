"""Helpers of the tests: the CLI's JSON number printer, CSV readers, file listings."""
import csv
import math
import os
import sys

DBL_EPSILON = sys.float_info.epsilon
INT_MAX, INT_MIN = 2 ** 31 - 1, -2 ** 31


def cjson_number(d):
    """The value cJSON 1.7 (print_number) writes for the double d, read back: what a CLI JSON
    file holds for d. "%1.15g" unless that does not read back within DBL_EPSILON relative,
    then "%1.17g"; whole numbers in int range as "%d"; NaN and infinities as null (None).
    So a JSON value of the CLI may differ from the double it printed by an ulp; comparing
    cjson_number(python_value) with it checks the value through the very same printer."""
    if math.isnan(d) or math.isinf(d):
        return None
    vi = INT_MAX if d >= INT_MAX else INT_MIN if d <= INT_MIN else int(d)
    if d == float(vi):
        return float(vi)
    t = float("%1.15g" % d)
    if not abs(t - d) <= max(abs(t), abs(d)) * DBL_EPSILON:
        t = float("%1.17g" % d)
    return t


def through_cjson(obj):
    """obj (dicts, lists, numbers) with every float as the CLI's JSON file holds it."""
    if isinstance(obj, dict):
        return {k: through_cjson(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [through_cjson(v) for v in obj]
    if isinstance(obj, bool) or isinstance(obj, str) or obj is None:
        return obj
    return cjson_number(float(obj))


def read_csv_columns(path):
    """{column: [float]} of a numeric CSV with a header."""
    with open(path, newline="") as f:
        rd = csv.reader(f)
        header = next(rd)
        cols = {h: [] for h in header}
        for row in rd:
            for h, v in zip(header, row):
                cols[h].append(float(v))
    return cols


def read_trials_csv(path):
    """{trial: {column: value}} of a study's trials.csv (numbers exact: shortest form)."""
    out = {}
    with open(path, newline="") as f:
        rd = csv.DictReader(f)
        for r in rd:
            out[int(r["trial"])] = {k: (v if k == "status" else float(v)) for k, v in r.items()}
    return out


def listing(d):
    """Every file under d (relative paths), for "nothing was written" checks."""
    out = []
    for base, _, files in os.walk(d):
        for f in files:
            out.append(os.path.relpath(os.path.join(base, f), d))
    return sorted(out)
