"""Builds the extension imutext._imutext with the project's CMake (pyproject.toml has the
rest of the package's description).

The version comes from include/imutext/imutext.h, the one place it is written (CMake reads it
there too), so the wheel's version, imutext.__version__ and imutext_version() agree.

The CMake build directory: $IMUTEXT_PIP_BUILD_DIR when set, else build/pip/cmake in the
source tree (kept between runs, so a second `pip install .` only rebuilds what changed).
A directory without a CMakeCache.txt is configured for the module alone (Release, no
tests or benchmarks, for the interpreter running this); an existing one keeps its own
options and only the target imutext_python is built in it.
"""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def version():
    text = (ROOT / "include" / "imutext" / "imutext.h").read_text()
    parts = [re.search(rf"^#define IMUTEXT_VERSION_{k} ([0-9]+)$", text, re.M) for k in ("MAJOR", "MINOR", "PATCH")]
    if not all(parts):
        raise RuntimeError("include/imutext/imutext.h lacks #define IMUTEXT_VERSION_MAJOR/MINOR/PATCH")
    return ".".join(p.group(1) for p in parts)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = Path(os.environ.get("IMUTEXT_PIP_BUILD_DIR") or ROOT / "build" / "pip" / "cmake").resolve()
        if shutil.which("cmake") is None:
            raise RuntimeError("building imutext needs cmake (and ninja-build, pybind11-dev, python3-dev: "
                               "docs/python.md)")
        if not (build / "CMakeCache.txt").exists():
            gen = ["-G", "Ninja"] if shutil.which("ninja") else []
            subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build), *gen, "-DCMAKE_BUILD_TYPE=Release",
                            "-DIMUTEXT_BUILD_TESTS=OFF", "-DIMUTEXT_BUILD_BENCH=OFF", "-DIMUTEXT_BUILD_PYTHON=ON",
                            f"-DPython_EXECUTABLE={sys.executable}"], check=True)
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(os.cpu_count() or 1)
        subprocess.run(["cmake", "--build", str(build), "--target", "imutext_python", "-j", jobs], check=True)
        built = sorted((build / "python" / "imutext").glob("_imutext*.so"))
        if len(built) != 1:
            raise RuntimeError(f"{build}/python/imutext: expected one _imutext*.so, found {[p.name for p in built]}")
        target = Path(self.get_ext_fullpath(ext.name))
        if built[0].name != target.name:  # the build dir was made for another interpreter
            raise RuntimeError(f"{built[0]} was built for another Python than {sys.executable} "
                               f"(wants {target.name}): use a fresh IMUTEXT_PIP_BUILD_DIR")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[0], target)


# setuptools' own files (build/lib…, bdist…, the egg-info) go under the CMake build
# directory when one is given, else build/pip (the tree's build*/ directories are ignored
# by git): never into the source tree.
_work = os.path.join(os.environ["IMUTEXT_PIP_BUILD_DIR"], "setuptools") if os.environ.get("IMUTEXT_PIP_BUILD_DIR") \
    else os.path.join("build", "pip")
os.makedirs(_work, exist_ok=True)

setup(
    version=version(),
    ext_modules=[Extension("imutext._imutext", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    options={"build": {"build_base": _work}, "egg_info": {"egg_base": _work}},
)
