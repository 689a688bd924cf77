"""Turn a trained PyTorch state_dict into an imutext weights file.

    python3 import_state_dict.py --state-dict trained.pt --config config.json --out W.safetensors
        [--key state_dict] [--dtype f32|f16] [--no-clip] [--ignore-unexpected]

The .pt may hold the state_dict itself, a module, or a dict nesting it under a key
(`state_dict`, `model`, `model_state_dict`, `module`, or --key); a `module.` prefix
(DataParallel/DDP) is stripped. --config is a JSON file with the full SPEC §2 table
(or `tiny`/`base`, with --variant). Every name and shape is checked against the
model the config describes; missing, unexpected and mismatched tensors are listed
by name and the import fails. --no-clip leaves out text.clip.* (SPEC §9: allowed
when a label bank is used); --ignore-unexpected drops unknown tensors with a
warning (e.g. CLIP's later layers, ln_final, text_projection).
"""
import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import safetensors_io  # noqa: E402
import synth  # noqa: E402

NEST_KEYS = ("state_dict", "model", "model_state_dict", "module")


def unwrap(obj, key=None):
    """Find the name -> tensor mapping inside a loaded checkpoint."""
    if isinstance(obj, torch.nn.Module):
        return obj.state_dict()
    if key is not None:
        for part in key.split("."):
            obj = obj[part]
        return unwrap(obj)
    while isinstance(obj, dict) and not any(torch.is_tensor(v) for v in obj.values()):
        nested = [k for k in NEST_KEYS if k in obj]
        if not nested:
            raise ValueError(f"no tensors at the top level and none of the keys {NEST_KEYS}; "
                             f"found keys {sorted(obj)[:10]}; pass --key")
        obj = obj[nested[0]]
        if isinstance(obj, torch.nn.Module):
            return obj.state_dict()
    return obj


def strip_prefix(sd, prefix="module."):
    if sd and all(k.startswith(prefix) for k in sd):
        return {k[len(prefix):]: v for k, v in sd.items()}
    return dict(sd)


def compare(sd, expected, no_clip):
    """Return (missing, unexpected, mismatched) name lists (mismatched with shapes)."""
    want = {k: tuple(v.shape) for k, v in expected.items()
            if not (no_clip and k.startswith("text.clip."))}
    have = {k: v for k, v in sd.items() if torch.is_tensor(v)}
    missing = sorted(k for k in want if k not in have)
    unexpected = sorted(k for k in have if k not in want
                        and not (no_clip and k.startswith("text.clip.")))
    mismatched = sorted(f"{k}: file {list(have[k].shape)} {have[k].dtype}, config wants {list(want[k])}"
                        for k in want if k in have and
                        (tuple(have[k].shape) != want[k] or not have[k].is_floating_point()))
    return missing, unexpected, mismatched


def read_config(arg, variant):
    if arg in M.CONFIGS:
        return M.make_config(arg, variant)
    cfg = json.loads(Path(arg).read_text())
    M.check_config(cfg)
    return cfg


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--state-dict", required=True)
    ap.add_argument("--config", required=True, help="config JSON file, or tiny/base")
    ap.add_argument("--variant", choices=["online", "offline"], default="offline",
                    help="with --config tiny/base only")
    ap.add_argument("--out", required=True)
    ap.add_argument("--key", default=None, help="where the state_dict sits, e.g. state_dict or ema.model")
    ap.add_argument("--dtype", choices=["f32", "f16"], default="f32")
    ap.add_argument("--no-clip", action="store_true", help="leave text.clip.* out of the file")
    ap.add_argument("--ignore-unexpected", action="store_true")
    a = ap.parse_args(argv)

    cfg = read_config(a.config, a.variant)
    model = M.IMUText(cfg).eval()
    sd = strip_prefix(unwrap(torch.load(a.state_dict, map_location="cpu"), a.key))
    missing, unexpected, mismatched = compare(sd, model.state_dict(), a.no_clip)
    for title, names in (("missing", missing), ("unexpected", unexpected), ("mismatched", mismatched)):
        for n in names:
            print(f"{title}: {n}")
    if missing or mismatched or (unexpected and not a.ignore_unexpected):
        print(f"import failed: {len(missing)} missing, {len(unexpected)} unexpected, "
              f"{len(mismatched)} mismatched (of {len(model.state_dict())} expected)")
        return 1
    keep = {k: sd[k].detach().float() for k in model.state_dict()
            if not (a.no_clip and k.startswith("text.clip."))}
    bad = [k for k, v in keep.items() if not bool(torch.isfinite(v).all())]
    if bad:
        print(f"import failed: non-finite values in {bad}")
        return 1
    dtype = torch.float16 if a.dtype == "f16" else torch.float32
    keep = {k: v.to(dtype) for k, v in keep.items()}

    # Smoke run on a synthetic window: the weights must give finite outputs.
    model.load_state_dict({k: v.float() for k, v in keep.items()}, strict=not a.no_clip)
    imu = M.normalize_imu(synth.generate(cfg["frames"], 0), cfg["acc_scale"])
    out = None
    with torch.no_grad():
        if not model.offline:
            out, _ = model(imu)
        elif not a.no_clip:  # one label holding just sot, eot
            t = cfg["text"]
            tokens = torch.zeros(1, t["context"], dtype=torch.int32)
            tokens[0, 0], tokens[0, 1] = t["sot"], t["eot"]
            out, _ = model(imu, tokens, torch.zeros(1, dtype=torch.int32), torch.zeros(1))
    if out is not None and not all(bool(torch.isfinite(v).all()) for v in out.values()):
        print("import failed: the model gives non-finite outputs on a synthetic window")
        return 1
    safetensors_io.save(a.out, keep, M.weights_metadata(cfg))
    print(f"wrote {a.out}: {len(keep)} tensors ({a.dtype}), "
          f"{'offline' if model.offline else 'online'} model")
    return 0


if __name__ == "__main__":
    sys.exit(main())
