#!/usr/bin/env python3
"""A scripted stand-in for the planner: publishes planner_msg phase by phase, one per scan.

Like the potential-field planner it pushes the robot with a world-frame force; here
the force follows a model path: ``push`` (m/s^2) along the model's heading plus the
model's centripetal acceleration speed^2 * curvature across it. The control node
integrates it into a reference whose heading locks onto the model's (a heading
error delta gives a normal force push * sin(delta) that turns the reference back)
and whose speed saturates at its ``v_ref_max``.

:ROS Publishers:
    ``my_robot/cmd_planner`` (progetto_esame/planner_msg), one per ``my_robot/laser/scan``
    (40 Hz of sim time), computed at the scan's stamp; ``~lockstep`` (std_msgs/Time)
    answers each scan
    ``~phase`` (std_msgs/String, latched): "TYPE T0", the phase being played and its
    start (s of sim time)
:ROS Parameters:
    ``~phases``: list of {type, duration (s), ...}, played in order, then stay_still
    for ever. Types: ``straight``; ``circle`` (``radius`` m, ``direction`` +1 = left);
    ``figure8`` (``radius``: two tangent circles, left then right, each one full
    turn); ``stay`` (stay_still); ``turn`` (``theta_acc`` rad/s^2 for its duration);
    ``silent`` (publishes nothing: a stale planner).
    ``~heading0`` (rad, the robot's start yaw), ``~speed`` (m/s, the reference's
    speed, 0.0594), ``~push`` (m/s^2, 0.5), ``~start_delay`` (s of sim time
    before the first phase, 1).
"""
import math

import rospy
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from progetto_esame.msg import planner_msg
from progetto_esame.nodes.common import LockstepAnswer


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


class ScriptedPlanner:
    """Plays the phases, one planner_msg per laser scan at the scan's sim time, each
    answered on ``~lockstep`` (the simulator's lockstep waits for it, as for the planner)."""

    def __init__(self):
        phases = rospy.get_param('~phases')
        self.heading = float(rospy.get_param('~heading0', 0.0))
        self.speed = float(rospy.get_param('~speed', 0.0594))
        self.push = float(rospy.get_param('~push', 0.5))
        self.start_delay = float(rospy.get_param('~start_delay', 1.0))
        self.plan = list(phases) + [{'type': 'stay', 'duration': float('inf')}]
        self.index = -1            # -1: the start delay (stay_still)
        self.t0 = self.last = None
        self.pub = rospy.Publisher('my_robot/cmd_planner', planner_msg, queue_size=10)
        self.pub_phase = rospy.Publisher('~phase', String, queue_size=1, latch=True)
        self.lockstep = LockstepAnswer()
        rospy.Subscriber('my_robot/laser/scan', LaserScan, self._on_scan, queue_size=10)

    def _start(self, index, t):
        self.index, self.t0, self.last = index, t, t
        kind = 'stay' if index < 0 else self.plan[index]['type']
        dur = self.start_delay if index < 0 else float(self.plan[index]['duration'])
        self.pub_phase.publish(String('%s %.4f' % (kind, t)))
        rospy.loginfo('scripted_planner: phase %s for %.1f s at t = %.3f', kind, dur, t)

    def _on_scan(self, scan):
        now = scan.header.stamp.to_sec()
        if self.t0 is None:
            self._start(-1, now)
        while True:
            dur = self.start_delay if self.index < 0 else float(self.plan[self.index]['duration'])
            if now - self.t0 < dur:
                break
            self._start(self.index + 1, now)
        phase = {'type': 'stay'} if self.index < 0 else self.plan[self.index]
        kind = phase['type']
        m = planner_msg()
        if kind == 'stay':
            m.stay_still = True
        elif kind == 'turn':
            m.theta_acc = float(phase['theta_acc'])
        elif kind != 'silent':
            k = curvature(phase, now - self.t0, self.speed)
            self.heading += self.speed * k * (now - self.last)
            a_n = self.speed * self.speed * k
            c, s = math.cos(self.heading), math.sin(self.heading)
            m.acc_x = self.push * c - a_n * s
            m.acc_y = self.push * s + a_n * c
        self.last = now
        if kind != 'silent':
            self.pub.publish(m)
        self.lockstep.answer(scan.header.stamp)


def main():
    rospy.init_node('scripted_planner')
    ScriptedPlanner()
    rospy.spin()


if __name__ == '__main__':
    try:
        main()
    except rospy.ROSInterruptException:
        pass
