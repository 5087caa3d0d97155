"""Build script of the ament_python package bearing_ros (colcon build, or plain setuptools)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'bearing_ros'

# One line per executable. colcon installs each into lib/bearing_ros/ (see setup.cfg), which is
# where `ros2 run bearing_ros <name>` looks. test/test_colcon_build.py checks every one of them.
CONSOLE_SCRIPTS = [
    'bearing-model = bearing_ros.cli.bearing_model:main',
    'bearing-events = bearing_ros.cli.bearing_events:main',
    'bearing_replay = bearing_ros.cli.bearing_replay:main',
    'bearing_node = bearing_ros.nodes.bearing_node:main',
    'bearing_scenario = bearing_ros.cli.scenario:main',
    'bearing-fleet = bearing_ros.cli.bearing_fleet:main',
]

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    ('share/' + PACKAGE_NAME, ['package.xml']),
    ('share/' + PACKAGE_NAME + '/config', sorted(glob('config/*.yaml'))),
]
examples = sorted(glob('examples/*.mcap'))
if examples:
    data_files.append(('share/' + PACKAGE_NAME + '/examples', examples))

setup(
    name=PACKAGE_NAME,
    version='0.1.0',  # keep equal to package.xml (checked by test/test_colcon_build.py)
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    # Only the non-ROS pip dependencies; the ROS ones (rclpy, *_msgs) are exec_depends in
    # package.xml and come from ros-jazzy-* wheels or a ROS install. Exact pins: requirements.txt.
    # (test/test_dependencies.py checks these against what bearing_ros imports)
    install_requires=[
        'setuptools',
        'numpy',
        'scipy',
        'PyYAML',
        'matplotlib',
        'zstandard',
        # rosbag2 bags in sqlite3 storage (.db3), read by the offline and live replay and the fleet
        'rosbags',
        # bearing-fleet: the Dask engine (its config for the workers: dask), Parquet results, its progress bar
        'dask',
        'distributed',
        'pyarrow',
        'tqdm',
    ],
    extras_require={
        # the compiled monitor loop (the same numbers as the interpreted one, from the same source)
        'fast': ['numba'],
        # reading recordings whose chunks are lz4-compressed (bearing_ros writes zstd)
        'lz4': ['lz4'],
    },
    zip_safe=True,
    maintainer='bearing_ros maintainers',
    maintainer_email='bearing_ros@example.com',
    description='Dynamic model of a high-speed ball bearing as ROS 2 nodes and a CLI',
    license='Apache-2.0',
    python_requires='>=3.10',
    tests_require=['pytest'],
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
