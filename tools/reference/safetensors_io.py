"""Minimal safetensors reader/writer (stdlib + torch only).

Layout: 8-byte little-endian header length, JSON header (padded with spaces to a
multiple of 8), then the raw little-endian tensor bytes with no holes. The header
maps each name to {dtype, shape, data_offsets} and may hold "__metadata__"
(a string -> string map).
"""
import json
import os
import struct
import sys

import torch

DTYPES = {
    "F64": torch.float64, "F32": torch.float32, "F16": torch.float16,
    "BF16": torch.bfloat16, "I64": torch.int64, "I32": torch.int32,
    "I16": torch.int16, "I8": torch.int8, "U8": torch.uint8, "BOOL": torch.bool,
}
NAMES = {v: k for k, v in DTYPES.items()}

if sys.byteorder != "little":  # raw bytes are written straight from memory
    raise ImportError("safetensors_io assumes a little-endian host")


def _raw(t):
    t = t.detach().cpu().contiguous()
    if t.dtype == torch.bfloat16:  # numpy has no bfloat16: reinterpret the bits
        t = t.view(torch.int16)
    return t.numpy().tobytes()


def save(path, tensors, metadata=None):
    """Write tensors (name -> Tensor) and metadata (str -> str) to path.

    Tensors are stored sorted by (element size descending, name), so every tensor
    starts at an offset aligned to its element size; a file with one dtype is in
    plain name order. The file is written to a temporary name and renamed, so a
    reader never sees a half-written file.
    """
    metadata = dict(metadata or {})
    for k, v in metadata.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise TypeError(f"metadata must map str to str, got {k!r}: {type(v).__name__}")
    names = sorted(tensors, key=lambda n: (-tensors[n].element_size(), n))
    header = {"__metadata__": metadata} if metadata else {}
    chunks, offset = [], 0
    for name in names:
        t = tensors[name]
        if t.dtype not in NAMES:
            raise TypeError(f"{name}: unsupported dtype {t.dtype}")
        raw = _raw(t)
        header[name] = {"dtype": NAMES[t.dtype], "shape": list(t.shape),
                        "data_offsets": [offset, offset + len(raw)]}
        chunks.append(raw)
        offset += len(raw)
    blob = json.dumps(header, separators=(",", ":")).encode("utf-8")
    blob += b" " * (-len(blob) % 8)
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(blob)))
        f.write(blob)
        for raw in chunks:
            f.write(raw)
    os.replace(tmp, path)


def read_header(path):
    """Return (header dict without __metadata__, metadata dict, data bytes)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError(f"{path}: header length {n} exceeds file size")
    header = json.loads(data[8:8 + n].decode("utf-8"))
    metadata = header.pop("__metadata__", {}) or {}
    body = memoryview(data)[8 + n:]
    # The byte buffer must be covered exactly, without holes or overlaps.
    spans = sorted(tuple(v["data_offsets"]) for v in header.values())
    end = 0
    for b, e in spans:
        if b != end or e < b:
            raise ValueError(f"{path}: tensor data has a hole or overlap at byte {b}")
        end = e
    if end != len(body):
        raise ValueError(f"{path}: data section is {len(body)} bytes, tensors cover {end}")
    return header, metadata, body


def load(path):
    """Return (tensors: name -> Tensor in its stored dtype, metadata)."""
    header, metadata, body = read_header(path)
    tensors = {}
    for name, info in header.items():
        dtype = DTYPES[info["dtype"]]
        b, e = info["data_offsets"]
        shape = info["shape"]
        if e == b:
            t = torch.empty(shape, dtype=dtype)
        else:
            t = torch.frombuffer(bytearray(body[b:e]), dtype=dtype).reshape(shape)
        count = 1
        for s in shape:
            count *= s
        if t.numel() != count:
            raise ValueError(f"{path}: {name} has {t.numel()} elements, shape says {count}")
        tensors[name] = t
    return tensors, metadata


def raw_bytes(path, names):
    """Concatenated stored bytes of the given tensors, in the given order."""
    header, _, body = read_header(path)
    out = bytearray()
    for name in names:
        b, e = header[name]["data_offsets"]
        out += body[b:e]
    return bytes(out)
