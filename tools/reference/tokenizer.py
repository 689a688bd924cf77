"""CLIP's byte-level BPE text tokenizer, re-implemented with the standard library.

ids = [sot] + BPE(clean(text)) + [eot], zero-padded to the context (77). Cleaning
is html.unescape twice, whitespace runs -> one space, strip, lower-case. OpenAI's
tokenizer also runs ftfy.fix_text, which is the identity on ASCII; here it is
approximated by Unicode NFC (ftfy is not available). The pre-tokenizer is CLIP's
regex (special tokens, 's 't 're 've 'm 'll 'd, letter runs, single digits, runs of
other non-space characters) written as a scanner over Unicode categories, because
the stdlib `re` has no \\p{L}/\\p{N}.
"""
import gzip
import html
import unicodedata
from pathlib import Path

DEFAULT_VOCAB = Path(__file__).resolve().parents[2].parent / "shared/data/clip/bpe_simple_vocab_16e6.txt.gz"
SOT_TEXT, EOT_TEXT = "<|startoftext|>", "<|endoftext|>"
CONTRACTIONS = ("'s", "'t", "'re", "'ve", "'m", "'ll", "'d")


def byte_alphabet():
    """CLIP's reversible byte -> printable character map (256 entries, in id order)."""
    keep = list(range(ord("!"), ord("~") + 1)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    table, extra = {}, 0
    for b in range(256):
        if b in keep:
            table[b] = chr(b)
        else:
            table[b] = chr(256 + extra)
            extra += 1
    # id order: the printable bytes first, then the remapped ones
    order = keep + [b for b in range(256) if b not in keep]
    return table, [table[b] for b in order]


def _kind(ch):
    cat = unicodedata.category(ch)
    if ch.isspace():
        return "space"
    return {"L": "letter", "N": "number"}.get(cat[0], "other")


def pre_tokenize(text):
    """Split cleaned text the way CLIP's regex does (first matching alternative wins)."""
    out, i, n = [], 0, len(text)
    while i < n:
        for special in (SOT_TEXT, EOT_TEXT):
            if text.startswith(special, i):
                out.append(special)
                i += len(special)
                break
        else:
            c = next((c for c in CONTRACTIONS if text.startswith(c, i)), None)
            kind = _kind(text[i])
            if c is not None:
                out.append(c)
                i += len(c)
            elif kind == "space":
                i += 1
            elif kind == "number":          # digits are single tokens
                out.append(text[i])
                i += 1
            else:                           # a run of letters, or of "other"
                j = i + 1
                while j < n and _kind(text[j]) == kind:
                    j += 1
                out.append(text[i:j])
                i = j
    return out


def clean(text):
    text = unicodedata.normalize("NFC", html.unescape(html.unescape(text)))
    return " ".join(text.split()).lower()


class Tokenizer:
    def __init__(self, vocab_path=DEFAULT_VOCAB):
        self.byte_table, alphabet = byte_alphabet()
        lines = gzip.open(vocab_path, "rt", encoding="utf-8").read().split("\n")
        merges = [tuple(l.split()) for l in lines[1:49152 - 256 - 2 + 1]]  # CLIP's merge count
        vocab = alphabet + [a + "</w>" for a in alphabet] + ["".join(m) for m in merges]
        vocab += [SOT_TEXT, EOT_TEXT]
        self.ids = {tok: i for i, tok in enumerate(vocab)}
        self.rank = {m: i for i, m in enumerate(merges)}
        self.sot, self.eot = self.ids[SOT_TEXT], self.ids[EOT_TEXT]
        self.vocab_size = len(vocab)
        self._cache = {}

    def bpe(self, word):
        """Merge a byte-mapped word (last symbol marked </w>) by merge rank."""
        if word in self._cache:
            return self._cache[word]
        parts = list(word[:-1]) + [word[-1] + "</w>"]
        while len(parts) > 1:
            pairs = [(self.rank.get((a, b), None), k) for k, (a, b) in enumerate(zip(parts, parts[1:]))]
            ranked = [p for p in pairs if p[0] is not None]
            if not ranked:
                break
            best = min(ranked)[0]
            a, b = next((parts[k], parts[k + 1]) for r, k in ranked if r == best)
            merged, k = [], 0
            while k < len(parts):   # merge every non-overlapping (a, b), left to right
                if k + 1 < len(parts) and parts[k] == a and parts[k + 1] == b:
                    merged.append(a + b)
                    k += 2
                else:
                    merged.append(parts[k])
                    k += 1
            parts = merged
        self._cache[word] = parts
        return parts

    def encode(self, text):
        """BPE ids of text, without sot/eot."""
        ids = []
        for piece in pre_tokenize(clean(text)):
            if piece in (SOT_TEXT, EOT_TEXT):
                ids.append(self.ids[piece])
                continue
            mapped = "".join(self.byte_table[b] for b in piece.encode("utf-8"))
            ids.extend(self.ids[p] for p in self.bpe(mapped))
        return ids

    def tokens(self, text, context=77):
        """[sot] + encode(text) + [eot], zero-padded to `context`; too long is an error."""
        ids = [self.sot] + self.encode(text) + [self.eot]
        if len(ids) > context:
            raise ValueError(f"label {text!r} is {len(ids)} tokens, longer than the context {context}")
        return ids + [0] * (context - len(ids))
