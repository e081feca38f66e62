#!/usr/bin/env python3
"""A short scripted drive on the running simulator: wheel commands in, true path out.

Drives forward, turns, drives again (open loop, std_msgs/Float64 on the two wheel
command topics) and prints the ground-truth pose along the way and the contact count.
"""
import math
import sys

import rospy
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64, UInt32

# (duration s, left rad/s, right rad/s): up the start room, a left turn, on
SCRIPT = [(10.0, 2.0, 2.0), (5.0, -1.0, 1.0), (8.0, 2.0, 2.0), (2.0, 0.0, 0.0)]


def main():
    rospy.init_node('scripted_drive')
    pose = {}
    rospy.Subscriber('/my_robot/ground_truth', Odometry,
                     lambda m: pose.update(m=m), queue_size=1)
    contacts = {'n': 0}
    rospy.Subscriber('/my_robot/collisions', UInt32,
                     lambda m: contacts.update(n=m.data), queue_size=1)
    left = rospy.Publisher('/my_robot/joint_left_controller/command', Float64, queue_size=1)
    right = rospy.Publisher('/my_robot/joint_right_controller/command', Float64, queue_size=1)
    while not rospy.is_shutdown() and ('m' not in pose or not left.get_num_connections()
                                       or not right.get_num_connections()):
        rospy.sleep(0.1)

    def show(label):
        m = pose['m']
        q = m.pose.pose.orientation
        yaw = 2 * math.atan2(q.z, q.w)
        print('%-22s t = %6.2f s   x = %6.3f m   y = %6.3f m   yaw = %7.2f deg'
              % (label, m.header.stamp.to_sec(), m.pose.pose.position.x,
                 m.pose.pose.position.y, math.degrees(yaw)), flush=True)

    show('start')
    for i, (duration, wl, wr) in enumerate(SCRIPT):
        left.publish(Float64(wl))
        right.publish(Float64(wr))
        rospy.sleep(duration)
        show('after step %d (%g, %g)' % (i + 1, wl, wr))
    print('contacts with walls/obstacles: %d' % contacts['n'])
    return 0


if __name__ == '__main__':
    sys.exit(main())
