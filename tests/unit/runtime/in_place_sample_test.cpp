// Samples Fast DDS lends in place (in_place_sample.h): used in place where they are aligned for
// their type, copied once where they are not, and the same data either way. Under UBSan (the
// address build) any misaligned use of a lent sample fails these tests.
#include "flowindi/runtime/in_place_sample.h"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <vector>

#include <gtest/gtest.h>

#include "Words.h"
#include "WordsPubSubTypes.h"
#include "flowindi/runtime/node.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "test_support.h"

namespace flowindi::runtime {
namespace {

namespace msg = flowindi_msgs::msg;
using flowindi::testing::TestNodeOptions;

void FillImage(std::int64_t n, msg::Image* image) {
  image->stamp_ns(1'000 + n);
  image->sequence_number(static_cast<std::uint64_t>(n));
  image->fx_px(200.5 + static_cast<double>(n));
  image->width(64);
  image->height(48);
  image->step(64);
  for (std::size_t i = 0; i < 64 * 48; ++i) {
    image->data()[i] = static_cast<std::uint8_t>((i * 7 + static_cast<std::size_t>(n)) % 251);
  }
}

// What a subscriber saw of one image.
struct SeenImage {
  std::int64_t stamp_ns;
  double fx_px;
  std::uint8_t pixel_100;
  bool aligned;
};

TEST(InPlaceSamples, UsesAnAlignedSampleInPlace) {
  // GIVEN an image lent at an address aligned for it
  auto storage = std::make_unique<std::uint64_t[]>(sizeof(msg::Image) / 8 + 1);
  auto* image = new (storage.get()) msg::Image();
  FillImage(3, image);
  InPlaceSamples<msg::Image> lent;
  // WHEN the reader views it
  const msg::Image& seen = lent.Of(storage.get());
  // THEN it is the lent sample itself, not a copy
  EXPECT_EQ(&seen, image);
  EXPECT_EQ(lent.copies(), 0u);
  image->~Image();
}

TEST(InPlaceSamples, CopiesAMisalignedSampleWithItsData) {
  // GIVEN an image's bytes 4 bytes past an 8-byte boundary, where Fast DDS 2.9 lends it
  auto original = std::make_unique<msg::Image>();
  FillImage(5, original.get());
  auto storage = std::make_unique<std::uint64_t[]>(sizeof(msg::Image) / 8 + 2);
  char* at = reinterpret_cast<char*>(storage.get()) + 4;
  eprosima::fastcdr::FastBuffer buffer(at, msg::Image::getMaxCdrSerializedSize());
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN,
                             eprosima::fastcdr::Cdr::DDS_CDR);
  original->serialize(cdr);
  // (a plain type: its CDR bytes are its bytes in memory, as a writer fills a loan)
  ASSERT_EQ(msg::Image::getMaxCdrSerializedSize(), sizeof(msg::Image));
  ASSERT_EQ(std::memcmp(at, original.get(), sizeof(msg::Image)), 0);
  ASSERT_FALSE(IsAlignedFor<msg::Image>(at));
  InPlaceSamples<msg::Image> lent;
  // WHEN the reader views it
  const msg::Image& seen = lent.Of(at);
  // THEN it gets an aligned copy with the same data
  EXPECT_NE(static_cast<const void*>(&seen), static_cast<const void*>(at));
  EXPECT_TRUE(IsAlignedFor<msg::Image>(&seen));
  EXPECT_EQ(lent.copies(), 1u);
  EXPECT_EQ(seen.stamp_ns(), 1'005);
  EXPECT_EQ(seen.sequence_number(), 5u);
  EXPECT_EQ(seen.fx_px(), 205.5);
  EXPECT_EQ(seen.step(), 64u);
  EXPECT_EQ(seen.data(), original->data());
}

// Whether the loans of `writer` are aligned for Data (a loan taken and given back).
template <class Data>
bool LoansAligned(eprosima::fastdds::dds::DataWriter* writer) {
  void* probe = nullptr;
  EXPECT_EQ(writer->loan_sample(probe), ReturnCode_t::RETCODE_OK);
  const bool aligned = IsAlignedFor<Data>(probe);
  writer->discard_loan(probe);
  return aligned;
}

TEST(InPlaceSamples, PublishesAndTakesImagesOverDataSharingWithTheirData) {
  // GIVEN a camera and a vision in two participants on one host (data sharing on)
  const auto options = TestNodeOptions("in_place_image");
  Node camera("camera", options);
  Node vision("vision", options);
  std::mutex mutex;
  std::vector<SeenImage> seen;
  auto sub = vision.Subscribe<msg::ImagePubSubType>(
      topic::kCameraBottomImage, [&](const msg::Image& image, const SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex);
        seen.push_back(
            {image.stamp_ns(), image.fx_px(), image.data()[100], IsAlignedFor<msg::Image>(&image)});
      });
  auto pub = camera.Advertise<msg::ImagePubSubType>(topic::kCameraBottomImage);
  ASSERT_TRUE(pub->WaitForReaders(1, 10.0));
  ASSERT_TRUE(sub->WaitForWriters(1, 10.0));
  const bool loans_aligned = LoansAligned<msg::Image>(pub->writer());
  // WHEN the camera fills and publishes three frames in loans, each once the last arrived
  for (std::int64_t n = 0; n < 3; ++n) {
    ASSERT_TRUE(pub->PublishLoaned([&](msg::Image& image) { FillImage(n, &image); }));
    ASSERT_TRUE(detail::WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex);
          return seen.size() == static_cast<std::size_t>(n + 1);
        },
        10.0));
  }
  // THEN the vision sees each frame's data, always through an aligned reference
  for (std::size_t n = 0; n < 3; ++n) {
    const auto k = static_cast<std::int64_t>(n);
    EXPECT_EQ(seen[n].stamp_ns, 1'000 + k);
    EXPECT_EQ(seen[n].fx_px, 200.5 + static_cast<double>(k));
    EXPECT_EQ(seen[n].pixel_100, static_cast<std::uint8_t>((700 + k) % 251));
    EXPECT_TRUE(seen[n].aligned);
  }
  // AND a misaligned loan (Fast DDS 2.9 on x86-64) was replaced by one copy each, an aligned one
  // used in place
  EXPECT_EQ(pub->copied_loans(), loans_aligned ? 0u : 3u);
  EXPECT_LE(sub->copied_samples(), 3u);
  std::printf("image loans %s; copied loans %llu, copied taken samples %llu of 3\n",
              loans_aligned ? "aligned" : "misaligned",
              static_cast<unsigned long long>(pub->copied_loans()),
              static_cast<unsigned long long>(sub->copied_samples()));
}

