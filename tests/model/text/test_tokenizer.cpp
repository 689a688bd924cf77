// Tests of the CLIP tokenizer (model/text/tokenizer.h). Expected strings of the cleaning and
// pre-tokenising tests were computed with Python 3.11's html, str.lower() and the `regex`
// module (CLIP's regex, re.IGNORECASE); the 141 cases of ../shared/data/clip are CLIP's own
// ids. Tests that need that folder skip when it is absent.
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "imutext/error.h"
#include "model/text/tokenizer.h"

namespace {

using imutext::ClipTokenizer;
using imutext::Error;
namespace ct = imutext::clip_text;

std::string u8(std::u32string_view s) { return ct::encode_utf8(s); }

TEST(ClipTokenizerText, BytesToUnicodeKnownEntriesAndBijection) {
  const auto& t = ct::bytes_to_unicode();
  EXPECT_EQ(t['!'], U'!');
  EXPECT_EQ(t['a'], U'a');
  EXPECT_EQ(t['~'], U'~');
  EXPECT_EQ(t[0xA1], char32_t{0xA1});
  EXPECT_EQ(t[0xFF], char32_t{0xFF});
  EXPECT_EQ(t[0x00], char32_t{0x100});
  EXPECT_EQ(t[' '], char32_t{0x120});  // the familiar "Ġ"
  EXPECT_EQ(t[0x7F], char32_t{0x121});
  EXPECT_EQ(t[0xA0], char32_t{0x142});
  EXPECT_EQ(t[0xAD], char32_t{0x143});
  std::set<char32_t> seen(t.begin(), t.end());
  EXPECT_EQ(seen.size(), 256u);
  for (char32_t c : t) EXPECT_TRUE(c >= 0x21 && c <= 0x143) << static_cast<uint32_t>(c);
}

TEST(ClipTokenizerText, Utf8RoundTrip) {
  const std::string s = "a\xC3\xA9\xE2\x82\xAC\xF0\x9F\x98\x80";
  const std::u32string d = ct::decode_utf8(s);
  EXPECT_EQ(d, (std::u32string{U'a', 0xE9, 0x20AC, 0x1F600}));
  EXPECT_EQ(ct::encode_utf8(d), s);
}

TEST(ClipTokenizerText, InvalidUtf8NamesTheOffset) {
  const std::vector<std::pair<std::string, int>> bad = {
      {"\xC0\xAF", 0},            // overlong '/'
      {"a\xE0\x80\xAF", 1},       // overlong 3-byte
      {"ab\xF0\x80\x80\xAF", 2},  // overlong 4-byte
      {"ab\xE2\x82", 2},          // truncated by the end
      {"ab\xE2\x82x", 2},         // truncated by a non-continuation byte
      {"abc\x80", 3},             // lone continuation byte
      {"\xED\xA0\x80", 0},        // surrogate U+D800
      {"ok \xED\xBF\xBF", 3},     // surrogate U+DFFF
      {"\xF4\x90\x80\x80", 0},    // above U+10FFFF
      {"xy\xFF", 2},              // never valid
  };
  const ClipTokenizer tok = ClipTokenizer::from_merges("#version\n");
  for (const auto& [text, offset] : bad) {
    for (int pass = 0; pass < 2; ++pass) {
      try {
        if (pass == 0) {
          ct::decode_utf8(text);
        } else {
          tok.encode(text);
        }
        ADD_FAILURE() << "accepted invalid UTF-8 at offset " << offset;
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("byte offset " + std::to_string(offset)), std::string::npos) << e.what();
      }
    }
  }
}

TEST(ClipTokenizerText, HtmlUnescapeAsPython) {
  const std::vector<std::pair<std::u32string, std::u32string>> cases = {
      {U"&amp;", U"&"},
      {U"&amp;amp;", U"&amp;"},
      {U"&ampx", U"&x"},
      {U"&notit;", U"\U000000ACit;"},
      {U"&#65;&#x42;&#X43z", U"ABCz"},
      {U"&#0;", U"\U0000FFFD"},
      {U"&#128;&#x9f;", U"\U000020AC\U00000178"},
      {U"&#xD800;", U"\U0000FFFD"},
      {U"a&#1;b", U"ab"},
      {U"&#99999999999;", U"\U0000FFFD"},
      {U"&#;&#x;", U"&#;&#x;"},
      {U"&bogus; &", U"&bogus; &"},
      {U"&lt&gt;", U"<>"},
      {U"&&lt;", U"&<"},
      {U"&NotNestedGreaterGreater;", U"\U00002AA2\U00000338"},
      {U"&#x110000;", U"\U0000FFFD"},
      {U"&#13;", U"\U0000000D"},
      {U"&AMP", U"&"},
      {U"&amp", U"&"},
  };
  for (const auto& [in, want] : cases) EXPECT_EQ(u8(ct::html_unescape(in)), u8(want)) << u8(in);
}

