"""ament_python packaging of gear_dynamics (the repo root is the ROS 2 package).

Console scripts are declared once, in CONSOLE_SCRIPTS below: adding a node
executable is one line there. tools/setup.sh and colcon both install every entry
into <prefix>/lib/gear_dynamics/, where `ros2 run gear_dynamics <name>` looks.
"""
import os

from setuptools import find_packages, setup

PACKAGE = 'gear_dynamics'
HERE = os.path.dirname(os.path.abspath(__file__))

# name = module:function. One line per executable.
CONSOLE_SCRIPTS = [
    'gear-dynamics = gear_dynamics.cli:main',
    'recorder = gear_dynamics.nodes.recorder:main',
    'player = gear_dynamics.nodes.player:main',
    'mesh_analyzer = gear_dynamics.nodes.mesh_analyzer:main',
    'condition_monitor = gear_dynamics.nodes.condition_monitor:main',
    'live_view = gear_dynamics.nodes.live_view:main',
    'can_bridge = gear_dynamics.nodes.can_bridge:main',
    'rig_simulator = gear_dynamics.nodes.rig_simulator:main',
    'delay_controller = gear_dynamics.nodes.delay_controller:main',
    'gear_model = gear_dynamics.nodes.gear_model:main',
    'drive_profile = gear_dynamics.nodes.drive_profile:main',
]


def tree_data_files(top):
    """(share/gear_dynamics/<dir>, [files]) for every directory under `top`."""
    entries = []
    for dirpath, dirnames, filenames in os.walk(os.path.join(HERE, top)):
        dirnames[:] = sorted(d for d in dirnames if d != '__pycache__')
        files = sorted(os.path.relpath(os.path.join(dirpath, f), HERE)
                       for f in filenames if not f.endswith('.pyc'))
        if files:
            rel = os.path.relpath(dirpath, HERE)
            entries.append((os.path.join('share', PACKAGE, rel), files))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        *tree_data_files('config'),
        *tree_data_files('launch'),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='gear_dynamics maintainers',
    maintainer_email='gear-dynamics@example.com',
    description='Nonlinear gear-transmission dynamics for test rigs (ROS 2 Jazzy)',
    license='Apache-2.0',
    python_requires='>=3.11',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
