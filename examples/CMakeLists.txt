# The robot-controller embedding and the navigation simulator arrive with issue 6.
