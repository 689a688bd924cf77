"""The package around the compiled module: the stub against the runtime signatures, the
docstrings, the version, and the file helpers read_imu / write against the reference
safetensors reader (tools/reference/safetensors_io.py), a CSV written here and the CLI.

    PYTHONPATH=build/python /usr/bin/python3 -m unittest discover -s tests/python
(ctest `python_module`; IMUTEXT_CLI names the CLI binary.)
"""
import ast
import inspect
import os
import pydoc
import re
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
import torch

import imutext
import imutext._imutext as ext

ROOT = Path(__file__).resolve().parents[2]
WEIGHTS = ROOT / "weights"
STUB = ROOT / "python" / "imutext" / "_imutext.pyi"
sys.path.insert(0, str(ROOT / "tools" / "reference"))
import safetensors_io  # noqa: E402

CLI = os.environ.get("IMUTEXT_CLI", str(ROOT / "build" / "imutext"))


# --- signatures -------------------------------------------------------------------


def split_top(text):
    """Splits on commas outside brackets and quotes."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    if cur.strip():
        out.append(cur.strip())
    return out


def literal(text):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def runtime_params(fn, name):
    """[(name, keyword_only, has_default, default)] from pybind11's signature line."""
    first = (fn.__doc__ or "").split("\n", 1)[0]
    m = re.fullmatch(re.escape(name) + r"\((.*)\) -> .*", first)
    assert m, f"{name}: no signature line in its docstring: {first!r}"
    params, kw = [], False
    for p in split_top(m.group(1)):
        if p == "*":
            kw = True
            continue
        head, _, default = p.partition(" = ")
        pname = head.split(":", 1)[0].strip()
        params.append((pname, kw, bool(default), literal(default) if default else None))
    if params and params[0][0] == "self":
        params = params[1:]
    return params


def stub_params(node):
    a = node.args
    pos = a.posonlyargs + a.args
    defaults = [None] * (len(pos) - len(a.defaults)) + a.defaults
    params = [(p.arg, False, d is not None, ast.literal_eval(d) if d is not None else None)
              for p, d in zip(pos, defaults)]
    params += [(p.arg, True, d is not None, ast.literal_eval(d) if d is not None else None)
               for p, d in zip(a.kwonlyargs, a.kw_defaults)]
    if params and params[0][0] == "self":
        params = params[1:]
    return params


def decorators(node):
    return {d.id for d in node.decorator_list if isinstance(d, ast.Name)}


def stub_tree():
    return ast.parse(STUB.read_text())


def public_members(cls):
    """Public names of a class, with __len__ and a constructor the module defined (a class
    without one has pybind11's, which raises "No constructor defined")."""
    names = [n for n in vars(cls) if not n.startswith("_") or n == "__len__"]
    if (vars(cls).get("__init__").__doc__ or "").startswith("__init__("):
        names.append("__init__")
    return sorted(names)


class Stub(unittest.TestCase):
    """python/imutext/_imutext.pyi says what the compiled module has, name for name."""

    def test_module_names(self):
        tree = stub_tree()
        stub = set()
        for node in tree.body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
                stub.add(node.name)
            elif isinstance(node, ast.AnnAssign):
                stub.add(node.target.id)
        runtime = {n for n in dir(ext) if not n.startswith("_")} | {"__version__"}
        self.assertEqual(stub, runtime)
        self.assertEqual(sorted(imutext.__all__), sorted(runtime))
        for n in imutext.__all__:
            self.assertIs(getattr(imutext, n), getattr(ext, n), n)

    def test_functions_and_classes(self):
        checked = 0
        for node in stub_tree().body:
            if isinstance(node, ast.FunctionDef):
                self.assertEqual(stub_params(node), runtime_params(getattr(ext, node.name), node.name), node.name)
                checked += 1
            if not isinstance(node, ast.ClassDef):
                continue
            cls = getattr(ext, node.name)
            members = {n.name: n for n in node.body if isinstance(n, ast.FunctionDef)}
            if node.name == "Error":
                self.assertTrue(issubclass(cls, RuntimeError))
                continue
            self.assertEqual(sorted(members), public_members(cls), node.name)
            for name, fn in members.items():
                where = f"{node.name}.{name}"
                static = inspect.getattr_static(cls, name)
                if "property" in decorators(fn):
                    self.assertIsInstance(static, property, where)
                    continue
                self.assertNotIsInstance(static, property, where)
                self.assertEqual("staticmethod" in decorators(fn), isinstance(static, staticmethod), where)
                self.assertEqual(stub_params(fn), runtime_params(getattr(cls, name), name), where)
                checked += 1
        self.assertGreater(checked, 15)

    def test_stub_parses_as_the_package_ships_it(self):
        shipped = Path(ext.__file__).with_name("_imutext.pyi")
        self.assertTrue(shipped.exists(), "the stub is not next to the module")
        self.assertEqual(shipped.read_text(), STUB.read_text())
        self.assertTrue(Path(ext.__file__).with_name("py.typed").exists())


