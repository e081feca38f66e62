# Used by catkin_python_setup(): do not run it by hand.
from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(
    packages=['progetto_esame', 'progetto_esame.common', 'progetto_esame.sim',
              'progetto_esame.perception', 'progetto_esame.control', 'progetto_esame.slam',
              'progetto_esame.planning', 'progetto_esame.evaluation', 'progetto_esame.nodes'],
    package_dir={'': 'src'},
))
