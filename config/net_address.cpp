#include "config/net_address.hpp"

#include <arpa/inet.h>

#include <cstdlib>

namespace rhpos::config {

bool parse_ipv4_network(const std::string& text, Ipv4Network& out, std::string& why) {
  const size_t slash = text.find('/');
  const std::string host = text.substr(0, slash);
  in_addr a{};
  // inet_pton, not inet_aton: "10.1" or "012.0.0.1" are legal to inet_aton and surprising here.
  if (inet_pton(AF_INET, host.c_str(), &a) != 1) {
    why = "not a dotted IPv4 address";
    return false;
  }
  int prefix = 32;
  if (slash != std::string::npos) {
    const std::string p = text.substr(slash + 1);
    char* end = nullptr;
    const long v = p.empty() ? -1 : std::strtol(p.c_str(), &end, 10);
    if (p.empty() || *end != '\0' || v < 0 || v > 32) {
      why = "prefix length '" + p + "' is not 0..32";
      return false;
    }
    prefix = static_cast<int>(v);
  }
  const uint32_t mask = prefix == 0 ? 0u : ~0u << (32 - prefix);
  const uint32_t address = ntohl(a.s_addr);
  if ((address & ~mask) != 0) {
    why = "host bits set below the /" + std::to_string(prefix) + " prefix";
    return false;
  }
  out.address = address;
  out.mask = mask;
  return true;
}

bool any_contains(const std::vector<Ipv4Network>& networks, uint32_t host_order_address) {
  for (const auto& n : networks)
    if (n.contains(host_order_address)) return true;
  return false;
}

}  // namespace rhpos::config
