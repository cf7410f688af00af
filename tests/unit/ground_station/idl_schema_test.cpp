// The exporter's IDL parser and CDR decoder against the types fastddsgen generates: every type
// of idl/flowindi_msgs parses, and decoding the generated serialize() output gives back the
// values that were written, byte for byte to the last field.
#include "flowindi/ground_station/idl_schema.h"

#include <span>
#include <string>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>
#include <gtest/gtest.h>

#include "flowindi/runtime/topics.h"
#include "flowindi_msgs/idl_text.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/TelemetryPubSubTypes.h"
#include "flowindi_msgs/msg/TruthPubSubTypes.h"

namespace gs = flowindi::ground_station;
namespace msgs = flowindi_msgs::msg;

namespace {

gs::IdlSchema AllTypes() {
  gs::IdlSchema schema;
  for (const auto& source : flowindi_msgs::AllIdlSources()) schema.Parse(source.text, source.file);
  return schema;
}

template <class PubSubType>
std::vector<std::uint8_t> Serialize(const typename PubSubType::type& sample) {
  PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.m_typeSize);
  EXPECT_TRUE(type.serialize(const_cast<typename PubSubType::type*>(&sample), &payload));
  return std::vector<std::uint8_t>(payload.data, payload.data + payload.length);
}

struct Table {
  std::vector<std::string> columns;
  std::vector<std::string> cells;
  std::string Cell(const std::string& column) const {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      if (columns[i] == column) return cells.at(i);
    }
    ADD_FAILURE() << "no column " << column;
    return {};
  }
};

Table Decode(const gs::IdlSchema& schema, std::string_view wire_type,
             const std::vector<std::uint8_t>& payload, std::uint64_t max_array = 64) {
  const gs::StructSchema* type = schema.Find(wire_type);
  EXPECT_NE(type, nullptr) << wire_type;
  gs::CdrTableDecoder decoder(*type, max_array);
  Table table;
  table.columns = decoder.columns();
  std::string error;
  EXPECT_TRUE(decoder.Decode(payload, &table.cells, &error)) << error;
  EXPECT_EQ(table.cells.size(), table.columns.size());
  return table;
}

}  // namespace

TEST(IdlSchema, EveryTopicTypeParsesFromItsEmbeddedIdl) {
  const gs::IdlSchema schema = AllTypes();
  for (const auto& topic : flowindi::runtime::AllTopics()) {
    EXPECT_NE(schema.Find(topic.type_name), nullptr) << topic.type_name;
  }
  EXPECT_EQ(schema.Constant("flowindi_msgs::msg::IMAGE_MAX_BYTES"), 307200);
  EXPECT_EQ(schema.Constant("flowindi_msgs::msg::CONTROLLER_MODE_TOUCHDOWN"), 4);
}

TEST(IdlSchema, WireNamesMapToScopedNames) {
  EXPECT_EQ(gs::ScopedNameOfWireType("flowindi_msgs::msg::dds_::FlowState_"),
            "flowindi_msgs::msg::FlowState");
  EXPECT_EQ(gs::ScopedNameOfWireType("a::B"), "a::B");
}

TEST(IdlSchema, UnsupportedIdlIsRejectedWithItsLine) {
  gs::IdlSchema schema;
  try {
    schema.Parse("module m {\nstruct S {\n  wibble x;\n};\n};\n", "bad.idl");
    FAIL() << "no error";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "bad.idl:3: unknown type 'wibble'");
  }
}

