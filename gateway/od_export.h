// The node as tvs-gatewayd builds it, and the documents generated from its dictionary: the
// CiA 306 EDS (`tvs-gatewayd --print-eds` > docs/tvs-gateway.eds) and the object-dictionary
// reference (`--print-od-markdown` > docs/object-dictionary.md). One source of truth
// (docs/architecture.md): the daemon and the exporters call the same CreateGatewayNode, and
// tests/od_docs_test checks the committed copies against freshly generated ones.
#pragma once

#include <memory>
#include <string>

#include "gateway/config.h"
#include "protocol/canopen/node.h"

namespace tvs::gateway {

/// The node with every table part the gateway adds (CiA 301 communication objects now; the
/// CiA 402 drive's objects when a motion backend is configured).
Result<std::unique_ptr<protocol::canopen::Node>, protocol::canopen::OdBuildProblem>
CreateGatewayNode(const GatewayConfig& config, protocol::canopen::NodeCallbacks callbacks);

/// The EDS of the node at power-on (factory defaults, no stored parameters).
std::string ExportEds(const GatewayConfig& config);
/// The Markdown reference of the same dictionary.
std::string ExportOdMarkdown(const GatewayConfig& config);

}  // namespace tvs::gateway
