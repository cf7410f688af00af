// flowindi_wire_capture: records every frame an interface sends and receives, through a raw
// packet socket (AF_PACKET), until SIGTERM or SIGINT. The multi-host test runs it in the ground
// station's namespace and looks for a setpoint's or telemetry's bytes in what crossed the wire.
// Output: each frame as a 4-byte little-endian length, then the frame.
#include <arpa/inet.h>
#include <linux/if_packet.h>
#include <net/ethernet.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>

#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/shutdown.h"

namespace rt = flowindi::runtime;

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::CliApp app("flowindi_wire_capture",
                 "Record every frame of a network interface (raw packet socket) to a file until "
                 "SIGTERM; prints 'capturing' once ready and the frame count at the end.");
  std::string interface_name;
  std::string out_path;
  app.cli().add_option("--interface", interface_name, "Interface, e.g. eth0")->required();
  app.cli().add_option("--out", out_path, "Output file")->required();
  return app.Run(argc, argv, [&] {
    const unsigned index = if_nametoindex(interface_name.c_str());
    if (index == 0) throw std::invalid_argument("no interface '" + interface_name + "'");
    const int fd = ::socket(AF_PACKET, SOCK_RAW, htons(ETH_P_ALL));
    if (fd < 0) throw std::runtime_error(std::string("raw socket: ") + std::strerror(errno));
    sockaddr_ll address{};
    address.sll_family = AF_PACKET;
    address.sll_protocol = htons(ETH_P_ALL);
    address.sll_ifindex = static_cast<int>(index);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
      ::close(fd);
      throw std::runtime_error(std::string("bind to ") + interface_name + ": " +
                               std::strerror(errno));
    }
    std::ofstream out(out_path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::invalid_argument("cannot write " + out_path);
    std::cout << "capturing " << interface_name << std::endl;
    std::array<std::uint8_t, 65536> frame{};
    std::uint64_t frames = 0;
    while (!rt::ShutdownRequested()) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = ::recv(fd, frame.data(), frame.size(), 0);
      if (n <= 0) continue;
      const auto length = static_cast<std::uint32_t>(n);
      const std::array<std::uint8_t, 4> prefix = {
          static_cast<std::uint8_t>(length), static_cast<std::uint8_t>(length >> 8),
          static_cast<std::uint8_t>(length >> 16), static_cast<std::uint8_t>(length >> 24)};
      out.write(reinterpret_cast<const char*>(prefix.data()), 4);
      out.write(reinterpret_cast<const char*>(frame.data()), n);
      ++frames;
    }
    ::close(fd);
    std::cout << "captured " << frames << " frames" << std::endl;
    return rt::kExitOk;
  });
}
