"""ament_python package drill_twin: `colcon build` for ROS 2, or `pip install -e .` in a venv."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'drill_twin'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/foxglove', glob('config/foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='drill_twin developers',
    maintainer_email='drill-twin@example.com',
    description='Digital twin of a drill-string (models M1 and M2) with ROS 2 nodes and MCAP logs',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'drill-twin = drill_twin.cli:main',
            'sim = drill_twin.nodes.entry:sim',
            'controller = drill_twin.nodes.entry:controller',
            'drive_controller = drill_twin.nodes.entry:drive_controller',
            'recorder = drill_twin.nodes.entry:recorder',
            'replay = drill_twin.nodes.entry:replay',
            'view = drill_twin.nodes.entry:view',
            'estimator = drill_twin.nodes.entry:estimator',
        ],
    },
)
