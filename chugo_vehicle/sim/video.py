"""Render a recorded run to an animated GIF: PyBullet's TinyRenderer, DIRECT mode, side view.

ROS-free: reads the bag (``robot_description``, ``sim/odom`` for the true base pose,
``passive_joint_states`` and ``wheel_states`` for the joint angles), rebuilds the scenario's
terrain in a fresh PyBullet client (no physics is stepped: every frame is posed from the
recording), and films it from a fixed camera at the side (−y), looking at the obstacle.
No display is needed. Frames are written with pillow.
"""
from __future__ import annotations

from pathlib import Path
import tempfile
import time

import numpy as np

from chugo_vehicle.core.errors import ChugoError

WIDTH, HEIGHT = 400, 225
FRAME_PERIOD_S = 0.1            # one frame per 0.1 s of sim time (10 fps, real speed)


def _rotation(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _poses(bag_dir):
    """Return (urdf, [(t, base xyz, base xyzw, {joint: angle})]) at FRAME_PERIOD_S."""
    from rosbags.typesys import get_typestore, Stores

    from chugo_vehicle.bag.reader import open_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {'/robot_description': 'std_msgs/msg/String', '/sim/odom': 'nav_msgs/msg/Odometry',
             '/passive_joint_states': 'sensor_msgs/msg/JointState',
             '/wheel_states': 'sensor_msgs/msg/JointState'}
    urdf, joints, frames, next_t = None, {}, [], 0.0
    with open_bag(bag_dir) as reader:
        for message in reader.messages(list(types)):
            msg = store.deserialize_cdr(bytes(message.data), types[message.topic])
            if message.topic == '/robot_description':
                urdf = msg.data
            elif message.topic == '/sim/odom':
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                if t + 1e-9 >= next_t:
                    p, o = msg.pose.pose.position, msg.pose.pose.orientation
                    frames.append((t, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w), dict(joints)))
                    next_t = t + FRAME_PERIOD_S
            else:
                joints.update(zip(msg.name, (float(v) for v in msg.position)))
    if urdf is None or not frames:
        raise ChugoError(f'{bag_dir}: no robot_description or sim/odom to render')
    return urdf, frames


def render_gif(bag_dir, scenario, out_path) -> dict:
    """Render the bag of a run of ``scenario`` (a sim.config Scenario) to ``out_path``.

    Returns ``{'frames': n, 'render_s': wall seconds, 'path': str}``.
    """
    import pybullet
    from pybullet_utils.bullet_client import BulletClient
    from PIL import Image

    from chugo_vehicle.sim.terrain import build_terrain
    start = time.monotonic()
    urdf, frames = _poses(bag_dir)
    p = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        build_terrain(p, scenario.terrain, 1.0)
        with tempfile.TemporaryDirectory(prefix='chugo_video_') as tmp:
            path = Path(tmp) / 'vehicle.urdf'
            path.write_text(urdf, encoding='utf-8')
            body = p.loadURDF(str(path), flags=p.URDF_USE_INERTIA_FROM_FILE)
        inertial = np.array(p.getDynamicsInfo(body, -1)[3])
        index = {p.getJointInfo(body, j)[1].decode(): j for j in range(p.getNumJoints(body))}
        x0 = float(getattr(scenario.terrain, 'start_x_m', 0.0) or 0.0)
        view = p.computeViewMatrix(cameraEyePosition=[x0, -1.8, 0.35],
                                   cameraTargetPosition=[x0, 0.0, 0.08],
                                   cameraUpVector=[0, 0, 1])
        projection = p.computeProjectionMatrixFOV(50.0, WIDTH / HEIGHT, 0.05, 20.0)
        images = []
        for _, xyz, xyzw, angles in frames:
            com = np.array(xyz) + _rotation(xyzw) @ inertial   # base_link origin -> COM
            p.resetBasePositionAndOrientation(body, com.tolist(), list(xyzw))
            for name, angle in angles.items():
                if name in index:
                    p.resetJointState(body, index[name], angle)
            _, _, rgba, _, _ = p.getCameraImage(WIDTH, HEIGHT, view, projection,
                                                renderer=p.ER_TINY_RENDERER)
            rgb = np.asarray(rgba, dtype=np.uint8).reshape(HEIGHT, WIDTH, 4)[:, :, :3]
            images.append(Image.fromarray(rgb))
    finally:
        p.disconnect()
    out_path = Path(out_path)
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        images[0].save(out_path, save_all=True, append_images=images[1:],
                       duration=int(FRAME_PERIOD_S * 1000), loop=0)
    except OSError as exc:
        raise ChugoError(f'--video {out_path}: cannot write it: {exc.strerror or exc}') \
            from None
    return {'frames': len(images), 'render_s': round(time.monotonic() - start, 2),
            'path': str(out_path)}
