// flowindi_estimator: the estimator component in a process of its own.
#include "estimator_component.h"

int main(int argc, char** argv) {
  return flowindi::runtime::RunComponentMain(argc, argv,
                                             flowindi::estimator::EstimatorComponent());
}
