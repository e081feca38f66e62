#!/usr/bin/env python3
"""A scripted stand-in for the planner: publishes planner_msg phase by phase, at 40 Hz.

Like the potential-field planner it pushes the robot with a world-frame force; here
the force follows a model path: ``push`` (m/s^2) along the model's heading plus the
model's centripetal acceleration speed^2 * curvature across it. The control node
integrates it into a reference whose heading locks onto the model's (a heading
error delta gives a normal force push * sin(delta) that turns the reference back)
and whose speed saturates at its ``v_ref_max``.

:ROS Publishers:
    ``my_robot/cmd_planner`` (progetto_esame/planner_msg), at ``~rate`` Hz of sim time
    ``~phase`` (std_msgs/String, latched): "TYPE T0", the phase being played and its
    start (s of sim time)
:ROS Parameters:
    ``~phases``: list of {type, duration (s), ...}, played in order, then stay_still
    for ever. Types: ``straight``; ``circle`` (``radius`` m, ``direction`` +1 = left);
    ``figure8`` (``radius``: two tangent circles, left then right, each one full
    turn); ``stay`` (stay_still); ``turn`` (``theta_acc`` rad/s^2 for its duration);
    ``silent`` (publishes nothing: a stale planner).
    ``~heading0`` (rad, the robot's start yaw), ``~speed`` (m/s, the reference's
    speed, 0.0594), ``~push`` (m/s^2, 0.5), ``~rate`` (Hz, 40), ``~start_delay``
    (s of sim time before the first phase, 1).
"""
import math
import time

import rospy
from std_msgs.msg import String

from progetto_esame.msg import planner_msg


def curvature(phase, t, speed):
    """Curvature (1/m) of the model path ``t`` s into a phase."""
    kind = phase['type']
    if kind == 'circle':
        return float(phase.get('direction', 1.0)) / float(phase['radius'])
    if kind == 'figure8':
        r = float(phase['radius'])
        lap = 2.0 * math.pi * r / speed                   # one full circle
        return (1.0 if (t % (2.0 * lap)) < lap else -1.0) / r
    return 0.0


def main():
    rospy.init_node('scripted_planner')
    phases = rospy.get_param('~phases')
    heading = float(rospy.get_param('~heading0', 0.0))
    speed = float(rospy.get_param('~speed', 0.0594))
    push = float(rospy.get_param('~push', 0.5))
    rate = float(rospy.get_param('~rate', 40.0))
    pub = rospy.Publisher('my_robot/cmd_planner', planner_msg, queue_size=10)
    pub_phase = rospy.Publisher('~phase', String, queue_size=1, latch=True)
    while not rospy.is_shutdown() and rospy.get_time() <= 0.0:
        time.sleep(0.01)                        # wait for /clock
    t = rospy.get_time()
    t_end_delay = t + float(rospy.get_param('~start_delay', 1.0))
    plan = [{'type': 'stay', 'duration': t_end_delay - t}] + list(phases) + \
        [{'type': 'stay', 'duration': float('inf')}]
    r = rospy.Rate(rate)
    for phase in plan:
        kind = phase['type']
        t0 = rospy.get_time()
        dur = float(phase['duration'])
        pub_phase.publish(String('%s %.4f' % (kind, t0)))
        rospy.loginfo('scripted_planner: phase %s for %.1f s at t = %.2f', kind, dur, t0)
        last = t0
        while not rospy.is_shutdown():
            now = rospy.get_time()
            if now - t0 >= dur:
                break
            m = planner_msg()
            if kind == 'stay':
                m.stay_still = True
            elif kind == 'turn':
                m.theta_acc = float(phase['theta_acc'])
            elif kind != 'silent':
                k = curvature(phase, now - t0, speed)
                heading += speed * k * (now - last)
                a_n = speed * speed * k
                c, s = math.cos(heading), math.sin(heading)
                m.acc_x = push * c - a_n * s
                m.acc_y = push * s + a_n * c
            last = now
            if kind != 'silent':
                pub.publish(m)
            try:
                r.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                pass


if __name__ == '__main__':
    try:
        main()
    except rospy.ROSInterruptException:
        pass
