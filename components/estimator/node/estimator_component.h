// The estimator as a component (flowindi/runtime/component.h): flowindi_estimator runs it alone,
// flowindi_container beside others.
#pragma once

#include "flowindi/runtime/component.h"

namespace flowindi::estimator {

const runtime::ComponentSpec& EstimatorComponent();

}  // namespace flowindi::estimator
