// flowindi_vision: the vision component in a process of its own.
#include "vision_component.h"

int main(int argc, char** argv) {
  return flowindi::runtime::RunComponentMain(argc, argv, flowindi::vision::VisionComponent());
}
