#include "mrf3d/restore/epll_methods.h"

#include "mrf3d/util/error.h"

namespace mrf3d {

const std::vector<EpllMethod>& epll_methods() {
  static const std::vector<EpllMethod> methods{
      {"exact", "brute-force dominant Gaussian over all K components (Zoran & Weiss; seed eq. 5.9)", {}},
  };
  return methods;
}

const EpllMethod& find_epll_method(const std::string& name) {
  std::string known;
  for (const EpllMethod& m : epll_methods()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + m.name;
  }
  throw UsageError("unknown EPLL method '" + name + "' (known: " + known + ")");
}

EpllComponentSelector make_epll_selector(const std::string& name, const EpllMethodContext& context) {
  const EpllMethod& m = find_epll_method(name);
  if (context.prior == nullptr) throw Error("EPLL method " + name + ": no prior");
  return m.make_selector ? m.make_selector(context) : EpllComponentSelector{};
}

}  // namespace mrf3d
