// The static table of dbc_table.hpp against the DBC file itself, parsed here with a small
// parser of the subset the project's DBC uses (BO_, SG_, BA_ on messages). A difference in
// any field of any signal, a signal or message on one side only, or an attribute that
// differs fails the test, naming it.

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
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

std::map<std::uint32_t, DbcMessage> parse_dbc(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << "cannot open " << path;
  std::map<std::uint32_t, DbcMessage> messages;
  const std::regex bo(R"(^BO_ (\d+) (\w+): (\d+) (\w+)\s*$)");
  const std::regex sg(
      R"(^ SG_ (\w+) : (\d+)\|(\d+)@([01])([+-]) \(([-0-9.eE]+),([-0-9.eE]+)\) \[([-0-9.eE]+)\|([-0-9.eE]+)\] \"([^\"]*)\" (\w+)\s*$)");
  const std::regex ba(R"(^BA_ \"(\w+)\" BO_ (\d+) ([-0-9.]+);\s*$)");
  std::string line;
  DbcMessage* current = nullptr;
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_match(line, m, bo)) {
      const auto id = static_cast<std::uint32_t>(std::stoul(m[1]));
      current = &messages[id];
      current->id = id;
      current->name = m[2];
      current->length = std::stoi(m[3]);
    } else if (std::regex_match(line, m, sg)) {
      EXPECT_NE(current, nullptr) << "SG_ outside a BO_: " << line;
      if (current == nullptr) continue;
      DbcSignal s;
      s.name = m[1];
      s.start_bit = std::stoi(m[2]);
      s.length = std::stoi(m[3]);
      s.little_endian = m[4] == "1";
      s.is_signed = m[5] == "-";
      s.factor = std::stod(m[6]);
      s.offset = std::stod(m[7]);
      s.min = std::stod(m[8]);
      s.max = std::stod(m[9]);
      s.unit = m[10];
      current->signals.push_back(s);
    } else if (std::regex_match(line, m, ba)) {
      messages[static_cast<std::uint32_t>(std::stoul(m[2]))].attributes[m[1]] = m[3];
    } else if (line.rfind(" SG_", 0) == 0 || line.rfind("BO_ ", 0) == 0) {
      ADD_FAILURE() << "line not understood by the test's parser: " << line;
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
