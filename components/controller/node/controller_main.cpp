// flowindi_controller: the controller component in a process of its own.
#include "controller_component.h"

int main(int argc, char** argv) {
  return flowindi::runtime::RunComponentMain(argc, argv,
                                             flowindi::controller::ControllerComponent());
}
