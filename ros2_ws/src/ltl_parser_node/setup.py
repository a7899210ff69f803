import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'ltl_parser_node'
# The repository's trained models (models/<environment>/...), installed to
# share/ltl_parser_node/models, where ltl_parser_node.locations finds them in an install.
# setup.py data_files want paths relative to the package folder, where setup.py runs.
MODELS = os.path.join('..', '..', '..', 'models')


def model_files():
    """(share folder, [files]) for every folder under models/, as data_files wants them."""
    by_folder = {}
    for path in sorted(glob(os.path.join(MODELS, '**', '*'), recursive=True)):
        if os.path.isfile(path):
            folder = os.path.relpath(os.path.dirname(path), MODELS)
            target = os.path.normpath(os.path.join('share', package_name, 'models', folder))
            by_folder.setdefault(target, []).append(path)
    return sorted(by_folder.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *model_files(),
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
            'ltl-train-general = ltl_parser_node.train_general:main',
            'ltl-eval = ltl_parser_node.evaluate:main',
            'ltl-baseline = ltl_parser_node.baseline:main',
            'ltl-annotate = ltl_parser_node.annotate:main',
            'ltl-average = ltl_parser_node.soup:main',
        ],
    },
)
