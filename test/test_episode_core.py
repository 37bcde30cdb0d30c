"""The core engine on its own: the nodes' settings, bad input, no ROS anywhere in it."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from chugo_vehicle.eval.episode import EpisodeSpec, run_core
from chugo_vehicle.eval.pipeline import PipelineSettings


def test_core_engine_reads_the_nodes_config(tmp_path, prototype):
    import yaml
    from chugo_vehicle.paths import config_path
    document = yaml.safe_load(config_path('controller.yaml').read_text())
    kp = document['traction_controller']['ros__parameters']['kp']
    assert PipelineSettings.load(prototype, 'fixed').controller.gains.kp == kp
    document['traction_controller']['ros__parameters']['kp'] = kp + 0.25
    changed = tmp_path / 'controller.yaml'
    changed.write_text(yaml.safe_dump(document))
    settings = PipelineSettings.load(prototype, 'oracle', changed)
    assert settings.controller.gains.kp == kp + 0.25
    assert settings.reference.model.value == 'oracle'
    assert settings.reference.use_stamped_cmd_vel        # as chugo run starts the node


def test_bad_input_is_an_error_result_not_a_traceback():
    result = run_core(EpisodeSpec('step', 'nonsense', 'climbing', 0))
    assert result.outcome == 'error' and 'nonsense' in result.reason


@pytest.mark.slow
def test_core_engine_runs_with_ros_unavailable():
    """Block rclpy and every *_msgs package, then run 30 samples of the loop."""
    script = textwrap.dedent("""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                root = name.split('.')[0]
                if root in ('rclpy', 'rosidl_runtime_py', 'rosbag2_py') or \\
                        root.endswith('_msgs') or root.endswith('_interfaces'):
                    raise ImportError('ROS blocked: ' + name)
                return None
        sys.meta_path.insert(0, Block())
        from chugo_vehicle.eval.pipeline import run_pipeline
        run = run_pipeline(['step', '--profile', 'climbing', '--controller', 'proposed'],
                           max_steps=30)
        # sample 0 is stamped 0: invalid under the stamp policy, unanswered (as in the graph)
        assert run.steps == 30 and len(run.topics['wheel_effort_commands']) == 30
        assert not [m for m in sys.modules if m.split('.')[0] == 'rclpy']
        print('ok')
    """)
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith('ok')
