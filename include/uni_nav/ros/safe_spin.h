// Spinning a node that can move the chair: on SIGINT/SIGTERM it runs a last action (publish zero) before shutting down.
#pragma once

#include <functional>

namespace uni_nav {

/// Installs SIGINT/SIGTERM handlers (call ros::init with ros::init_options::NoSigintHandler), processes the global
/// callback queue until ros::ok() is false or a signal arrives, then calls `on_shutdown` and ros::shutdown().
void spinWithSafeShutdown(const std::function<void()>& on_shutdown);

}  // namespace uni_nav
