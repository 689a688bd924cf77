"""Train the reference model (model.py) on synthetic motion (motion.py) with the
paper's three losses, and write an imutext weights file (F16).

    bash train.sh --variant online  --seed 1 --minutes 40 --out trained_online.safetensors
    bash train.sh --variant offline --seed 2 --minutes 40 --out trained_offline.safetensors \
        --out-bank trained_offline.bank.safetensors

train.sh runs this file with Debian's OpenBLAS in its own process: with the reference
BLAS Debian's PyTorch links by default, a base step takes ~20x as long.

Data: --sequences sequences of 20-60 s from motion.py seeds data_seed … data_seed+n−1
(training seeds start at 1000; held-out evaluation uses seeds below 1000), cut into
random windows of T frames, normalised per SPEC §1.

Losses (paper §3.4, its weights: λ = α = 1, β = 10, δ = 0.1, γ = 0.01), per window of T
frames, averaged over the batch:
  recon  λ·D(q) + β·D(p) + α·D(s), D(x) = (1/T) Σ_t ‖x_t − x̂_t‖² with q the 6D
         rotations (90), p the positions (45, m), s the root velocity (3, m/s);
  σ      δ/T Σ_t (‖q_t − q̂_t‖² / S_t² + ‖p_t − p̂_t‖² / S_t² + Σ_j u_j²), u_j the
         sum of sensor j's 12 σ (the UGSA u), S_t = Σ_j u_j;
  contrastive (offline)  −γ/(2B) Σ_i (log softmax_j(s_ij/τ)_i + log softmax_j(s_ji/τ)_i),
         s_ij = cos(F_cls of window i, text CLS M_0 of window j), τ learned (log τ,
         starts at 0.07, kept ≥ 0.01); windows trained without labels are left out.
  temporal (online)  μ·Σ_{k=2,3} (λ·D(Δᵏq) + β·D(Δᵏp)), Δᵏ the k-th difference over
         time of the error (prediction − truth), on the frames SPEC §8 streaming emits:
         windows come in pairs h = stream_hop frames apart, and the stitched run of the
         first's positions emit−h … emit+h−1 and the second's emit … emit+h−1 is what a
         viewer sees, hop boundary included (μ: --temporal; off for the first 15 % of
         the budget, full from 40 %). Why: the streamed joints of a model trained without
         it shake (jitter 3 700–5 300 m/s³ against the truth's 4–35), and not because of
         its input: with the accelerations smoothed or zeroed, or one frame repeated
         over the whole window, the window's joints still step 14–22 mm (second
         difference) from frame to frame — SPEC §4's restore makes each of a last-stage
         token's 2^(S−1) frames from its own weights, so nothing but training makes
         neighbouring frames agree. 8-minute pilots (base, held-out seeds 1–4; SIP, ang,
         pos, jitter): μ = 0 11.2°, 4.8°, 3.9 cm, 5270; μ = 10 on each whole window and
         the stitched frames 16.8°, 8.5°, 4.7 cm, 784; μ = 10 on the stitched frames only
         14.9°, 7.1°, 4.2 cm, 917. With the first difference too (μ = 30) the error
         stayed at the mean pose's level, since a lag in a fast motion changes the error
         every frame.
  text never hurts (offline)  windows come in pairs, the same window with its labels
         and without; both are trained (so no-label is a mode the model has), and a
         hinge η·max(0, e_labels − e_none) with e = λ·D(q) + β·D(p) of the pair (e_none
         held fixed) penalises a window whose labels make it worse (η: --text-hinge).
         8-minute pilot (base, held-out seeds 1–4): labels at or below no labels in
         SIP, angular and positional error overall, positional error per kind at most
         +3.1 % (turn in place, wave right hand); the shipped model before it (label
         dropout 0.2, no hinge) was +9 % on bend forward and +28 % on jump.
Training resamples x̃ = x + σ·ε (SPEC §3). Adam, learning rate --lr with a 100-step
warm-up and a cosine decay over the --minutes budget (the paper's 2e-5 is for a
much longer run; at 1e-3 a smaller model collapsed to the mean pose within 100
steps and stayed there; the shipped base models used 3e-4), gradient norm clipped at 1.

Offline: the frozen CLIP part is random (export.py --init stress, seeded with
--seed), so label features mean nothing outside the training vocabulary (KINDS).
The bank (--out-bank) holds the features of that vocabulary; the weights file is
written bank-only (no text.clip.*, SPEC §9). The labelled member of a pair keeps
its labels with probability 1 − --label-dropout (default 0: the pair's other member
already trains the no-label mode). --config base (the default) is what the shipped files
use; small (below) is for quick experiments.
"""
import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
import build_bank  # noqa: E402
import export  # noqa: E402
import model as M  # noqa: E402
import motion  # noqa: E402
import safetensors_io  # noqa: E402
import sequence  # noqa: E402

