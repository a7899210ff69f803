from setuptools import find_packages, setup

package_name = 'ltl_parser_node'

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
    description='Weakly supervised semantic parser from English instructions to LTL, with training, evaluation and the no-LTL baseline.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'parser = ltl_parser_node.node:main',
            'ltl-parse = ltl_parser_node.cli:main',
            'ltl-train = ltl_parser_node.train:main',
            'ltl-eval = ltl_parser_node.evaluate:main',
            'ltl-baseline = ltl_parser_node.baseline:main',
            'ltl-annotate = ltl_parser_node.annotate:main',
        ],
    },
)
