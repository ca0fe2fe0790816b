/*
 * pcl_pbmh: names of the operator types (command line options, PCD / log output).
 */
#include <pcl_pbmh/laplace_operator.h>

namespace pcl_pbmh {

namespace {
struct NamedType
{
  OperatorType type;
  const char* name;
};
// The single table both directions read, so name <-> type can never disagree.
constexpr NamedType kOperatorNames[] = {
    {OperatorType::kPbmhb, "pbmhb"},
    {OperatorType::kBelkin, "belkin"},
    {OperatorType::kBelkinSymmetrized, "belkin_sym"},
    {OperatorType::kGraphNormalized, "graph"},
    {OperatorType::kGraphKirchhoff, "kirchhoff"},
    {OperatorType::kGraphTutte, "tutte"},
};
} // namespace

const char*
operatorTypeName(OperatorType type)
{
  for (const NamedType& e : kOperatorNames)
    if (e.type == type)
      return e.name;
  return "unknown";
}

bool
parseOperatorType(const std::string& name, OperatorType& type)
{
  for (const NamedType& e : kOperatorNames) {
    if (name == e.name) {
      type = e.type;
      return true;
    }
  }
  return false;
}

} // namespace pcl_pbmh
