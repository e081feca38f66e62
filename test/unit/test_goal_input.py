"""The /x_f, /y_f settle-and-accept state machine (no ROS)."""
from progetto_esame.planning.goal_input import GoalInput


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_nothing_before_the_planner_wrote_a_destination():
    c = Clock()
    g = GoalInput(0.7, c)
    for _ in range(5):
        c.t += 1.0
        assert g.update(3.0, 4.0) is None


def test_own_values_are_not_a_request():
    c = Clock()
    g = GoalInput(0.7, c)
    g.wrote((11.0, 6.0))
    for _ in range(5):
        c.t += 1.0
        assert g.update(11.0, 6.0) is None
        assert g.update(11, 6) is None


def test_a_new_pair_is_taken_once_it_stood_still():
    c = Clock()
    g = GoalInput(0.7, c)
    g.wrote((11.0, 6.0))
    assert g.update(3.0, 6.0) is None          # /x_f set, /y_f not yet
    c.t = 0.3
    assert g.update(3.0, 8.0) is None          # /y_f set: the pair changed, wait again
    c.t = 0.9
    assert g.update(3.0, 8.0) is None          # 0.6 s still: not yet
    c.t = 1.0
    assert g.update(3.0, 8.0) == (3.0, 8.0)    # 0.7 s still: taken, once
    c.t = 2.0
    assert g.update(3.0, 8.0) is None          # waiting for the new pair to be written
    g.wrote((3.0, 8.0))
    c.t = 5.0
    assert g.update(3.0, 8.0) is None


def test_bad_values_are_passed_on_for_the_mission_to_refuse():
    c = Clock()
    g = GoalInput(0.5, c)
    g.wrote((1.0, 1.0))
    assert g.update('abc', 1.0) is None
    c.t = 1.0
    assert g.update('abc', 1.0) == ('abc', 1.0)
