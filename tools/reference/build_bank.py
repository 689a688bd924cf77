"""Build a label bank (SPEC §5): precomputed frozen-CLIP features for label texts.

    python3 build_bank.py --weights W.safetensors --labels labels.txt --out bank.safetensors
        [--vocab bpe_simple_vocab_16e6.txt.gz]

One label per line (surrounding whitespace stripped, blank lines and repeated texts
skipped). Each is tokenised with CLIP's BPE (so the model's text.vocab must be
49408), run through the file's text.clip.* blocks, and the eot feature stored:
`bank.features [K,w]` F32, metadata imutext.format, imutext.bank_labels (JSON array
of the K texts, row order) and imutext.clip_digest: SHA-256 (hex) of the stored
bytes of the file's text.clip.* tensors, concatenated in name order (the order
sorted() gives; imutext weights files also store tensors in that order).
"""
import argparse
import hashlib
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model as M  # noqa: E402
import safetensors_io  # noqa: E402
import tokenizer  # noqa: E402

CLIP_VOCAB = 49408


def clip_digest(weights_path):
    header, _, _ = safetensors_io.read_header(weights_path)
    names = sorted(n for n in header if n.startswith("text.clip."))
    if not names:
        raise ValueError(f"{weights_path} has no text.clip.* tensors")
    return hashlib.sha256(safetensors_io.raw_bytes(weights_path, names)).hexdigest()


def read_labels(path):
    labels, seen = [], set()
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        text = line.strip()
        if not text:
            continue
        if text in seen:
            print(f"note: repeated label {text!r} kept once")
            continue
        seen.add(text)
        labels.append(text)
    if not labels:
        raise ValueError(f"{path}: no labels")
    return labels


def build(weights, labels_path, vocab):
    model, meta = M.load_model(weights)
    t = model.cfg["text"]
    if t is None:
        raise ValueError(f"{weights} is an online model: no text encoder, so no bank")
    if t["vocab"] != CLIP_VOCAB:
        raise ValueError(f"{weights}: text.vocab is {t['vocab']}, but a bank is built with CLIP's "
                         f"BPE tokenizer ({CLIP_VOCAB} tokens); this model cannot use it")
    labels = read_labels(labels_path)
    tk = tokenizer.Tokenizer(vocab)
    tokens = torch.tensor([tk.tokens(text, t["context"]) for text in labels], dtype=torch.int32)
    with torch.no_grad():
        features = model.text.clip(tokens).float()
    meta = {"imutext.format": "1", "imutext.bank_labels": json.dumps(labels),
            "imutext.clip_digest": clip_digest(weights)}
    return features, meta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--labels", required=True, help="text file, one label per line")
    ap.add_argument("--out", required=True)
    ap.add_argument("--vocab", default=str(tokenizer.DEFAULT_VOCAB))
    a = ap.parse_args(argv)
    try:
        features, meta = build(a.weights, a.labels, a.vocab)
    except ValueError as e:
        print(f"error: {e}")
        return 1
    safetensors_io.save(a.out, {"bank.features": features}, meta)
    print(f"wrote {a.out}: bank.features {list(features.shape)}, digest {meta['imutext.clip_digest'][:16]}…")
    return 0


if __name__ == "__main__":
    sys.exit(main())
