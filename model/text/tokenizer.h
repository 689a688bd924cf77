#pragma once
// OpenAI CLIP's byte-level BPE text tokenizer (CLIP's simple_tokenizer.py and
// clip.tokenize), for SPEC §5: ids = [SOT] + BPE(clean(text)) + [EOT], zero-padded to
// the context (77).
//
// clean(text), as CLIP: ftfy.fix_text (NOT replicated, see below), html.unescape twice,
// strip; whitespace runs (the `regex` module's \s) -> one space, strip; Python's
// str.lower() (full Unicode, incl. U+0130 -> "i\u0307" and the final-sigma rule).
// Pre-tokenisation is CLIP's regex
//   <\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+
// (re.IGNORECASE), written as a scanner; each piece's UTF-8 bytes go through CLIP's
// byte -> unicode table and BPE (merges ranked by line order, last symbol in its
// "</w>" end-of-word form). A piece that is exactly "<|startoftext|>" or "<|endoftext|>"
// maps straight to SOT / EOT, as CLIP's BPE cache does.
//
// Not replicated: ftfy.fix_text (mojibake repair, NFC, ligature/width fixes, control
// character removal, and its own extra HTML unescape of texts without '<'). It is the
// identity on the plain ASCII labels of the test cases; other text may differ from CLIP.
// Unicode tables come from Python 3.11's unicodedata (Unicode 14.0); `regex` releases
// with a newer Unicode treat the code points assigned since as letters/numbers.
//
// Thread safety: every const member may be called concurrently. The BPE cache (piece ->
// ids) is shared by all calls and guarded by a std::shared_mutex (readers share, an
// insertion is exclusive); it holds at most kMaxCacheEntries pieces, after which new
// pieces are merged without being cached. Results never depend on the cache.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace imutext {

class ClipTokenizer {
 public:
  static constexpr std::size_t kMaxCacheEntries = 1 << 16;

  // bpe_simple_vocab_16e6.txt.gz (gzip, read with zlib): a header line, then the merges.
  static ClipTokenizer from_gz(const std::string& path);
  // The same text, uncompressed. As CLIP: lines [1, 48895) are used (line 0 is the
  // header); each line's whitespace-separated fields, joined, are one vocabulary entry
  // after the 512 byte tokens, and a two-field line is a merge ranked by its position.
  static ClipTokenizer from_merges(std::string_view merges_text);

  ClipTokenizer(ClipTokenizer&&) noexcept;
  ClipTokenizer& operator=(ClipTokenizer&&) noexcept;
  ~ClipTokenizer();

  // BPE ids of clean(text), no SOT/EOT. Invalid UTF-8 throws imutext::Error.
  std::vector<int32_t> encode(std::string_view text) const;
  // [SOT] + encode(text) + [EOT], zero-padded to `context`. Longer than `context`: an
  // Error naming the token count, or with truncate, the first `context` ids with the
  // last one replaced by EOT (clip.tokenize(truncate=True)). context must be >= 1.
  std::vector<int32_t> tokenize(std::string_view text, int context = 77, bool truncate = false) const;

  int32_t sot() const;
  int32_t eot() const;
  std::size_t vocab_size() const;
  // The BPE cache, for benchmarks and tests.
  void clear_cache() const;
  std::size_t cache_size() const;

 private:
  struct Impl;
  explicit ClipTokenizer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The pieces of the pipeline, exposed for tests and tools. Text in std::u32string is
// code points; UTF-8 in std::string.
namespace clip_text {

// Strict UTF-8 (no overlongs, surrogates or code points above U+10FFFF); errors name the
// byte offset of the offending sequence.
std::u32string decode_utf8(std::string_view utf8);
std::string encode_utf8(std::u32string_view text);

// CLIP's byte -> unicode table: printable latin-1 bytes (0x21-0x7E, 0xA1-0xAC,
// 0xAE-0xFF) map to themselves, the other 68 bytes to 256 + n in byte order.
const std::array<char32_t, 256>& bytes_to_unicode();

bool is_letter(char32_t c);        // general category L*
bool is_number(char32_t c);        // general category N*
bool is_regex_space(char32_t c);   // the `regex` module's \s (Unicode White_Space)
bool is_python_space(char32_t c);  // Python's str.isspace() (adds U+001C-U+001F)

std::u32string html_unescape(std::u32string_view text);     // Python's html.unescape
std::u32string basic_clean(std::u32string_view text);       // unescape twice, strip
std::u32string whitespace_clean(std::u32string_view text);  // \s+ -> ' ', strip
std::u32string python_lower(std::u32string_view text);      // Python's str.lower()
// The whole of CLIP's cleaning: basic_clean, whitespace_clean, lower.
std::string clean(std::string_view utf8);
// CLIP's regex over cleaned text: the matched pieces, in order, as UTF-8.
std::vector<std::string> pre_tokenize(std::string_view cleaned_utf8);

}  // namespace clip_text

// Generated tables (model/text/tables/unicode_tables.cpp, html_entities.cpp; made by
// tools/gen_text_tables.py).
namespace detail {
struct CodepointRange {
  char32_t lo, hi;  // inclusive
};
struct LowerEntry {
  char32_t cp;
  char32_t out[2];  // out[1] == 0 when the mapping is one code point
};
struct HtmlEntity {
  const char* name;   // without the leading '&', with the ';' if the name has one
  const char* value;  // UTF-8
};
struct CharrefFix {
  char32_t from, to;
};
extern const CodepointRange kLetterRanges[];
extern const std::size_t kLetterRangesCount;
extern const CodepointRange kNumberRanges[];
extern const std::size_t kNumberRangesCount;
extern const CodepointRange kCaseIgnorableRanges[];
extern const std::size_t kCaseIgnorableRangesCount;
extern const CodepointRange kCasedRanges[];
extern const std::size_t kCasedRangesCount;
extern const LowerEntry kLowerMap[];
extern const std::size_t kLowerMapCount;
extern const HtmlEntity kHtmlEntities[];
extern const std::size_t kHtmlEntityCount;
extern const CharrefFix kHtmlInvalidCharrefs[];
extern const std::size_t kHtmlInvalidCharrefCount;
extern const char32_t kHtmlInvalidCodepoints[];
extern const std::size_t kHtmlInvalidCodepointCount;
}  // namespace detail

}  // namespace imutext
