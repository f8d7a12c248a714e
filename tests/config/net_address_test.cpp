#include <gtest/gtest.h>

#include "config/net_address.hpp"

using namespace rhpos::config;

namespace {
uint32_t ip(uint8_t a, uint8_t b, uint8_t c, uint8_t d) {
  return (uint32_t{a} << 24) | (uint32_t{b} << 16) | (uint32_t{c} << 8) | d;
}
}  // namespace

TEST(NetAddress, AnAddressIsASlash32AndANetworkMatchesItsHosts) {
  Ipv4Network one, net, all;
  std::string why;
  ASSERT_TRUE(parse_ipv4_network("10.0.0.5", one, why)) << why;
  EXPECT_TRUE(one.contains(ip(10, 0, 0, 5)));
  EXPECT_FALSE(one.contains(ip(10, 0, 0, 6)));
  ASSERT_TRUE(parse_ipv4_network("10.0.1.0/24", net, why)) << why;
  EXPECT_TRUE(net.contains(ip(10, 0, 1, 0)));
  EXPECT_TRUE(net.contains(ip(10, 0, 1, 255)));
  EXPECT_FALSE(net.contains(ip(10, 0, 2, 1)));
  ASSERT_TRUE(parse_ipv4_network("0.0.0.0/0", all, why)) << why;
  EXPECT_TRUE(all.contains(ip(192, 168, 1, 1)));
  EXPECT_TRUE(any_contains({one, net}, ip(10, 0, 1, 9)));
  EXPECT_FALSE(any_contains({one, net}, ip(127, 0, 0, 1)));
  EXPECT_FALSE(any_contains({}, ip(10, 0, 0, 5)));
}

TEST(NetAddress, MalformedEntriesAreRefusedWithAReason) {
  Ipv4Network n;
  for (const char* text : {"", "10.1", "10.0.0.256", "host.local", "10.0.0.0/", "10.0.0.0/x", "10.0.0.0/33",
                           "10.0.0.0/-1", "10.0.0.1/24", "::1"}) {
    std::string why;
    EXPECT_FALSE(parse_ipv4_network(text, n, why)) << text;
    EXPECT_FALSE(why.empty()) << text;
  }
}
