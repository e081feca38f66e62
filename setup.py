# Used by catkin_python_setup(): do not run it by hand.
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(
    packages=['progetto_esame', 'progetto_esame.nodes', 'progetto_esame.gmapping'],
    package_dir={'': 'src'},
))
