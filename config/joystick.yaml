# joystick_node parameters (private, ~name). Every value here is the default.
device: /dev/input/js0      # any path that yields js_event records (a device node, or a FIFO in tests)
autorepeat_rate: 20.0       # Hz; Joy is also published after every batch of events
deadzone: 0.05              # axis dead zone, rescaled like the ROS joy driver
frame_id: joy
reopen_backoff_min: 0.1     # s, first wait before reopening a lost device
reopen_backoff_max: 2.0     # s, longest wait (doubles each failed try)
