// The committed EDS and object-dictionary reference are generated from the running node's
// table; this test fails when either is out of date (regenerate with tools/regen-docs), and
// when the EDS breaks a rule python canopen or lely depend on.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "gateway/od_export.h"
#include "protocol/canopen/eds_lint.h"

namespace tvs::gateway {
namespace {

std::string ReadSourceFile(const std::string& relative) {
  std::ifstream in(std::string(GW_SOURCE_DIR) + "/" + relative, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(OdDocs, CommittedEds_MatchesGenerated) {
  EXPECT_EQ(ReadSourceFile("docs/tvs-gateway.eds"), ExportEds(GatewayConfig{}))
      << "docs/tvs-gateway.eds is out of date: run tools/regen-docs";
}

TEST(OdDocs, CommittedOdReference_MatchesGenerated) {
  EXPECT_EQ(ReadSourceFile("docs/object-dictionary.md"), ExportOdMarkdown(GatewayConfig{}))
      << "docs/object-dictionary.md is out of date: run tools/regen-docs";
}

TEST(OdDocs, GeneratedEds_PassesTheStrictChecker) {
  const auto problems = protocol::canopen::LintEds(ExportEds(GatewayConfig{}));
  for (const auto& p : problems)
    ADD_FAILURE() << protocol::canopen::ToString(p);
  EXPECT_TRUE(problems.empty());
}

}  // namespace
}  // namespace tvs::gateway
