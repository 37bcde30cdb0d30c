"""The core imports no ROS: import it in a fresh interpreter where rclpy cannot load."""
import subprocess
import sys
import textwrap

CORE_MODULES = [
    'chugo_vehicle.core',
    'chugo_vehicle.core.errors',
    'chugo_vehicle.core.vehicle',
    'chugo_vehicle.core.kinematics',
]


def test_core_imports_with_ros_unavailable():
    """Block rclpy and every *_msgs package, then import every core module."""
    import chugo_vehicle.core as core_pkg
    from pathlib import Path
    modules = sorted({f'chugo_vehicle.core.{p.stem}'
                      for p in Path(core_pkg.__file__).parent.glob('*.py')
                      if p.stem != '__init__'} | set(CORE_MODULES))
    script = textwrap.dedent(f"""
        import importlib, sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                root = name.split('.')[0]
                if root in ('rclpy', 'rosidl_runtime_py', 'rosbag2_py') or \\
                        root.endswith('_msgs') or root.endswith('_interfaces'):
                    raise ImportError('ROS blocked: ' + name)
                return None
        sys.meta_path.insert(0, Block())
        for name in {modules!r}:
            importlib.import_module(name)
        leaked = [m for m in sys.modules if m.split('.')[0] == 'rclpy']
        assert not leaked, leaked
        print('ok', len({modules!r}))
    """)
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('ok')