LAMBDA, BETA, ALPHA, DELTA, GAMMA = 1.0, 10.0, 1.0, 0.1, 0.01

# A configuration for quick experiments: base's structure (stages, depths, heads,
# window, fusion) at sensor_dim 6 (C = 36 instead of 96), about 1/7 of base's work per
# window; text width 64. (The shipped models were "small" until training got OpenBLAS.)
SMALL = M.copy.deepcopy(M.BASE)
SMALL.update(sensor_dim=6, sensor_mlp=24, unc_hidden=64, dim=36)
SMALL["text"].update(width=64, heads=1, mlp=256)
CONFIGS = {**M.CONFIGS, "small": SMALL}


def make_config(name, variant):
    cfg = M.copy.deepcopy(CONFIGS[name])
    if variant == "online":
        cfg["text"] = cfg["fusion"] = None
    M.check_config(cfg)
    return cfg


def load_data(cfg, first_seed, n, rng):
    """[(imu [L,6,12] normalised, y [L,138] target, labels)] for n sequences."""
    data = []
    for i in range(n):
        seconds = float(rng.uniform(20, 60))
        s = motion.generate(first_seed + i, seconds)
        raw = torch.from_numpy(s["imu_raw"]).float()
        L = raw.shape[0]
        y = torch.cat([torch.from_numpy(s["rot6d"]).reshape(L, -1), torch.from_numpy(s["pos"]).reshape(L, -1),
                       torch.from_numpy(s["root_vel"])], 1).float()
        data.append((M.normalize_imu(raw, cfg["acc_scale"]), y, sequence.normalise_labels(s["labels"])))
    return data


def batch(cfg, data, B, gen, bank=None, label_dropout=0.0):
    """B random windows as B/2 pairs (rows 2i, 2i+1): imu [B,T,6,12], y [B,T,138].
    Online: the second window starts stream_hop frames after the first (two streaming
    steps). Offline: the same window twice, the first with its labels (label tensors),
    the second without."""
    T, h = cfg["frames"], cfg["stream_hop"]
    if B < 2 or B % 2:
        raise ValueError(f"batch {B}: windows come in pairs, give an even batch >= 2")
    offline = bank is not None
    imu, y, sel = [], [], []
    for _ in range(B // 2):
        k = int(torch.randint(len(data), (1,), generator=gen))
        x, t, labels = data[k]
        step = 0 if offline else h
        t0 = int(torch.randint(x.shape[0] - T - step + 1, (1,), generator=gen))
        for s in (t0, t0 + step):
            imu.append(x[s:s + T])
            y.append(t[s:s + T])
        if offline:
            keep = float(torch.rand(1, generator=gen)) >= label_dropout
            sel.append([(labels[i]["text"], g, tm) for i, g, tm in
                        sequence.select_labels(cfg, labels, x.shape[0], t0)] if keep else [])
            sel.append([])
    out = {"imu": torch.stack(imu), "y": torch.stack(y), "pairs": True}
    if offline:
        feats, index = bank
        N = max(1, max(len(s) for s in sel))
        out["clip"] = torch.zeros(B, N, feats.shape[1])
        out["group"] = torch.zeros(B, N, dtype=torch.int32)
        out["time"] = torch.zeros(B, N)
        out["valid"] = torch.zeros(B, N, dtype=torch.bool)
        for b, s in enumerate(sel):
            for n, (text, g, tm) in enumerate(s):
                out["clip"][b, n] = feats[index[text]]
                out["group"][b, n], out["time"][b, n], out["valid"][b, n] = g, tm, True
    return out


def weighted_sq(e, J, rot=1.0):
    """rot·λ·‖rot6d part‖² + β·‖pos part‖² of e [..., 138] -> [...]."""
    return rot * LAMBDA * (e[..., :6 * J] ** 2).sum(-1) + BETA * (e[..., 6 * J:9 * J] ** 2).sum(-1)


def temporal_loss(cfg, err, within=False, rot=1.0):
    """The temporal term (module doc) of err [B,T,138] = prediction − truth, rows in
    stream pairs: mean over frames of the weighted squared 2nd and 3rd differences over
    the stitched frames streaming emits (and with `within` over each whole window)."""
    J, h, e0 = len(cfg["joints"]), cfg["stream_hop"], cfg["stream_emit"]
    seen = torch.cat([err[0::2, max(0, e0 - h):e0 + h], err[1::2, e0:e0 + h]], 1)   # [B/2, ≤3h, 138]
    total = 0
    for x in (err, seen) if within else (seen,):
        d2 = x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]
        d3 = d2[:, 1:] - d2[:, :-1]
        total = total + weighted_sq(d2, J, rot).mean() + weighted_sq(d3, J, rot).mean()
    return total


