from setuptools import find_packages, setup

package_name = 'drone_bridge'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='drone-ltl developers',
    description='Plans to MAVLink missions over the mission protocol, vehicle telemetry to ROS, and a MAVLink 2 SITL quadrotor.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bridge = drone_bridge.node:main',
            'drone-sitl = drone_bridge.sitl:main',
            'drone-mission = drone_bridge.cli:main',
        ],
    },
)
