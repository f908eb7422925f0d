"""ament_python package definition for ipt_nav."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'ipt_nav'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'ipt_nav.sim': ['worlds/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ] + [('share/' + PACKAGE + '/' + os.path.dirname(f), [f])
         for f in sorted(glob('bags/**/*', recursive=True)) if os.path.isfile(f)],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ipt_nav developers',
    maintainer_email='ipt_nav@example.com',
    description='Monocular IPT obstacle avoidance for differential-drive robots.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'ipt_nav = ipt_nav.cli:main',
            'ipt_nav_node = ipt_nav.node:main',
        ],
    },
)
