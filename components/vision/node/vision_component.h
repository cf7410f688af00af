// The vision as a component (flowindi/runtime/component.h): flowindi_vision runs it alone,
// flowindi_container beside others.
#pragma once

#include "flowindi/runtime/component.h"

namespace flowindi::vision {

const runtime::ComponentSpec& VisionComponent();

}  // namespace flowindi::vision
