"""ctest `python_wheel`: `pip wheel .` builds the package, a fresh venv installs it, and
there, with PYTHONPATH unset and the working directory outside the source tree, the
installed package imports, has the header's version, runs one window of a committed
model within the SPEC tolerance of its golden, and help(imutext.Session) shows the
arguments' names and texts.

    /usr/bin/python3 tests/python/wheel_check.py --build-dir DIR [--work DIR]

--build-dir becomes IMUTEXT_PIP_BUILD_DIR (setup.py): the CMake tree the wheel's module is
built in. ctest gives its own build tree, where imutext_python is built already (only
the target is brought up to date); an empty directory builds the library from scratch
(the cold path, several minutes on two cores).
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Run by the venv's interpreter: argv = venv, version, weights, golden.
CHECK = r'''
import importlib.metadata, json, pydoc, sys
from pathlib import Path
import numpy as np
import imutext

venv, version, weights, golden = sys.argv[1:]
where = Path(imutext.__file__).resolve()
assert where.is_relative_to(Path(venv).resolve()), f"imported {where}, not the venv's package"
assert Path(imutext._imutext.__file__).resolve().parent == where.parent
assert (where.parent / "py.typed").exists() and (where.parent / "_imutext.pyi").exists(), "stub or py.typed missing"
assert imutext.__version__ == version, (imutext.__version__, version)
assert importlib.metadata.version("imutext") == version, importlib.metadata.version("imutext")

def read(path):  # safetensors by hand (F32/I32): header length, JSON header, data
    b = Path(path).read_bytes()
    n = int.from_bytes(b[:8], "little")
    head = json.loads(b[8:8 + n])
    head.pop("__metadata__", None)
    dt = {"F32": np.float32, "I32": np.int32}
    return {k: np.frombuffer(b[8 + n + v["data_offsets"][0]:8 + n + v["data_offsets"][1]],
                             dt[v["dtype"]]).reshape(v["shape"]) for k, v in head.items() if v["dtype"] in dt}

g = read(golden)
model = imutext.Model.load(weights)
out = imutext.Session(model, threads=1).run(np.ascontiguousarray(g["imu"]))
names = [n for n in ("sigma", "head.out", "rot6d", "rotmat", "pos", "root_vel") if n in g]
assert len(names) == 6, names
worst = 0.0
for n in names:
    a, ref = out[n].astype(np.float64), g[n].astype(np.float64)
    assert a.shape == ref.shape, (n, a.shape, ref.shape)
    err = np.abs(a - ref).max() / np.abs(ref).max()
    tol = 1e-3 if n.startswith("rotmat") else 1e-4  # SPEC: rotmat* 1e-3, the rest 1e-4
    assert err <= tol, f"{n}: relative error {err:.3g} > {tol}"
    worst = max(worst, err / tol)
text = pydoc.render_doc(imutext.Session, renderer=pydoc.plaintext)
for want in ("__init__(self: imutext.Session, model: imutext.Model, threads: int = 2, precision: str = 'fp32', *,",
             "run(self: imutext.Session, imu: numpy.ndarray, labels: Optional[dict] = None)",
             "run_sequence(self: imutext.Session, imu: numpy.ndarray, *, raw: bool",
             "Args:", "    threads: 1..256 threads", "    imu: float32 [T, 6, 12]", "    raw: required"):
    assert want in text, f"help(imutext.Session) lacks {want!r}"
for bad in ("arg0", "handle", "_imutext"):
    assert bad not in text, f"help(imutext.Session) shows {bad!r}"
print(f"venv: imutext {imutext.__version__} from {where.parent}; {len(names)} outputs of "
      f"{Path(weights).name} within tolerance (worst {worst:.2f} of it); help(Session) ok")
'''


def header_version():
    text = (ROOT / "include" / "imutext" / "imutext.h").read_text()
    return ".".join(re.search(rf"^#define IMUTEXT_VERSION_{k} ([0-9]+)$", text, re.M).group(1)
                    for k in ("MAJOR", "MINOR", "PATCH"))


def run(cmd, **kw):
    shown = [str(c) if len(str(c)) < 200 else "<check script>" for c in cmd]
    print("+", " ".join(shown), flush=True)
    subprocess.run(cmd, check=True, **kw)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build-dir", required=True, help="IMUTEXT_PIP_BUILD_DIR for setup.py")
    ap.add_argument("--work", help="where the wheel and venv go (default: a temporary directory)")
    a = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PIP_REQUIRE_VIRTUALENV")}
    env["IMUTEXT_PIP_BUILD_DIR"] = str(Path(a.build_dir).resolve())
    tmp = tempfile.TemporaryDirectory(prefix="imutext_wheel_")
    work = Path(a.work).resolve() if a.work else Path(tmp.name)
    dist, venv = work / "dist", work / "venv"
    shutil.rmtree(dist, ignore_errors=True)
    shutil.rmtree(venv, ignore_errors=True)
    t0 = time.monotonic()
    run([sys.executable, "-m", "pip", "wheel", "--no-build-isolation", "--no-deps", "--no-cache-dir", "-w", dist,
         ROOT], env=env, cwd=tmp.name)
    wheels = sorted(dist.glob("imutext-*.whl"))
    version = header_version()
    assert len(wheels) == 1 and wheels[0].name.startswith(f"imutext-{version}-"), [w.name for w in wheels]
    t1 = time.monotonic()
    # A fresh venv that sees Debian's numpy (and pip, so none is installed into it).
    run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", venv], env=env, cwd=tmp.name)
    py = venv / "bin" / "python"
    run([py, "-m", "pip", "install", "--no-deps", "--no-index", "--no-cache-dir", "--quiet", wheels[0]], env=env,
        cwd=tmp.name)
    t2 = time.monotonic()
    run([py, "-c", CHECK, venv, version, ROOT / "weights" / "tiny_online_default.safetensors",
         ROOT / "weights" / "tiny_online_default.golden.safetensors"], env=env, cwd=tmp.name)
    t3 = time.monotonic()
    print(json.dumps({"wheel_s": round(t1 - t0, 1), "venv_install_s": round(t2 - t1, 1),
                      "check_s": round(t3 - t2, 1), "wheel": wheels[0].name}))
    tmp.cleanup()


if __name__ == "__main__":
    main()
