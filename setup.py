"""Install the chugo_vehicle ament_python package."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'chugo_vehicle'

NODES = [
    'sensor_bridge',
    'body_estimator',
    'reference_generator',
    'traction_controller',
    'vehicle_sim',
    'bag_recorder',
    'bag_player',
    'control_stack',
]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), glob('config/*.yaml') + glob('config/*.xml')),
        (os.path.join('share', PACKAGE, 'launch'), glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='chugo_vehicle maintainers',
    maintainer_email='maintainers@chugo-vehicle.invalid',
    description='Body-configuration-aware wheel control for omni-directional vehicles.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            # chugo_vehicle/console.py: each node's main, then an exit without teardown
            f'{name} = {PACKAGE}.console:{name}' for name in NODES
        ] + [f'chugo = {PACKAGE}.console:chugo'],
    },
)