// The error one IDL text gives, or "" if it parses.
std::string ParseError(const std::string& text) {
  gs::IdlSchema schema;
  try {
    schema.Parse(text, "c.idl");
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

TEST(IdlSchema, ConstantsThatOverflowSixtyFourBitsAreErrorsNotWrappedValues) {
  // GIVEN constant expressions whose value does not fit an int64 (the fuzzer's first finding was
  // the product), WHEN parsed, THEN each is refused at its line instead of wrapping.
  EXPECT_EQ(ParseError("const long long A = 131111111*1111111111111111111;\n"),
            "c.idl:1: integer expression overflows 64 bits");
  EXPECT_EQ(ParseError("\nconst long long A = 9223372036854775807 + 1;\n"),
            "c.idl:2: integer expression overflows 64 bits");
  EXPECT_EQ(ParseError("const long long A = -(-9223372036854775807 - 1);\n"),
            "c.idl:1: integer expression overflows 64 bits");
  // The largest values still parse, and arrays sized by constants keep working.
  EXPECT_EQ(ParseError("const long long A = -9223372036854775807 - 1;\n"
                       "const long N = 3 * (2 + 1);\nstruct S { double m[N]; };\n"),
            "");
}

TEST(IdlSchema, ArraysAndSequencesBeyondTwoToTheThirtyElementsAreRefused) {
  EXPECT_EQ(ParseError("struct S {\n long x[65536][65536];\n};\n"),
            "c.idl:2: array 'x' has more than 2^30 elements");
  EXPECT_EQ(ParseError("struct S { sequence<long, -1> x; };\n"), "c.idl:1: bad sequence bound");
  EXPECT_EQ(ParseError("struct S { long x[32768][32768]; };\n"), "");
}

TEST(CdrTableDecoder, DecodesFlowStateAsWritten) {
  // GIVEN a FlowState with distinctive values in every kind of field
  msgs::FlowState s;
  s.stamp_ns(-1234567890123);
  s.source_stamp_ns(987654321);
  s.sequence_number(18446744073709551615ull);
  s.flow_radps({0.1, -0.25, 1e-300});
  s.flow_rate_radps2({1.5, -2.5, 3.0});
  s.raw_flow_radps({-0.0, 123456.789, -1e10});
  s.age_s(0.011);
  s.rejected_count(4000000000u);
  s.valid(1);
  s.invalid_reason(7);
  // WHEN the generated serializer's bytes are decoded by the IDL
  const Table t = Decode(AllTypes(), "flowindi_msgs::msg::dds_::FlowState_",
                         Serialize<msgs::FlowStatePubSubType>(s));
  // THEN every column reads back the value written (doubles exactly: shortest round trip)
  const std::vector<std::string> expected_columns = {"stamp_ns",
                                                     "source_stamp_ns",
                                                     "sequence_number",
                                                     "flow_radps_0",
                                                     "flow_radps_1",
                                                     "flow_radps_2",
                                                     "flow_rate_radps2_0",
                                                     "flow_rate_radps2_1",
                                                     "flow_rate_radps2_2",
                                                     "raw_flow_radps_0",
                                                     "raw_flow_radps_1",
                                                     "raw_flow_radps_2",
                                                     "age_s",
                                                     "rejected_count",
                                                     "valid",
                                                     "invalid_reason",
                                                     "reserved_0",
                                                     "reserved_1"};
  EXPECT_EQ(t.columns, expected_columns);
  EXPECT_EQ(t.Cell("stamp_ns"), "-1234567890123");
  EXPECT_EQ(t.Cell("sequence_number"), "18446744073709551615");
  EXPECT_EQ(std::stod(t.Cell("flow_radps_0")), 0.1);
  EXPECT_EQ(std::stod(t.Cell("flow_radps_1")), -0.25);
  EXPECT_EQ(std::stod(t.Cell("flow_radps_2")), 1e-300);
  EXPECT_EQ(std::stod(t.Cell("raw_flow_radps_1")), 123456.789);
  EXPECT_EQ(t.Cell("raw_flow_radps_0"), "-0");
  EXPECT_EQ(std::stod(t.Cell("age_s")), 0.011);
  EXPECT_EQ(t.Cell("rejected_count"), "4000000000");
  EXPECT_EQ(t.Cell("valid"), "1");
  EXPECT_EQ(t.Cell("invalid_reason"), "7");
}

TEST(CdrTableDecoder, DecodesCharArraysAsText) {
  msgs::Health h;
  h.stamp_ns(5);
  h.uptime_s(12.5);
  h.state(2);
  std::array<char, 32> node{};
  std::string name = "controller";
  std::copy(name.begin(), name.end(), node.begin());
  h.node(node);
  std::array<char, 96> detail{};
  std::string text = "stale input, holding";
  std::copy(text.begin(), text.end(), detail.begin());
  h.detail(detail);
  const Table t =
      Decode(AllTypes(), "flowindi_msgs::msg::dds_::Health_", Serialize<msgs::HealthPubSubType>(h));
  EXPECT_EQ(t.Cell("node"), "controller");
  EXPECT_EQ(t.Cell("detail"), "stale input, holding");
  EXPECT_EQ(t.Cell("state"), "2");
  EXPECT_EQ(std::stod(t.Cell("uptime_s")), 12.5);
}

TEST(CdrTableDecoder, DecodesTelemetryAndTruthMatrices) {
  msgs::Telemetry tel;
  std::array<double, 9> g_inv{};
  for (std::size_t i = 0; i < 9; ++i) g_inv[i] = 0.125 * static_cast<double>(i) - 0.3;
  tel.effectiveness_inverse(g_inv);
  tel.mode(4);
  tel.dims(3);
  tel.fault_flags(64);
  tel.p_trace(2.75);
  const Table t = Decode(AllTypes(), "flowindi_msgs::msg::dds_::Telemetry_",
                         Serialize<msgs::TelemetryPubSubType>(tel));
  for (std::size_t i = 0; i < 9; ++i) {
    EXPECT_EQ(std::stod(t.Cell("effectiveness_inverse_" + std::to_string(i))), g_inv[i]);
  }
  EXPECT_EQ(t.Cell("mode"), "4");
  EXPECT_EQ(t.Cell("dims"), "3");
  EXPECT_EQ(t.Cell("fault_flags"), "64");
  EXPECT_EQ(std::stod(t.Cell("p_trace")), 2.75);

  msgs::Truth truth;
  truth.height_above_surface_m(2.5);
  truth.G({1, 2, 3, 4, 5, 6, 7, 8, 9.5});
  truth.touchdown(1);
  truth.impact_speed_mps(0.07);
  const Table r = Decode(AllTypes(), "flowindi_msgs::msg::dds_::Truth_",
                         Serialize<msgs::TruthPubSubType>(truth));
  EXPECT_EQ(std::stod(r.Cell("height_above_surface_m")), 2.5);
  EXPECT_EQ(std::stod(r.Cell("G_8")), 9.5);
  EXPECT_EQ(r.Cell("touchdown"), "1");
  EXPECT_EQ(std::stod(r.Cell("impact_speed_mps")), 0.07);
}

TEST(CdrTableDecoder, LeavesLargeArraysOutButWalksTheirBytes) {
  // GIVEN a camera frame (307200 pixels) WHEN decoded with the default array limit
  auto image = std::make_unique<msgs::Image>();
  image->width(240);
  image->height(240);
  image->step(240);
  image->fx_px(307.0);
  std::array<char, 16> frame{};
  frame[0] = 'b';
  image->frame_id(frame);
  const Table t = Decode(AllTypes(), "flowindi_msgs::msg::dds_::Image_",
                         Serialize<msgs::ImagePubSubType>(*image));
  // THEN the metadata is decoded and the pixels are listed as left out
  EXPECT_EQ(t.Cell("width"), "240");
  EXPECT_EQ(std::stod(t.Cell("fx_px")), 307.0);
  EXPECT_EQ(t.Cell("frame_id"), "b");
  const gs::IdlSchema schema = AllTypes();
  gs::CdrTableDecoder decoder(*schema.Find("flowindi_msgs::msg::dds_::Image_"), 64);
  ASSERT_EQ(decoder.omitted().size(), 1u);
  EXPECT_EQ(decoder.omitted()[0], "data[307200]");
}

TEST(CdrTableDecoder, WalksExactlyTheSerializedLengthOfEveryType) {
  // A decode that succeeds on the full payload and fails one byte short has consumed exactly
  // the bytes fastddsgen's serializer wrote: field order, sizes and alignment all agree.
  const gs::IdlSchema schema = AllTypes();
  const auto check = [&](std::string_view wire, const std::vector<std::uint8_t>& payload) {
    gs::CdrTableDecoder decoder(*schema.Find(wire), 64);
    std::vector<std::string> cells;
    std::string error;
    EXPECT_TRUE(decoder.Decode(payload, &cells, &error)) << wire << ": " << error;
    const std::span<const std::uint8_t> short_by_one(payload.data(), payload.size() - 1);
    EXPECT_FALSE(decoder.Decode(short_by_one, &cells, &error)) << wire;
  };
  check("flowindi_msgs::msg::dds_::FlowState_", Serialize<msgs::FlowStatePubSubType>({}));
  check("flowindi_msgs::msg::dds_::Health_", Serialize<msgs::HealthPubSubType>({}));
  check("flowindi_msgs::msg::dds_::Telemetry_", Serialize<msgs::TelemetryPubSubType>({}));
  check("flowindi_msgs::msg::dds_::Truth_", Serialize<msgs::TruthPubSubType>({}));
  check("flowindi_msgs::msg::dds_::Image_",
        Serialize<msgs::ImagePubSubType>(*std::make_unique<msgs::Image>()));
}

TEST(CdrTableDecoder, RejectsAnUnknownEncapsulation) {
  const gs::IdlSchema schema = AllTypes();
  gs::CdrTableDecoder decoder(*schema.Find("flowindi_msgs::msg::dds_::FlowState_"), 64);
  std::vector<std::uint8_t> payload = Serialize<msgs::FlowStatePubSubType>({});
  payload[1] = 0x03;  // PL_CDR_LE: parameter lists are not what the recorder writes
  std::vector<std::string> cells;
  std::string error;
  EXPECT_FALSE(decoder.Decode(payload, &cells, &error));
  EXPECT_NE(error.find("encapsulation"), std::string::npos);
}

TEST(IdlSchema, ParsesNestedStructsSequencesAndStrings) {
  // GIVEN IDL beyond what flowindi_msgs uses today
  gs::IdlSchema schema;
  schema.Parse(R"(module m { const int32 N = 2 * 3 - 4;
      struct Inner { int16 a; double b; };
      struct Outer { uint8 flag; Inner inner; sequence<int32, 8> values; string name; Inner pair[N]; };
    };)",
               "extra.idl");
  // WHEN a hand-made little-endian CDR payload is decoded
  std::vector<std::uint8_t> p = {0x00, 0x01, 0x00, 0x00};
  const auto put = [&](const void* data, std::size_t n, std::size_t align) {
    while ((p.size() - 4) % align != 0) p.push_back(0);
    const auto* bytes = static_cast<const std::uint8_t*>(data);
    p.insert(p.end(), bytes, bytes + n);
  };
  const std::uint8_t flag = 1;
  const std::int16_t a = -3;
  const double b = 0.5;
  const std::uint32_t count = 2;
  const std::int32_t v0 = 7, v1 = -9;
  const std::uint32_t length = 4;
  put(&flag, 1, 1);
  put(&a, 2, 2);
  put(&b, 8, 8);
  put(&count, 4, 4);
  put(&v0, 4, 4);
  put(&v1, 4, 4);
  put(&length, 4, 4);
  put("abc", 4, 1);
  for (int i = 0; i < 2; ++i) {
    const std::int16_t ai = static_cast<std::int16_t>(10 + i);
    const double bi = 1.25 * i;
    put(&ai, 2, 2);
    put(&bi, 8, 8);
  }
  const gs::StructSchema* outer = schema.Find("m::Outer");
  ASSERT_NE(outer, nullptr);
  gs::CdrTableDecoder decoder(*outer, 64);
  std::vector<std::string> cells;
  std::string error;
  ASSERT_TRUE(decoder.Decode(p, &cells, &error)) << error;
  // THEN nested members, the sequence, the string and the struct array all decode
  const std::vector<std::string> columns = {"flag",     "inner.a",  "inner.b",  "values",  "name",
                                            "pair_0.a", "pair_0.b", "pair_1.a", "pair_1.b"};
  EXPECT_EQ(decoder.columns(), columns);
  const std::vector<std::string> expected = {"1",  "-3", "0.5", "7 -9", "abc",
                                             "10", "0",  "11",  "1.25"};
  EXPECT_EQ(cells, expected);
}