TEST(InPlaceSamples, LendsAFourByteAlignedTypeInPlace) {
  // GIVEN a writer and a reader of a plain type aligned to 4 bytes, with data sharing
  const auto options = TestNodeOptions("in_place_words");
  Node a("a", options);
  Node b("b", options);
  const QosSettings qos = SettingsOf(QosPreset::kCameraFrame);
  ASSERT_TRUE(qos.data_sharing);
  const std::string dds_topic = "rt/" + options.vehicle() + "/test/words";
  std::mutex mutex;
  std::vector<std::uint32_t> sums;
  std::vector<std::uintptr_t> offsets;  // of each sample seen, from an 8-byte boundary
  Subscription<flowindi_test::WordsPubSubType> sub(
      &b.participant(), dds_topic, qos, &b.counters(),
      [&](const flowindi_test::Words& words, const SampleMeta&) {
        std::uint32_t sum = words.sequence_number();
        for (std::uint32_t w : words.words()) sum += w;
        std::lock_guard<std::mutex> lock(mutex);
        sums.push_back(sum);
        offsets.push_back(reinterpret_cast<std::uintptr_t>(&words) % 8);
      });
  Publisher<flowindi_test::WordsPubSubType> pub(&a.participant(), dds_topic, qos, &a.counters());
  ASSERT_TRUE(pub.WaitForReaders(1, 10.0));
  ASSERT_TRUE(sub.WaitForWriters(1, 10.0));
  // (Fast DDS lends 4 bytes past an 8-byte boundary: aligned for this type)
  ASSERT_TRUE(LoansAligned<flowindi_test::Words>(pub.writer()));
  // WHEN it publishes three samples in loans, each once the last arrived
  for (std::uint32_t n = 1; n <= 3; ++n) {
    ASSERT_TRUE(pub.PublishLoaned([&](flowindi_test::Words& words) {
      words.sequence_number(n);
      for (std::uint32_t& w : words.words()) w = n;
    }));
    ASSERT_TRUE(detail::WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex);
          return sums.size() == n;
        },
        10.0));
  }
  // THEN every sample was written from its loan, taken in place, with its data
  EXPECT_EQ(pub.copied_loans(), 0u);
  EXPECT_EQ(sub.copied_samples(), 0u);
  EXPECT_EQ(sums, (std::vector<std::uint32_t>{64, 128, 192}));
  std::printf("words taken at %zu %zu %zu bytes past an 8-byte boundary\n", offsets[0], offsets[1],
              offsets[2]);
}

}  // namespace
}  // namespace flowindi::runtime
