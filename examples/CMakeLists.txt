# Programs built on the public API: the robot-controller embedding and the
# 2-D mapless navigation simulator with its evaluation (issue 6).
add_subdirectory(nav)