def losses(model, cfg, bt, log_tau=None, resample=True, temporal=0.0, text_hinge=0.0, temporal_rot=1.0):
    """The paper's losses on one batch, plus (for batches in pairs, bt["pairs"]) the
    temporal term with weight `temporal` (online) and the text hinge with weight
    `text_hinge` (offline): dict of scalars, 'total' their sum."""
    J = len(cfg["joints"])
    if model.offline:
        out, trace = model(bt["imu"], None, bt["group"], bt["time"], bt["valid"], clip_features=bt["clip"],
                           resample=resample, smooth_out=False)
    else:
        out, trace = model(bt["imu"], resample=resample)
    y, yt = trace["head.out"], bt["y"]
    dq = ((y[..., :6 * J] - yt[..., :6 * J]) ** 2).sum(-1)                 # [B,T]
    dp = ((y[..., 6 * J:9 * J] - yt[..., 6 * J:9 * J]) ** 2).sum(-1)
    ds = ((y[..., 9 * J:] - yt[..., 9 * J:]) ** 2).sum(-1)
    u = trace["sensor.u"]                                                  # [B,T,6]
    S2 = u.sum(-1) ** 2
    res = {"rot": dq.mean(), "pos": dp.mean(), "vel": ds.mean(),
           # spread of the predicted 6D over the batch (the truth's is ~0.1): a model that
           # collapsed to the mean pose shows ~0 here
           "pred_std": y[..., :6 * J].detach().std((0, 1)).mean()}
    res["recon"] = LAMBDA * res["rot"] + BETA * res["pos"] + ALPHA * res["vel"]
    res["sigma"] = DELTA * (dq / S2 + dp / S2 + (u ** 2).sum(-1)).mean()
    res["total"] = res["recon"] + res["sigma"]
    pairs = bt.get("pairs", False)
    if pairs and not model.offline and temporal > 0:
        res["temporal"] = temporal * temporal_loss(cfg, y - yt, rot=temporal_rot)
        res["total"] = res["total"] + res["temporal"]
    if pairs and model.offline and text_hinge > 0:
        e = weighted_sq(y - yt, J).mean(-1)                                 # [B] per window
        labelled = bt["valid"][0::2].any(-1)
        gap = torch.relu(e[0::2] - e[1::2].detach()) * labelled
        res["text_hinge"] = text_hinge * gap.sum() / max(1, int(labelled.sum()))
        res["labels_worse"] = (gap > 0).float().sum() / max(1, int(labelled.sum()))
        res["total"] = res["total"] + res["text_hinge"]
    if model.offline:
        labelled = bt["valid"].any(-1)
        if int(labelled.sum()) >= 2:
            f = F.normalize(trace["htt.cls.out"][labelled], dim=-1)
            m = F.normalize(trace["text.out"][labelled][:, 0], dim=-1)
            logits = f @ m.t() / log_tau.exp().clamp_min(0.01)
            target = torch.arange(f.shape[0])
            res["contrastive"] = GAMMA / 2 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.t(), target))
            res["total"] = res["total"] + res["contrastive"]
    return res