class Docs(unittest.TestCase):
    """help() reads like a library's: every class, method, property and argument has a
    text, signatures show real names and public types."""

    def test_every_argument_documented(self):
        callables = [(n, getattr(ext, n)) for n in dir(ext) if callable(getattr(ext, n)) and not n.startswith("_")
                     and not isinstance(getattr(ext, n), type)]
        for cname in dir(ext):
            cls = getattr(ext, cname)
            if not isinstance(cls, type) or cname.startswith("_"):
                continue
            self.assertGreater(len((cls.__doc__ or "").strip()), 20, cname)
            for m in public_members(cls):
                static = inspect.getattr_static(cls, m)
                if isinstance(static, property):
                    self.assertTrue((static.__doc__ or "").strip(), f"{cname}.{m}")
                else:
                    callables.append((m, getattr(cls, m)))
        for name, fn in callables:
            doc = fn.__doc__ or ""
            self.assertGreater(len(doc.split("\n", 1)[-1].strip()), 10, f"{name}: no text after the signature")
            params = runtime_params(fn, name)
            if params:
                self.assertIn("Args:\n", doc, name)
            for p in params:
                self.assertRegex(doc, rf"\n    {re.escape(p[0])}: \S", f"{name}: argument {p[0]} undocumented")

    def test_help_has_public_names(self):
        for obj in [imutext] + [getattr(imutext, n) for n in imutext.__all__ if isinstance(getattr(imutext, n), type)]:
            text = pydoc.render_doc(obj, renderer=pydoc.plaintext)
            for bad in ("arg0", "handle", "anonymous", "_imutext.", "Py" + "Bank", "Py" + "Session"):
                self.assertNotIn(bad, text, f"help({getattr(obj, '__name__', obj)})")
        self.assertEqual(imutext.Session.__module__, "imutext")
        self.assertEqual(imutext.Error.__module__, "imutext")
        text = pydoc.render_doc(imutext.Session, renderer=pydoc.plaintext)
        self.assertIn("run_sequence(self: imutext.Session, imu: numpy.ndarray, *, raw: bool", text)
        self.assertIn("bank: Optional[imutext.LabelBank] = None", text)


class Version(unittest.TestCase):
    def test_version_from_the_header(self):
        text = (ROOT / "include" / "imutext" / "imutext.h").read_text()
        want = ".".join(re.search(rf"#define IMUTEXT_VERSION_{k} (\d+)", text).group(1)
                        for k in ("MAJOR", "MINOR", "PATCH"))
        self.assertEqual(imutext.__version__, want)


def write_csv(path, raw, first=0, names=True):
    """A recording in README's format from raw readings [L, 6, 12]: matrix columns, the
    columns shuffled, a timestamp column the reader ignores, sensors by name."""
    sensors = ["pelvis", "left_lower_leg", "right_lower_leg", "left_wrist", "right_wrist", "head"]
    cols = ["t", "az", "r00", "r01", "r02", "sensor", "r10", "r11", "r12", "ax", "r20", "r21", "r22", "frame", "ay"]
    lines = ["# recorded by test_package.py", ",".join(cols)]
    for f in range(raw.shape[0]):
        for s in range(6):
            a, r = raw[f, s, :3], raw[f, s, 3:]
            v = {"t": f"{f / 60:.4f}", "sensor": sensors[s] if names else str(s), "frame": str(first + f),
                 "ax": a[0], "ay": a[1], "az": a[2]}
            for i in range(9):
                v[f"r{i // 3}{i % 3}"] = r[i]
            lines.append(",".join(x if isinstance(x, str) else repr(float(x)) for x in (v[c] for c in cols)))
    Path(path).write_text("\n".join(lines) + "\n")


