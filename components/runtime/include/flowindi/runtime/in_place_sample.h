// Samples Fast DDS lends in place, in its own buffers, and how to use them without breaking the
// alignment of their type.
//
// Fast DDS 2.9 lends a plain type's sample (DataWriter::loan_sample) at the start of a payload's
// data, right after its 4-byte encapsulation header. The payload buffers are 8-byte aligned, so the
// sample starts 4 bytes past an 8-byte boundary, and a generated type with an int64 or a double
// (Image, DebugImage) needs 8: binding its reference there is undefined behaviour (UBSan's
// `alignment`), which x86-64 forgives and 32-bit ARM (the Bebop) may not (an alignment trap where
// the compiler uses 8-byte-aligned loads). The types cannot be made 4-byte aligned to suit: the
// generated classes are not ours (their accessors return references to the int64 and double
// members, so packing them is refused), and dropping those members would change every message's
// definition. So a lent sample is used in place only where it is aligned for its type, and copied
// once otherwise, by the type's own CDR (de)serialization. A data-sharing DataReader lends taken
// samples the same way (in a process other than the writer's: UBSan stopped the vision of
// integration_vision_estimator_test there; two participants of one process get the reader's own,
// aligned, samples, in_place_sample_test).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

namespace flowindi::runtime {

// True if an object of type T may live at `address`.
template <class T>
bool IsAlignedFor(const void* address) {
  return reinterpret_cast<std::uintptr_t>(address) % alignof(T) == 0;
}

// A reader's view of the samples Fast DDS lends it: the lent sample itself where it is aligned
// for Data, else a copy in an aligned buffer of this view (valid until the next Of()).
// Not thread-safe: one per reader, used under the reader's take lock.
template <class Data>
class InPlaceSamples {
 public:
  // `lent` is one element of a taken LoanableSequence's buffer(), not an element reference.
  const Data& Of(const void* lent) {
    if (IsAlignedFor<Data>(lent)) return *static_cast<const Data*>(lent);
    if (!copy_) copy_ = std::make_unique<Data>();
    // A lent sample is plain: its bytes are its CDR representation in the host's byte order,
    // of the type's fixed size, with CDR's alignment counted from its first byte.
    eprosima::fastcdr::FastBuffer buffer(static_cast<char*>(const_cast<void*>(lent)),
                                         Data::getMaxCdrSerializedSize());
    eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN,
                               eprosima::fastcdr::Cdr::DDS_CDR);
    copy_->deserialize(cdr);
    ++copies_;
    return *copy_;
  }
  // Samples that were misaligned and copied.
  std::uint64_t copies() const { return copies_; }

 private:
  std::unique_ptr<Data> copy_;
  std::uint64_t copies_ = 0;
};

}  // namespace flowindi::runtime
