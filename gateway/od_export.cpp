#include "gateway/od_export.h"

#include "gateway/drive/drive.h"
#include "protocol/canopen/eds.h"
#include "protocol/canopen/od_markdown.h"

namespace tvs::gateway {
namespace {

using protocol::canopen::Node;

// A node as at power-on, for export: nothing is sent anywhere.
std::unique_ptr<Node> PowerOnNode(const GatewayConfig& config) {
  protocol::canopen::NodeCallbacks cb;
  cb.send = [](const protocol::CanFrame&) {};
  auto node = CreateGatewayNode(config, std::move(cb));
  GW_CHECK(node.has_value());
  node.value()->Start(protocol::canopen::TimePoint{});
  return std::move(node).value();
}

}  // namespace

Result<std::unique_ptr<Node>, protocol::canopen::OdBuildProblem> CreateGatewayNode(
    const GatewayConfig& config, protocol::canopen::NodeCallbacks callbacks) {
  protocol::canopen::NodeConfig nc;
  nc.node_id = config.node_id;
  nc.heartbeat_ms = config.heartbeat_ms;
  // The CiA 402 drive's rows and its EPOS-like default PDOs (docs/cia402.md). They are part of
  // the node whatever the backend: with backend "none" no Drive is attached and the statusword
  // stays 0x0000 (Not Ready To Switch On), which is the truth.
  nc.rpdo = Drive::DefaultRpdos();
  nc.tpdo = Drive::DefaultTpdos();
  // 0x1010 stores the drive's configuration objects too; Node::Start applies them before the
  // drive attaches, so the chip's initialisation loads the stored gains and LPES threshold.
  nc.is_storable_application_entry = &Drive::IsStorableEntry;
  // The daemon reads frames in batches and calls FlushSyncTpdos() after each one.
  nc.defer_sync_tpdos = true;
  const std::span<const protocol::canopen::OdEntry> parts[] = {Drive::OdEntries()};
  return Node::Create(std::move(nc), std::move(callbacks), parts);
}

std::string ExportEds(const GatewayConfig& config) {
  auto node = PowerOnNode(config);
  protocol::canopen::EdsDeviceInfo info;
  info.file_name = "tvs-gateway.eds";
  info.description = "TVS LM629 positioning axis as a CANopen CiA 402 drive (tvs-gatewayd)";
  // Fixed, not read from a clock, so the committed file stays byte-identical until the
  // dictionary changes; bump with FileVersion when the dictionary does.
  info.creation_time = "12:00PM";
  info.creation_date = "12-15-2026";
  info.file_version = 2;  // 2: 0x2623 link statistics sub 4..15
  info.created_by = "tvs-gatewayd --print-eds";
  info.vendor_name = "TVS CANopen gateway project";
  info.product_name = "tvs-gatewayd";
  info.order_code = "tvs-gatewayd";
  info.dummy_usage = 0xFC;  // RPDO dummies 0x0002..0x0007 (whole bytes) are accepted
  const auto overrides = protocol::canopen::DefaultOverridesFrom(node->od(), config.node_id);
  return protocol::canopen::GenerateEds(info, node->od().entries(), overrides);
}

std::string ExportOdMarkdown(const GatewayConfig& config) {
  auto node = PowerOnNode(config);
  const auto overrides = protocol::canopen::DefaultOverridesFrom(node->od(), config.node_id);
  protocol::canopen::OdMarkdownOptions options;
  options.title = "tvs-gatewayd object dictionary";
  options.overrides = overrides;
  return protocol::canopen::GenerateOdMarkdown(node->od().entries(), options);
}

}  // namespace tvs::gateway