class ReadImu(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.raw = safetensors_io.load(str(WEIGHTS / "sample_imu.safetensors"))[0]["imu_raw"].numpy()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = Path(cls.tmp.name)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_safetensors_kinds(self):
        r = imutext.read_imu(str(WEIGHTS / "sample_imu.safetensors"))
        self.assertEqual((r.kind, r.raw, r.frames, r.first_frame), ("imu_raw", True, self.raw.shape[0], 0))
        self.assertEqual(r.data.dtype, np.float32)
        np.testing.assert_array_equal(r.data, self.raw)
        g = imutext.read_imu(str(WEIGHTS / "tiny_online_default.golden.safetensors"))
        self.assertEqual((g.kind, g.raw), ("imu", False))
        want = safetensors_io.load(str(WEIGHTS / "tiny_online_default.golden.safetensors"))[0]["imu"].numpy()
        np.testing.assert_array_equal(g.data, want)
        # F16 and BF16 are converted as the CLI converts them (exactly: both widen)
        for dt in (torch.float16, torch.bfloat16):
            p = self.dir / "half.safetensors"
            t = torch.from_numpy(self.raw[:30]).to(dt)
            safetensors_io.save(str(p), {"imu_raw": t})
            # (the rounding, <= 2^-8 relative, keeps these rotations within 1e-2)
            np.testing.assert_array_equal(imutext.read_imu(str(p)).data, t.float().numpy())

    def test_csv_equals_the_safetensors_it_was_written_from(self):
        p = self.dir / "rec.csv"
        write_csv(p, self.raw, first=5)
        r = imutext.read_imu(str(p))
        self.assertEqual((r.kind, r.raw, r.frames, r.first_frame), ("csv", True, self.raw.shape[0], 5))
        np.testing.assert_array_equal(r.data, self.raw)
        # and the poses: the recording and the safetensors give the same bits
        model = imutext.Model.load(str(WEIGHTS / "tiny_online_default.safetensors"))
        a = imutext.Session(model, threads=1).run_sequence(r.data, raw=r.raw)
        st = imutext.read_imu(str(WEIGHTS / "sample_imu.safetensors"))
        b = imutext.Session(model, threads=1).run_sequence(st.data, raw=st.raw)
        np.testing.assert_array_equal(a["head.out"], b["head.out"])

    def test_refusals(self):
        with self.assertRaisesRegex(imutext.Error, r"no_such\.safetensors: cannot open"):
            imutext.read_imu(str(self.dir / "no_such.safetensors"))
        p = self.dir / "bad.safetensors"
        safetensors_io.save(str(p), {"imu": torch.zeros(10, 6, 11)})
        with self.assertRaisesRegex(imutext.Error, r"bad\.safetensors: tensor 'imu' has shape \[10, 6, 11\], "
                                                   r"expected \[L, 6, 12\]"):
            imutext.read_imu(str(p))
        safetensors_io.save(str(p), {"imu": torch.zeros(10, 6, 12, dtype=torch.int32)})
        with self.assertRaisesRegex(imutext.Error, r"bad\.safetensors.*'imu'.*I32"):
            imutext.read_imu(str(p))
        safetensors_io.save(str(p), {"poses": torch.zeros(10, 6, 12)})
        with self.assertRaisesRegex(imutext.Error, r"bad\.safetensors: needs a tensor 'imu' or 'imu_raw'"):
            imutext.read_imu(str(p))
        x = self.raw[:20].copy()
        x[7, 3, 4] = np.nan
        safetensors_io.save(str(p), {"imu_raw": torch.from_numpy(x)})
        with self.assertRaisesRegex(imutext.Error, r"bad\.safetensors: imu_raw frame 7, sensor 3 \(left wrist\)"):
            imutext.read_imu(str(p))
        c = self.dir / "bad.csv"
        write_csv(c, self.raw[:3])
        lines = c.read_text().splitlines()
        lines[4] = lines[4].replace(lines[4].split(",")[1], "NaN", 1)  # row 3 (file line 5): az
        c.write_text("\n".join(lines) + "\n")
        with self.assertRaisesRegex(imutext.Error, r"bad\.csv line 5, column 2 \(az\): 'NaN' is not finite"):
            imutext.read_imu(str(c))
        # a hostile name is escaped in the message, as the library escapes every user string
        with self.assertRaisesRegex(imutext.Error, r"evil\\x1b\[2Jname"):
            imutext.read_imu(str(self.dir / "evil\x1b[2Jname"))
        with self.assertRaises(TypeError):
            imutext.read_imu(None)


class Write(unittest.TestCase):
    def test_round_trip_against_the_reference_reader(self):
        rng = np.random.default_rng(5)
        out = {"a": rng.standard_normal((4, 3)).astype(np.float32), "b.c": np.arange(6, dtype=np.int32),
               "strided": rng.standard_normal((6, 8)).astype(np.float32)[::2, 1::3],
               "scalar": np.array(2.5, np.float32), "empty": np.zeros((0, 3), np.float32)}
        with tempfile.TemporaryDirectory() as d:
            p = str(Path(d) / "out.safetensors")
            imutext.write(p, out, metadata={"who": "test"})
            got, meta = safetensors_io.load(p)
        self.assertEqual(sorted(got), sorted(out))
        self.assertEqual(meta, {"who": "test"})
        for k, v in out.items():
            self.assertEqual(got[k].numpy().dtype, v.dtype, k)
            np.testing.assert_array_equal(got[k].numpy(), v, k)

    def test_written_imu_reads_back(self):
        raw = imutext.read_imu(str(WEIGHTS / "sample_imu.safetensors")).data[:50]
        with tempfile.TemporaryDirectory() as d:
            p = str(Path(d) / "imu.safetensors")
            imutext.write(p, {"imu_raw": raw})
            r = imutext.read_imu(p)
        self.assertEqual(r.kind, "imu_raw")
        np.testing.assert_array_equal(r.data, raw)

    def test_export_reads_it_as_the_clis(self):
        # run_sequence + write(model=) against `imutext run` on the same input: the same
        # tensors and metadata, and `imutext export` makes the same BVH of both.
        weights = str(WEIGHTS / "tiny_online_default.safetensors")
        model = imutext.Model.load(weights)
        rec = imutext.read_imu(str(WEIGHTS / "sample_imu.safetensors"))
        seq = imutext.Session(model, threads=1).run_sequence(rec.data, raw=rec.raw)
        with tempfile.TemporaryDirectory() as d:
            mine, cli = str(Path(d) / "mine.safetensors"), str(Path(d) / "cli.safetensors")
            imutext.write(mine, seq, model=model)
            subprocess.run([CLI, "run", "--mode", "stream", "--threads", "1", "--weights", weights, "--input",
                            str(WEIGHTS / "sample_imu.safetensors"), "--output", cli], check=True, capture_output=True)
            a, ma = safetensors_io.load(mine)
            b, mb = safetensors_io.load(cli)
            self.assertEqual(ma, mb)
            for k in a:
                np.testing.assert_array_equal(a[k].numpy(), b[k].numpy(), k)
            bvh = []
            for p in (mine, cli):
                subprocess.run([CLI, "export", "--poses", p, "--format", "bvh", "--output", p + ".bvh"], check=True,
                               capture_output=True)
                bvh.append(Path(p + ".bvh").read_bytes())
        self.assertGreater(len(bvh[0]), 1000)
        self.assertEqual(bvh[0], bvh[1])

    def test_refusals(self):
        with tempfile.TemporaryDirectory() as d:
            p = str(Path(d) / "x.safetensors")
            f = np.zeros(3, np.float32)
            with self.assertRaisesRegex(TypeError, r"outputs\['a'\]: expected a numpy float32 or int32 array, "
                                                   r"got <class 'list'>"):
                imutext.write(p, {"a": [1.0, 2.0]})
            with self.assertRaisesRegex(TypeError, r"outputs\['trans'\]: .*got dtype float64"):
                imutext.write(p, {"ok": f, "trans": np.zeros(3)})
            with self.assertRaisesRegex(TypeError, r"outputs\['frame'\]: .*got dtype int64"):
                imutext.write(p, {"frame": np.arange(3)})
            with self.assertRaisesRegex(TypeError, r"outputs: tensor names must be str, got <class 'int'>"):
                imutext.write(p, {3: f})
            with self.assertRaisesRegex(ValueError, r"x\.safetensors: SafeTensorsWriter: bad tensor name ''"):
                imutext.write(p, {"": f})
            with self.assertRaisesRegex(ValueError, r"bad tensor name '__metadata__'"):
                imutext.write(p, {"__metadata__": f})
            # nothing was written by the refused calls
            self.assertFalse(Path(p).exists())
            with self.assertRaisesRegex(imutext.Error, r"no_dir/x\.safetensors: cannot write"):
                imutext.write(str(Path(d) / "no_dir" / "x.safetensors"), {"a": f})
            with self.assertRaises(TypeError):
                imutext.write(p, {"a": f}, metadata={"k": 3})
            with self.assertRaises(TypeError):
                imutext.write(p, [("a", f)])


if __name__ == "__main__":
    unittest.main()
