#include "uni_nav/stop_inputs.h"

#include <cmath>
#include <stdexcept>

#include "format.h"

namespace uni_nav {

using detail::format;

StopInputs::StopInputs(std::vector<std::string> names, double timeout) : timeout_(timeout) {
  if (!(timeout > 0.0) || !std::isfinite(timeout)) throw std::invalid_argument("StopInputs: timeout must be > 0");
  for (auto& n : names) inputs_.push_back(Input{std::move(n)});
}

void StopInputs::on(std::size_t i, double t, bool active) {
  Input& in = inputs_.at(i);
  in.heard = true;
  in.active = active;
  in.t = t;
}

std::string StopInputs::problem(double t) const {
  std::string out;
  for (const Input& in : inputs_) {
    std::string why;
    if (!in.heard)
      why = "no message on " + in.name + " yet";
    else if (t - in.t > timeout_)
      why = format("%s silent (%.3f s > %.3f s)", in.name.c_str(), t - in.t, timeout_);
    else if (in.active)
      why = in.name + " true";
    if (why.empty()) continue;
    if (!out.empty()) out += "; ";
    out += why;
  }
  return out;
}

}  // namespace uni_nav
