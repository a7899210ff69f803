from setuptools import find_packages, setup

package_name = 'osm_map_server'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['environments.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='drone-ltl developers',
    description='OpenStreetMap environments: landmarks, Voronoi cell graph, geodesy, trajectory simulation, map rendering.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'map_server = osm_map_server.node:main',
            'osm-map = osm_map_server.cli:main',
        ],
    },
)
