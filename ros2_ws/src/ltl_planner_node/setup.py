from setuptools import find_packages, setup

package_name = 'ltl_planner_node'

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
    description='The LTL formula language (postfix/infix, progression, finite-trace semantics, decoding grammar) and product-graph planning.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'planner = ltl_planner_node.node:main',
            'ltl-plan = ltl_planner_node.cli:main',
        ],
    },
)
