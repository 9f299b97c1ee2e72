"""Build and install the terramc Python package (docs/python.md).

The extension terramc._terramc is compiled by cffi (API mode, terramc_build.py) against the
headers in ../include and the shared library libterramc.so of a terramc build directory:
TERRAMC_BUILD (default ../build, what `make` produces). That library is copied into the
package as terramc/libterramc.so.0 and found there through the extension's $ORIGIN rpath,
so an installed package does not depend on the build tree.

    make python                                   (in place: PYTHONPATH=python)
    pip install --no-build-isolation ./python     (uses Debian's setuptools, cffi, numpy)
"""
import os
import re
import shutil

from setuptools import setup
from setuptools.command.build_ext import build_ext

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BUILD = os.path.abspath(os.environ.get("TERRAMC_BUILD") or os.path.join(ROOT, "build"))
LIB = os.path.join(BUILD, "libterramc.so")


def version():
    with open(os.path.join(ROOT, "include", "terramc", "core.h")) as f:
        return re.search(r'#define TM_VERSION_STRING "([^"]+)"', f.read()).group(1)


class BuildExt(build_ext):
    """build_ext that also puts libterramc.so.0 beside the extension."""

    def run(self):
        if not os.path.exists(LIB):
            raise SystemExit("terramc: %s not found: run `make` in %s first, or set "
                             "TERRAMC_BUILD to the directory that holds libterramc.so" % (LIB, ROOT))
        super().run()
        dest = os.path.dirname(self.get_ext_fullpath("terramc._terramc"))
        os.makedirs(dest, exist_ok=True)
        # a fresh modification time: `make python` uses the copy as its target
        shutil.copy(LIB, os.path.join(dest, "libterramc.so.0"))


setup(
    name="terramc",
    version=version(),
    description="ISO 8608 random roads, vehicle trials and Monte Carlo studies (libterramc) "
                "with numpy arrays",
    packages=["terramc"],
    python_requires=">=3.9",
    install_requires=["cffi>=1.15", "numpy>=1.21"],
    setup_requires=[],
    cffi_modules=["terramc_build.py:ffibuilder"],
    cmdclass={"build_ext": BuildExt},
    zip_safe=False,
)
