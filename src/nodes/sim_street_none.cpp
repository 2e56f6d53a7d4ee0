// sim_chair_node's street in the chair-side build (sim_street.h): there is none (uni_nav_synth is a laptop library).
#include "sim_street.h"

namespace uni_nav {

std::unique_ptr<SimStreet> SimStreet::create(int, double, std::string* why) {
  *why = "this is the chair-side build (-DUNI_NAV_CHAIR_SIDE=ON), which has no synthetic street: ~street_seed must "
         "be -1";
  return nullptr;
}

}  // namespace uni_nav
