"""Build the scenario's terrain in a PyBullet world (flat floor, step, slope + plateau).

Obstacles run across the world y axis and start at ``terrain.start_x_m``; the floor is the
plane z = 0. Every terrain body carries the friction coefficient ``ground_mu`` (Bullet
multiplies it with the wheel's).
"""
from __future__ import annotations

import math

from chugo_vehicle.sim.config import Terrain

OBSTACLE_WIDTH_M = 20.0    # across the run (y): wide like a real step, no way around it


def ground_height_m(terrain: Terrain, x_m: float) -> float:
    """Return the terrain's surface height [m] at world x (the obstacle's profile)."""
    if terrain.kind == 'flat' or x_m < terrain.start_x_m:
        return 0.0
    if terrain.kind == 'step':
        return terrain.height_m if x_m <= terrain.start_x_m + terrain.length_m else 0.0
    top = terrain.top_x_m
    if x_m < top:
        return (x_m - terrain.start_x_m) * math.tan(terrain.angle_rad)
    return terrain.height_m if x_m <= top + terrain.plateau_m else 0.0


def build_terrain(client, terrain: Terrain, ground_mu: float) -> list[int]:
    """Create the floor and the obstacle in ``client`` (a BulletClient); return body ids."""
    p = client
    bodies = [p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE))]
    half_w = 0.5 * OBSTACLE_WIDTH_M
    if terrain.kind == 'step':
        half = [0.5 * terrain.length_m, half_w, 0.5 * terrain.height_m]
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.6, 0.4, 1])
        bodies.append(p.createMultiBody(0, shape, visual, basePosition=[
            terrain.start_x_m + half[0], 0.0, half[2]]))
    elif terrain.kind == 'slope':
        # Ramp and plateau as one convex prism: no seam at the top edge to catch a wheel.
        x0, x1, h = terrain.start_x_m, terrain.top_x_m, terrain.height_m
        x2 = x1 + terrain.plateau_m
        vertices = [[x, y, z] for y in (-half_w, half_w)
                    for x, z in ((x0, 0.0), (x1, h), (x2, h), (x2, 0.0))]
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices)
        visual = p.createVisualShape(p.GEOM_MESH, vertices=vertices,
                                     indices=[0, 1, 2, 0, 2, 3, 4, 6, 5, 4, 7, 6, 0, 4, 5, 0, 5, 1,
                                              1, 5, 6, 1, 6, 2, 2, 6, 7, 2, 7, 3],
                                     rgbaColor=[0.7, 0.6, 0.4, 1])
        bodies.append(p.createMultiBody(0, shape, visual))
    for body in bodies:
        p.changeDynamics(body, -1, lateralFriction=ground_mu, restitution=0.0)
    return bodies
