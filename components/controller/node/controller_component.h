// The controller as a component (flowindi/runtime/component.h): flowindi_controller runs it
// alone, flowindi_container beside others.
#pragma once

#include "flowindi/runtime/component.h"

namespace flowindi::controller {

const runtime::ComponentSpec& ControllerComponent();

}  // namespace flowindi::controller
