"""imutext: sparse-IMU human motion reconstruction on the CPU, numpy in and out.

Six body-worn IMUs (pelvis, lower legs, wrists, head) in; SMPL joint rotations, joint
positions, root velocity and per-input uncertainty out (SPEC.md). The work is done by the
C++ library (hand-optimised kernels, its own threads); this package is its Python face.

    model = imutext.Model.load("weights/base_online.safetensors")   # load + compile once
    rec = imutext.read_imu("weights/sample_imu.safetensors")       # or a .csv recording
    out = imutext.Session(model).run_sequence(rec.data, raw=rec.raw)
    imutext.write("poses.safetensors", out, model=model)           # for `imutext export`

Model        a weights file, loaded and compiled (shared freely between threads)
Session      one window (run) or a whole sequence (run_sequence); one thread at a time
Stream       SPEC §8 streaming: push frames, get the poses they complete
validate     a golden's inputs run and compared, tensor by tensor
Tokenizer, tokenize, LabelBank, encode_labels   text labels of offline models
Model.smpl   the 24-joint SMPL motion (axis-angle pose, translation, joint positions)
read_imu     an IMU input file (safetensors imu / imu_raw, or a CSV recording)
write        named float32 / int32 arrays to a safetensors file
Error        the library's exception (a RuntimeError); bad arguments raise TypeError /
             ValueError naming the argument, the expected shape and dtype

Arrays are read in place when they are C-contiguous float32 / int32 of the expected
shape; anything else is refused, never converted silently. Every call releases the GIL
while it computes. See docs/python.md.
"""
from ._imutext import (
    SMPL_JOINT_NAMES,
    SMPL_OFFSETS,
    SMPL_PARENTS,
    Error,
    ImuData,
    LabelBank,
    Model,
    Session,
    Stream,
    Tokenizer,
    __version__,
    encode_labels,
    read_imu,
    tokenize,
    validate,
    write,
)

__all__ = [
    "Error",
    "ImuData",
    "LabelBank",
    "Model",
    "SMPL_JOINT_NAMES",
    "SMPL_OFFSETS",
    "SMPL_PARENTS",
    "Session",
    "Stream",
    "Tokenizer",
    "__version__",
    "encode_labels",
    "read_imu",
    "tokenize",
    "validate",
    "write",
]
