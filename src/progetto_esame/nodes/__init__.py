"""Thin rospy adapters: each module has a ``main()`` called by an executable in nodes/."""
