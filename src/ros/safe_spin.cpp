#include "uni_nav/ros/safe_spin.h"

#include <ros/callback_queue.h>
#include <ros/ros.h>

#include <atomic>
#include <csignal>

namespace uni_nav {

namespace {
std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }
}  // namespace

void spinWithSafeShutdown(const std::function<void()>& on_shutdown) {
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  ros::CallbackQueue* queue = ros::getGlobalCallbackQueue();
  while (ros::ok() && !g_stop) queue->callAvailable(ros::WallDuration(0.01));
  if (on_shutdown) on_shutdown();
  ros::shutdown();
}

}  // namespace uni_nav
