# The package's messages and services (include()d by CMakeLists.txt and cmake/chair_side.cmake, before
# catkin_package()). They depend on std_msgs and geometry_msgs only, so the chair-side build generates them too.
add_message_files(FILES Waypoints.msg MuxState.msg ControllerState.msg RawAudio.msg ChairEvent.msg)
add_service_files(FILES SetGoal.srv LoadTopomap.srv SetMode.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)