TEST(ClipTokenizerText, CleanAsClip) {
  // whitespace_clean(basic_clean(text)) without ftfy
  const std::vector<std::pair<std::u32string, std::u32string>> cases = {
      {U"  multiple   spaces\U00000009and\U00000009tabs  ", U"multiple spaces and tabs"},
      {U" a\U00000009\U0000000A b\U000000A0c\U00003000 ", U"a b c"},
      {U"a\U0000001Cb", U"a\U0000001Cb"},
      {U" \U0000001C a \U0000001F", U"a"},
      {U"x\U00002028\U00002029y\U00000085z", U"x y z"},
      {U"sit&amp;amp;stand", U"sit&stand"},
      {U" &nbsp;a&nbsp; ", U"a"},
      {U"&#32;&#9;x", U"x"},
  };
  for (const auto& [in, want] : cases) EXPECT_EQ(u8(ct::whitespace_clean(ct::basic_clean(in))), u8(want)) << u8(in);
  EXPECT_EQ(ct::clean("  Stand &amp;lt;STILL&amp;gt;  "), "stand <still>");
}

TEST(ClipTokenizerText, LowerAsPython) {
  const std::vector<std::pair<std::u32string, std::u32string>> cases = {
      {U"\U00000391\U000003A3", U"\U000003B1\U000003C2"},
      {U"\U000003A3\U00000391", U"\U000003C3\U000003B1"},
      {U"\U00000130", U"i\U00000307"},
      {U"\U000000C0\U000000C9Z", U"\U000000E0\U000000E9z"},
      {U"\U000003A3", U"\U000003C3"},
      {U"A\U000003A3'B", U"a\U000003C3'b"},
      {U"A\U000003A3'", U"a\U000003C2'"},
      {U"A'\U000003A3", U"a'\U000003C2"},
      {U"\U00001E9E\U00002160\U000024B6", U"\U000000DF\U00002170\U000024D0"},
      {U"\U000003A3\U000003A3", U"\U000003C3\U000003C2"},
      {U"\U00010400", U"\U00010428"},
  };
  for (const auto& [in, want] : cases) EXPECT_EQ(u8(ct::python_lower(in)), u8(want)) << u8(in);
}

TEST(ClipTokenizerText, PreTokenizeAsClipRegex) {
  const std::vector<std::pair<std::u32string, std::vector<std::u32string>>> cases = {
      {U"it's a t-pose", {U"it", U"'s", U"a", U"t", U"-", U"pose"}},
      {U"walk,then run!", {U"walk", U",", U"then", U"run", U"!"}},
      {U"x'\U0000017F", {U"x", U"'\U0000017F"}},
      {U"a\U00000345b", {U"a", U"b"}},
      {U"!<|endoftext|>", {U"!<|", U"endoftext", U"|>"}},
      {U"<|startoftext|>hi", {U"<|startoftext|>", U"hi"}},
      {U"12.5s", {U"1", U"2", U".", U"5", U"s"}},
      {U"\U000065E5\U0000672C\U00008A9E", {U"\U000065E5\U0000672C\U00008A9E"}},
      {U"e\U00000301", {U"e", U"\U00000301"}},
      {U"\U00000661\U00000662", {U"\U00000661", U"\U00000662"}},
      {U"they're 'll'd 'x", {U"they", U"'re", U"'ll", U"'d", U"'", U"x"}},
      {U"<|\U0000017Ftartoftext|>", {U"<|\U0000017Ftartoftext|>"}},
      {U"a\U0000001Cb", {U"a", U"\U0000001C", U"b"}},
      {U"\U00002160\U00002161x", {U"\U00002160", U"\U00002161", U"x"}},
  };
  for (const auto& [in, want] : cases) {
    std::vector<std::string> w;
    for (const auto& p : want) w.push_back(u8(p));
    EXPECT_EQ(ct::pre_tokenize(u8(in)), w) << u8(in);
  }
}

