#!/usr/bin/python3
# Generator of model/text/tables/unicode_tables.cpp and model/text/tables/html_entities.cpp
# (the imutext CLIP tokenizer's tables). Run from the repository:
#   /usr/bin/python3 tools/gen_text_tables.py model/text/tables
# The tables reflect that Python's unicodedata version and html module (both named in
# the generated header); the committed files were made with Python 3.11.2, unicodedata
# 14.0.0.
import html, html.entities, sys, unicodedata

if len(sys.argv) != 2:
    sys.exit("usage: /usr/bin/python3 tools/gen_text_tables.py <output directory, e.g. model/text/tables>")
out_dir = sys.argv[1]

def ranges(pred):
    out, start = [], None
    for cp in range(0x110001):
        ok = cp <= 0x10FFFF and not (0xD800 <= cp <= 0xDFFF) and pred(chr(cp))
        if ok and start is None:
            start = cp
        elif not ok and start is not None:
            out.append((start, cp - 1)); start = None
    return out

def emit_ranges(name, rs):
    lines = [f"extern const CodepointRange {name}[] = {{"]
    row = []
    for lo, hi in rs:
        row.append(f"{{0x{lo:X}, 0x{hi:X}}}")
        if len(row) == 6:
            lines.append("    " + ", ".join(row) + ","); row = []
    if row: lines.append("    " + ", ".join(row) + ",")
    lines.append("};")
    lines.append(f"extern const std::size_t {name}Count = {len(rs)};")
    return "\n".join(lines)

SIGMA = "\u03a3"
def lower_last(s): return s.lower()[-1]
# Python's str.lower() maps U+03A3 to final sigma U+03C2 when it follows a cased
# character (skipping case-ignorable ones) and no cased character follows (again
# skipping case-ignorable ones). Both properties are probed through str.lower() itself.
def ignorable(c):
    if c == SIGMA: return False
    return lower_last("A" + c + SIGMA) == "\u03c2" and ("A" + SIGMA + c).lower()[1] == "\u03c2"
def cased_not_ignorable(c):
    if c == SIGMA: return True
    return not ignorable(c) and lower_last(c + SIGMA) == "\u03c2"

letters = ranges(lambda c: unicodedata.category(c)[0] == "L")
numbers = ranges(lambda c: unicodedata.category(c)[0] == "N")
ign = ranges(ignorable)
cased = ranges(cased_not_ignorable)
lower = []
for cp in range(0x110000):
    if 0xD800 <= cp <= 0xDFFF: continue
    l = chr(cp).lower()
    if l != chr(cp):
        assert len(l) <= 2
        lower.append((cp, [ord(x) for x in l] + [0] * (2 - len(l))))

hdr = (
"// GENERATED FILE - do not edit. Generated with /usr/bin/python3 (Python %s, unicodedata\n"
"// %s) by tools/gen_text_tables.py, which writes model/text/tables/unicode_tables.cpp and\n"
"// model/text/tables/html_entities.cpp.\n" % (sys.version.split()[0], unicodedata.unidata_version))

u = [hdr,
"// Unicode tables of the CLIP tokenizer (model/text/tokenizer.cpp):\n"
"//  - kLetterRanges / kNumberRanges: code points of general category L* / N*, for the\n"
"//    pre-tokeniser regex's \\p{L} and \\p{N};\n"
"//  - kLowerMap: every code point c with chr(c).lower() != chr(c), mapped to the (one or\n"
"//    two) code points of Python's str.lower() (U+0130 is the only two-code-point one);\n"
"//    U+03A3 is listed with its default U+03C3, the final-sigma rule is in tokenizer.cpp;\n"
"//  - kCaseIgnorableRanges / kCasedRanges: the Case_Ignorable and (non-ignorable) Cased\n"
"//    code points, as Python's str.lower() uses them for the final-sigma rule, probed\n"
"//    through str.lower() itself.\n",
"#include <cstddef>\n\n#include \"model/text/tokenizer.h\"\n\nnamespace imutext::detail {\n",
emit_ranges("kLetterRanges", letters), "",
emit_ranges("kNumberRanges", numbers), "",
emit_ranges("kCaseIgnorableRanges", ign), "",
emit_ranges("kCasedRanges", cased), "",
"extern const LowerEntry kLowerMap[] = {"]
row = []
for cp, o in lower:
    row.append("{0x%X, {0x%X, 0x%X}}" % (cp, o[0], o[1]))
    if len(row) == 4: u.append("    " + ", ".join(row) + ","); row = []
if row: u.append("    " + ", ".join(row) + ",")
u += ["};", f"extern const std::size_t kLowerMapCount = {len(lower)};", "",
      "}  // namespace imutext::detail", ""]
open(f"{out_dir}/unicode_tables.cpp", "w").write("\n".join(u))

def cstr(s):
    b = s.encode("utf-8")
    out = []
    for x in b:
        ch = chr(x)
        if 0x20 <= x < 0x7F and ch not in '"\\?':
            out.append(ch)
        else:
            out.append("\\%03o" % x)
    return '"' + "".join(out) + '"'

ents = sorted(html.entities.html5.items(), key=lambda kv: kv[0].encode("utf-8"))
h = [hdr,
"// HTML unescaping tables of the CLIP tokenizer, copied from Python's html module:\n"
"//  - kHtmlEntities: all %d names of html.entities.html5 (with the trailing ';' where the\n"
"//    name has one; %d names also exist without it), sorted by bytes, value in UTF-8;\n"
"//  - kHtmlInvalidCharrefs: html._invalid_charrefs (numeric references replaced by\n"
"//    another character, mostly windows-1252);\n"
"//  - kHtmlInvalidCodepoints: html._invalid_codepoints (numeric references dropped).\n"
% (len(ents), sum(1 for k, _ in ents if not k.endswith(";"))),
"#include <cstddef>\n\n#include \"model/text/tokenizer.h\"\n\nnamespace imutext::detail {\n",
"extern const HtmlEntity kHtmlEntities[] = {"]
for k, v in ents:
    h.append(f"    {{{cstr(k)}, {cstr(v)}}},")
h += ["};", f"extern const std::size_t kHtmlEntityCount = {len(ents)};", "",
      "extern const CharrefFix kHtmlInvalidCharrefs[] = {"]
for k, v in sorted(html._invalid_charrefs.items()):
    assert len(v) == 1
    h.append(f"    {{0x{k:X}, 0x{ord(v):X}}},")
h += ["};", f"extern const std::size_t kHtmlInvalidCharrefCount = {len(html._invalid_charrefs)};", "",
      "extern const char32_t kHtmlInvalidCodepoints[] = {"]
cps = sorted(html._invalid_codepoints)
for i in range(0, len(cps), 8):
    h.append("    " + ", ".join(f"0x{c:X}" for c in cps[i:i+8]) + ",")
h += ["};", f"extern const std::size_t kHtmlInvalidCodepointCount = {len(cps)};", "",
      "}  // namespace imutext::detail", ""]
open(f"{out_dir}/html_entities.cpp", "w").write("\n".join(h))
print(len(letters), len(numbers), len(ign), len(cased), len(lower), len(ents))

