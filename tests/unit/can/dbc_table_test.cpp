// The static table of dbc_table.hpp against the DBC file itself, parsed here with a small
// parser of the subset the project's DBC uses (BO_, SG_, BA_ on messages). A difference in
// any field of any signal, a signal or message on one side only, or an attribute that
// differs fails the test, naming it.

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "s2d/drivers/can/dbc_table.hpp"

namespace s2d::drivers::can {
namespace {

struct DbcSignal {
  std::string name;
  int start_bit = 0;
  int length = 0;
  bool little_endian = true;
  bool is_signed = false;
  double factor = 0, offset = 0, min = 0, max = 0;
  std::string unit;
};

struct DbcMessage {
  std::uint32_t id = 0;
  std::string name;
  int length = 0;
  std::vector<DbcSignal> signals;
  std::map<std::string, std::string> attributes;
};

// std::regex is avoided: GCC 12 warns inside it under -fsanitize (maybe-uninitialized).
std::map<std::uint32_t, DbcMessage> parse_dbc(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << "cannot open " << path;
  std::map<std::uint32_t, DbcMessage> messages;
  std::string line;
  DbcMessage* current = nullptr;
  while (std::getline(in, line)) {
    if (line.rfind("BO_ ", 0) == 0) {
      unsigned id = 0;
      char name[64] = {};
      int length = 0;
      char sender[64] = {};
      if (std::sscanf(line.c_str(), "BO_ %u %63[^:]: %d %63s", &id, name, &length, sender) != 4) {
        ADD_FAILURE() << "BO_ line not understood: " << line;
        continue;
      }
      current = &messages[id];
      current->id = id;
      current->name = name;
      current->length = length;
    } else if (line.rfind(" SG_ ", 0) == 0) {
      EXPECT_NE(current, nullptr) << "SG_ outside a BO_: " << line;
      char name[64] = {};
      int start = 0, length = 0;
      char order = 0, sign = 0;
      double factor = 0, offset = 0, min = 0, max = 0;
      int consumed = 0;
      const int n = std::sscanf(line.c_str(), " SG_ %63s : %d|%d@%c%c (%lf,%lf) [%lf|%lf] %n", name, &start, &length,
                                &order, &sign, &factor, &offset, &min, &max, &consumed);
      const std::size_t open = static_cast<std::size_t>(consumed);
      const std::size_t close = line.find('"', open + 1);
      if (n != 9 || current == nullptr || open >= line.size() || line[open] != '"' || close == std::string::npos) {
        ADD_FAILURE() << "SG_ line not understood: " << line;
        continue;
      }
      DbcSignal sig;
      sig.name = name;
      sig.start_bit = start;
      sig.length = length;
      sig.little_endian = order == '1';
      sig.is_signed = sign == '-';
      sig.factor = factor;
      sig.offset = offset;
      sig.min = min;
      sig.max = max;
      sig.unit = line.substr(open + 1, close - open - 1);
      current->signals.push_back(sig);
    } else if (line.rfind("BA_ \"", 0) == 0 && line.find("\" BO_ ") != std::string::npos) {
      char attribute[64] = {};
      unsigned id = 0;
      char value[64] = {};
      if (std::sscanf(line.c_str(), "BA_ \"%63[^\"]\" BO_ %u %63[^;];", attribute, &id, value) != 3) {
        ADD_FAILURE() << "BA_ line not understood: " << line;
        continue;
      }
      messages[id].attributes[attribute] = value;
    }
  }
  return messages;
}

TEST(DbcTable, MatchesTheDbcFileFieldByField) {
  const auto dbc = parse_dbc(dbc_source_path());
  ASSERT_EQ(dbc.size(), kMessages.size());
  for (const MessageSpec& spec : kMessages) {
    SCOPED_TRACE(std::string(spec.name));
    const auto it = dbc.find(spec.id);
    ASSERT_NE(it, dbc.end()) << "message id " << spec.id << " not in the DBC";
    const DbcMessage& msg = it->second;
    EXPECT_EQ(msg.name, spec.name);
    EXPECT_EQ(msg.length, spec.length);
    EXPECT_EQ(msg.attributes.at("S2D_E2E_DataID"), std::to_string(spec.data_id));
    EXPECT_EQ(msg.attributes.at("GenMsgCycleTime"), std::to_string(spec.cycle_ms));
    ASSERT_EQ(msg.signals.size(), spec.signals.size());
    for (std::size_t i = 0; i < spec.signals.size(); ++i) {
      const SignalSpec& s = spec.signals[i];
      const DbcSignal& d = msg.signals[i];
      SCOPED_TRACE(std::string(s.name));
      EXPECT_EQ(d.name, s.name);
      EXPECT_EQ(d.start_bit, s.start_bit);
      EXPECT_EQ(d.length, s.length);
      EXPECT_TRUE(d.little_endian) << "the project uses Intel byte order only";
      EXPECT_EQ(d.is_signed, s.is_signed);
      EXPECT_DOUBLE_EQ(d.factor, s.factor);
      EXPECT_DOUBLE_EQ(d.offset, s.offset);
      EXPECT_DOUBLE_EQ(d.min, s.min);
      EXPECT_DOUBLE_EQ(d.max, s.max);
      EXPECT_EQ(d.unit, s.unit);
    }
  }
}

TEST(DbcTable, HeaderOfEveryMessageIsTheE2eLayout) {
  for (const MessageSpec& spec : kMessages) {
    ASSERT_GE(spec.signals.size(), 2U);
    EXPECT_EQ(spec.signals[0].start_bit, 0);
    EXPECT_EQ(spec.signals[0].length, 8);
    EXPECT_EQ(spec.signals[1].start_bit, 8);
    EXPECT_EQ(spec.signals[1].length, 4);
    EXPECT_DOUBLE_EQ(spec.signals[1].max, 14.0);
    // Signals do not overlap and stay inside the frame.
    std::uint64_t used = 0;
    for (const SignalSpec& s : spec.signals) {
      ASSERT_LE(s.start_bit + s.length, 8 * spec.length) << s.name;
      const std::uint64_t field = ((std::uint64_t{1} << s.length) - 1) << s.start_bit;
      EXPECT_EQ(used & field, 0U) << s.name << " overlaps";
      used |= field;
    }
  }
}

TEST(DbcTable, DocumentsTheChecksumItUses) {
  std::ifstream in(dbc_source_path());
  std::stringstream text;
  text << in.rdbuf();
  const std::string dbc = text.str();
  for (const char* phrase : {"polynomial 0x1D", "initial value 0x00", "final XOR 0x00", "low byte first",
                             "payload bytes 1 to 7", "counts 0..14", "is 0x37"}) {
    EXPECT_NE(dbc.find(phrase), std::string::npos) << phrase;
  }
}

}  // namespace
}  // namespace s2d::drivers::can