// A hand-made vocabulary: header, then merges "w a", "wa l", "wal k</w>" (no trailing
// newline), so ids are 0..511 bytes, 512 "wa", 513 "wal", 514 "walk</w>", 515 SOT, 516 EOT.
constexpr const char* kTinyMerges = "#version: tiny\nw a\nwa l\nwal k</w>";

TEST(ClipTokenizerTiny, VocabularyAndBpe) {
  const ClipTokenizer tok = ClipTokenizer::from_merges(kTinyMerges);
  EXPECT_EQ(tok.vocab_size(), 517u);
  EXPECT_EQ(tok.sot(), 515);
  EXPECT_EQ(tok.eot(), 516);
  EXPECT_EQ(tok.encode("walk"), (std::vector<int32_t>{514}));
  EXPECT_EQ(tok.encode(" WALK\twalk "), (std::vector<int32_t>{514, 514}));
  // "wal" is w a l</w>: "w a" applies, "wa l" does not (the last symbol is l</w>).
  EXPECT_EQ(tok.encode("wal"), (std::vector<int32_t>{512, 256 + ('l' - '!')}));
  // byte ids: printable bytes in order from '!', then the others from 188
  EXPECT_EQ(tok.encode("x"), (std::vector<int32_t>{256 + ('x' - '!')}));
  EXPECT_EQ(tok.encode("xy"), (std::vector<int32_t>{'x' - '!', 256 + ('y' - '!')}));
  EXPECT_EQ(tok.encode("\xC3\xA9"), (std::vector<int32_t>{127, 358}));  // 0xC3, 0xA9</w>
  EXPECT_EQ(tok.encode("<|startoftext|>walk<|endoftext|>"), (std::vector<int32_t>{515, 514, 516}));
  EXPECT_TRUE(tok.encode("").empty());
  EXPECT_TRUE(tok.encode(" \t ").empty());
  // A trailing newline is one more (empty) vocabulary line, as in CLIP.
  EXPECT_EQ(ClipTokenizer::from_merges(std::string(kTinyMerges) + "\n").sot(), 516);
}

TEST(ClipTokenizerTiny, MergeRankOrderAndLeftToRight) {
  // "b c</w>" outranks "a b": abc -> a + bc</w>, and "a b" no longer applies.
  const ClipTokenizer t1 = ClipTokenizer::from_merges("h\nb c</w>\na b");
  EXPECT_EQ(t1.encode("abc"), (std::vector<int32_t>{'a' - '!', 512}));
  EXPECT_EQ(t1.encode("abx"), (std::vector<int32_t>{513, 256 + ('x' - '!')}));
  // "a a" merges left to right without overlap: aaa -> aa a</w> -> aaa</w>;
  // aaaa -> aa a a</w>, where neither "aa a" nor "a a</w>" is a merge.
  const ClipTokenizer t2 = ClipTokenizer::from_merges("h\na a\naa a</w>");
  EXPECT_EQ(t2.encode("aaa"), (std::vector<int32_t>{513}));
  EXPECT_EQ(t2.encode("aaaa"), (std::vector<int32_t>{512, 'a' - '!', 256 + ('a' - '!')}));
}

TEST(ClipTokenizerTiny, PaddingAndTruncation) {
  const ClipTokenizer tok = ClipTokenizer::from_merges(kTinyMerges);
  EXPECT_EQ(tok.tokenize("walk", 5), (std::vector<int32_t>{515, 514, 516, 0, 0}));
  EXPECT_EQ(tok.tokenize("walk walk", 4), (std::vector<int32_t>{515, 514, 514, 516}));
  EXPECT_EQ(tok.tokenize("", 3), (std::vector<int32_t>{515, 516, 0}));
  EXPECT_EQ(tok.tokenize("walk").size(), 77u);
  try {
    tok.tokenize("walk walk walk", 4);
    ADD_FAILURE() << "too long accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("5 tokens"), std::string::npos) << e.what();
  }
  EXPECT_EQ(tok.tokenize("walk walk walk", 4, true), (std::vector<int32_t>{515, 514, 514, 516}));
  EXPECT_EQ(tok.tokenize("walk walk walk", 2, true), (std::vector<int32_t>{515, 516}));
  EXPECT_EQ(tok.tokenize("walk", 1, true), (std::vector<int32_t>{516}));
  EXPECT_THROW(tok.tokenize("walk", 0, true), Error);
}

