"""What several nodes share: reading the world file named by their ``~world`` param."""
import rospy

from progetto_esame.world import WorldFileError, default_world_path, load_world


def world_from_param(node):
    """The world of the ``~world`` param (default the package's config/world.yaml) and
    its path; a missing or malformed file is a fatal log line naming it, and exit."""
    path = rospy.get_param('~world', default_world_path())
    try:
        return load_world(path), path
    except WorldFileError as e:
        rospy.logfatal('%s: %s', node, e)
        raise SystemExit(1)
