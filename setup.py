"""ament_python / setuptools entry point; metadata lives in setup.cfg."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'piperack'

setup(
    name=PACKAGE,
    packages=find_packages('src'),
    package_dir={'': 'src'},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + PACKAGE + '/urdf', sorted(glob('urdf/*.urdf'))),
    ],
)