TEST(ClipTokenizerTiny, CacheDoesNotChangeResults) {
  const ClipTokenizer tok = ClipTokenizer::from_merges(kTinyMerges);
  const auto cold = tok.encode("walk wal walk x");
  EXPECT_EQ(tok.cache_size(), 3u);
  EXPECT_EQ(tok.encode("walk wal walk x"), cold);
  tok.clear_cache();
  EXPECT_EQ(tok.cache_size(), 0u);
  EXPECT_EQ(tok.encode("walk wal walk x"), cold);
}

// --- CLIP's own vocabulary and ids ------------------------------------------------------

const std::string kClipDir = IMUTEXT_SHARED_DIR "/data/clip";

struct Case {
  std::string text;
  std::vector<int32_t> ids;
};

std::vector<Case> load_cases() {
  std::ifstream f(kClipDir + "/tokenizer_cases.json");
  const auto j = nlohmann::json::parse(f);
  std::vector<Case> out;
  for (const auto& c : j.at("cases"))
    out.push_back({c.at("text").get<std::string>(), c.at("ids").get<std::vector<int32_t>>()});
  return out;
}

#define REQUIRE_CLIP_DATA()                                                   \
  if (!std::filesystem::exists(kClipDir + "/bpe_simple_vocab_16e6.txt.gz") || \
      !std::filesystem::exists(kClipDir + "/tokenizer_cases.json"))           \
  GTEST_SKIP() << "CLIP tokenizer data not found in " << kClipDir             \
               << " (bpe_simple_vocab_16e6.txt.gz, tokenizer_cases.json); skipping"

const ClipTokenizer& clip() {
  static const ClipTokenizer tok = ClipTokenizer::from_gz(kClipDir + "/bpe_simple_vocab_16e6.txt.gz");
  return tok;
}

TEST(ClipTokenizerData, Vocabulary) {
  REQUIRE_CLIP_DATA();
  EXPECT_EQ(clip().vocab_size(), 49408u);
  EXPECT_EQ(clip().sot(), 49406);
  EXPECT_EQ(clip().eot(), 49407);
}

TEST(ClipTokenizerData, AllCasesMatchClip) {
  REQUIRE_CLIP_DATA();
  const auto cases = load_cases();
  ASSERT_EQ(cases.size(), 141u);
  int matched = 0, long_cases = 0;
  for (const auto& c : cases) {
    std::vector<int32_t> got{49406};
    const auto body = clip().encode(c.text);
    got.insert(got.end(), body.begin(), body.end());
    got.push_back(49407);
    EXPECT_EQ(got, c.ids) << "text: \"" << c.text << "\"";
    matched += got == c.ids;
    if (c.ids.size() <= 77) {
      std::vector<int32_t> padded = c.ids;
      padded.resize(77, 0);
      EXPECT_EQ(clip().tokenize(c.text), padded) << c.text;
    } else {
      ++long_cases;
      try {
        clip().tokenize(c.text);
        ADD_FAILURE() << "a " << c.ids.size() << "-token text was accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(std::to_string(c.ids.size()) + " tokens"), std::string::npos) << e.what();
      }
      std::vector<int32_t> cut(c.ids.begin(), c.ids.begin() + 77);
      cut.back() = 49407;
      EXPECT_EQ(clip().tokenize(c.text, 77, true), cut);
    }
  }
  EXPECT_EQ(matched, 141);
  EXPECT_EQ(long_cases, 1);
  std::printf("[ tokenizer ] %d of %zu CLIP cases match\n", matched, cases.size());
}

TEST(ClipTokenizerData, ConcurrentUse) {
  REQUIRE_CLIP_DATA();
  const auto cases = load_cases();
  const ClipTokenizer tok = ClipTokenizer::from_gz(kClipDir + "/bpe_simple_vocab_16e6.txt.gz");
  std::vector<std::vector<std::vector<int32_t>>> got(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 3; ++rep) {
        got[t].clear();
        for (std::size_t k = 0; k < cases.size(); ++k) {
          const auto& c = cases[(k * (t + 1) * 37) % cases.size()];  // different orders
          got[t].push_back(tok.tokenize(c.text, 200));
        }
        if (t == 0 && rep == 1) tok.clear_cache();
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) {
    for (std::size_t k = 0; k < cases.size(); ++k) {
      std::vector<int32_t> want = cases[(k * (t + 1) * 37) % cases.size()].ids;
      want.resize(200, 0);
      EXPECT_EQ(got[t][k], want);
    }
  }
}

}  // namespace
