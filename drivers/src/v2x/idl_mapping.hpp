#pragma once
// Between the runtime's message structs and the idlc-generated C types, without copying
// the bulk: an outgoing idlc sample points into the runtime message's arrays, and an
// incoming one is prepared to point into the receiving slot's arrays, so that Cyclone's
// deserialiser writes there directly. Internal to drivers (the DDS link and the fuzzers).

#include "s2d/runtime/v2x/messages.hpp"
#include "s2d_v2x.h"

namespace s2d::drivers::v2x::idl {

// Outgoing: `out` borrows `in`'s arrays (valid while `in` lives and is not changed).
void to_idl(const runtime::v2x::Bsm& in, s2d_v2x_Bsm& out) noexcept;
void to_idl(const runtime::v2x::FeatureMessage& in, s2d_v2x_FeatureMessage& out) noexcept;

// Incoming: zeroes `sample` and points its sequences into `slot`, with _maximum at the IDL
// bound and _release false (Cyclone must neither grow nor free our memory).
void prepare(runtime::v2x::Bsm& slot, s2d_v2x_Bsm& sample) noexcept;
void prepare(runtime::v2x::FeatureMessage& slot, s2d_v2x_FeatureMessage& sample) noexcept;

// After the deserialiser filled `sample`: the scalar fields and lengths into `slot`. If the
// deserialiser put a sequence elsewhere after all, its bytes are copied in and its buffer
// freed, and the result is true (counted by the link: it means an allocation happened).
// A feature message whose sequence lengths disagree with its declared shape gets
// channels = 0, which the validator rejects as a shape error.
bool finish(s2d_v2x_Bsm& sample, runtime::v2x::Bsm& slot) noexcept;
bool finish(s2d_v2x_FeatureMessage& sample, runtime::v2x::FeatureMessage& slot) noexcept;

}  // namespace s2d::drivers::v2x::idl