def init_model(cfg, seed, y_mean=None):
    """PyTorch's own initialisation of every layer (Linear: uniform ±1/sqrt(fan_in)),
    the sensor embedding E as a Linear of fan-in 12, embeddings and groups N(0, 0.02²),
    σ's output bias −4 (σ ≈ 0.02: resampling starts gentle) and, given y_mean [138], the
    head's output bias at the mean target. With export.py's N(0, 0.02²) for all weights
    the small model's output hardly depended on its input (spread 1e-3 against the
    truth's 0.1) and training settled on the mean pose within 150 steps."""
    torch.manual_seed(seed)
    model = M.IMUText(cfg)
    with torch.no_grad():
        model.sensor.embed.weight.uniform_(-12 ** -0.5, 12 ** -0.5)
        for p in (model.sensor.pos, *([model.text.group, model.fusion.group] if model.offline else [])):
            p.normal_(0, 0.02)
        model.sensor.unc.fc2.bias.fill_(-4.0)
        if y_mean is not None:
            model.head.fc2.bias.copy_(y_mean)
    if model.offline:
        clip = M.IMUText(cfg)                     # the frozen random CLIP: stress init, seeded
        export.init_parameters(clip, "stress", seed)
        model.text.clip.load_state_dict(clip.text.clip.state_dict())
        for p in model.text.clip.parameters():
            p.requires_grad_(False)
    return model


def make_bank(model, cfg, vocab_texts, bank_out, work):
    """Bank of the vocabulary from the model's frozen CLIP (build_bank.build on a
    temporary full weights file, F16 as the shipped one); returns (features, index)."""
    full = Path(work) / "full_offline.safetensors"
    save_weights(model, cfg, full, with_clip=True)
    labels_txt = Path(work) / "vocab.txt"
    labels_txt.write_text("\n".join(vocab_texts) + "\n")
    feats, meta = build_bank.build(str(full), str(labels_txt), str(build_bank.tokenizer.DEFAULT_VOCAB))
    safetensors_io.save(str(bank_out), {"bank.features": feats}, meta)
    return feats, {t: i for i, t in enumerate(vocab_texts)}


def save_weights(model, cfg, path, with_clip=False):
    sd = {k: v.detach().to(torch.float16) for k, v in model.state_dict().items()
          if with_clip or not k.startswith("text.clip.")}
    safetensors_io.save(str(path), sd, M.weights_metadata(cfg))


def lr_at(step, elapsed, budget, lr):
    warm = min(1.0, (step + 1) / 100)
    return lr * warm * (0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * min(1.0, elapsed / budget))))


