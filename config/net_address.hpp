#pragma once
/// IPv4 addresses and CIDR networks of the allow-lists (outputs.modbus.readers / writers).
/// Pure: parsing and matching, no sockets.

#include <cstdint>
#include <string>
#include <vector>

namespace rhpos::config {

struct Ipv4Network {
  uint32_t address = 0;  ///< host byte order, host bits cleared
  uint32_t mask = 0;     ///< host byte order; /32 for a single address
  bool contains(uint32_t host_order_address) const { return (host_order_address & mask) == address; }
};

/// "10.0.0.5" (a /32) or "10.0.1.0/24". Host bits set under the mask ("10.0.1.7/24") are refused:
/// they usually mean a typo in the prefix length. False with the reason in `why`.
bool parse_ipv4_network(const std::string& text, Ipv4Network& out, std::string& why);

/// True when any network of `networks` contains the address.
bool any_contains(const std::vector<Ipv4Network>& networks, uint32_t host_order_address);

}  // namespace rhpos::config