def fit(model, cfg, data, params, a, gen, bank=None, log_tau=None, checkpoint=None):
    """Adam on the paper's losses until a.steps steps (if > 0) or a.minutes; returns
    the total loss of every step."""
    opt = torch.optim.Adam(params, lr=a.lr)
    budget = a.minutes * 60
    t0, step, avg, saved, history = time.time(), 0, {}, time.time(), []
    model.train()
    while True:
        elapsed = time.time() - t0
        if (a.steps and step >= a.steps) or (not a.steps and elapsed >= budget):
            break
        for g in opt.param_groups:
            g["lr"] = lr_at(step, elapsed, budget if not a.steps else float("inf"), a.lr)
        bt = batch(cfg, data, a.batch, gen, bank, a.label_dropout)
        # The temporal term is off for the first 15 % and reaches full weight at 40 % (by
        # default; --temporal-from, --temporal-full): from
        # the first step (even ramped from 0) it held the base model at the mean pose
        # (pred_std 0.001 at step 300, 8-minute pilot), an output constant in time, before
        # the model followed its input at all.
        frac = step / a.steps if a.steps else elapsed / budget
        ramp = min(1.0, max(0.0, (frac - a.temporal_from) / max(1e-9, a.temporal_full - a.temporal_from)))
        res = losses(model, cfg, bt, log_tau, resample=a.resample == "frame", temporal=a.temporal * ramp,
                     text_hinge=a.text_hinge, temporal_rot=a.temporal_rot)
        opt.zero_grad()
        res["total"].backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        history.append(float(res["total"]))
        for k, v in res.items():
            avg[k] = avg.get(k, 0.0) + float(v)
        step += 1
        if step % a.log_every == 0:
            msg = " ".join(f"{k}={v / a.log_every:.4g}" for k, v in avg.items())
            tau = f" tau={float(log_tau.exp()):.3f}" if log_tau is not None else ""
            print(f"step {step} t={time.time() - t0:.0f}s lr={opt.param_groups[0]['lr']:.2e} {msg}{tau}", flush=True)
            avg = {}
        if checkpoint and time.time() - saved > 300:   # a usable file even if the run is stopped early
            checkpoint()
            saved = time.time()
    model.eval()
    print(f"trained: {step} steps in {time.time() - t0:.0f} s", flush=True)
    return history


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", choices=["online", "offline"], required=True)
    ap.add_argument("--config", default="base", choices=list(CONFIGS))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--data-seed", type=int, default=1000)
    ap.add_argument("--sequences", type=int, default=80)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--minutes", type=float, default=45, help="wall-time budget of the optimisation")
    ap.add_argument("--steps", type=int, default=0, help="stop after this many steps (0: the time budget)")
    ap.add_argument("--label-dropout", type=float, default=0.0,
                    help="offline: chance the labelled member of a pair has no labels")
    ap.add_argument("--resample", choices=["frame", "off"], default="frame",
                    help="training inputs x + σ·ε with ε independent per frame (SPEC §3), or x")
    ap.add_argument("--temporal", type=float, default=20.0, help="online: μ of the temporal term (0: off)")
    ap.add_argument("--temporal-rot", type=float, default=1.0,
                    help="online: weight of the rotations in the temporal term (× λ; positions keep β)")
    ap.add_argument("--temporal-from", type=float, default=0.15, help="online: budget fraction where μ starts")
    ap.add_argument("--temporal-full", type=float, default=0.4, help="online: budget fraction where μ is full")
    ap.add_argument("--text-hinge", type=float, default=1.0, help="offline: η of the text hinge (0: off)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--log-every", type=int, default=20)
    ap.add_argument("--out", required=True)
    ap.add_argument("--out-bank", help="offline: the label bank of the vocabulary")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    gen = torch.Generator().manual_seed(a.seed)
    cfg = make_config(a.config, a.variant)
    t_start = time.time()
    data = load_data(cfg, a.data_seed, a.sequences, np.random.default_rng(a.seed))
    frames = sum(d[0].shape[0] for d in data)
    print(f"data: {a.sequences} sequences (seeds {a.data_seed}..{a.data_seed + a.sequences - 1}), {frames} frames, "
          f"{time.time() - t_start:.0f} s", flush=True)
    model = init_model(cfg, a.seed, torch.cat([d[1] for d in data]).mean(0))
    bank, log_tau = None, None
    params = [p for p in model.parameters() if p.requires_grad]
    if model.offline:
        if not a.out_bank:
            ap.error("--variant offline needs --out-bank")
        vocab = [k for k in motion.KINDS]
        with tempfile.TemporaryDirectory() as work:
            bank = make_bank(model, cfg, vocab, a.out_bank, work)
        log_tau = torch.nn.Parameter(torch.tensor(math.log(0.07)))
        params.append(log_tau)
    print(f"model: {a.variant} {a.config}, {sum(p.numel() for p in params)} trained parameters", flush=True)
    with open("/proc/self/maps") as maps:  # which BLAS runs the matmuls (train.sh gives OpenBLAS)
        blas = sorted({ln.split()[-1] for ln in maps if "blas" in ln.split()[-1]})
    print(f"blas: {', '.join(blas) or 'none mapped'}", flush=True)
    fit(model, cfg, data, params, a, gen, bank, log_tau, checkpoint=lambda: save_weights(model, cfg, a.out))
    model.eval()
    save_weights(model, cfg, a.out)
    print(f"done: wrote {a.out}; {time.time() - t_start:.0f} s in all", flush=True)
    return model


if __name__ == "__main__":
    main()
