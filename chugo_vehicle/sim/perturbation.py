"""Small physical perturbations a run's seed draws (its own stream, apart from sensor noise).

A run is (scenario, controller, profile, seed). Besides the I/O card's noise, the seed draws,
uniformly within the half-widths of ``simulator.perturbation`` in ``config/sim.yaml``: the start
x and yaw, one relative factor applied to both wheel friction coefficients (so μk/μs is kept:
the profile's ratio is a modelling choice, the factor stands for a different floor), and the
obstacle's start x. The stream is ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(1,)))``, independent of the sensor-noise stream ``default_rng(seed)``: adding or
removing a perturbation never changes the noise a seed gives. The draws are made in a fixed
order, always (zero ranges give zero values), so the same seed gives the same perturbation.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import math

import numpy as np

from chugo_vehicle.sim.config import PerturbationRanges, Scenario, SimConfig

PERTURBATION_STREAM = 1      # spawn key of the perturbation stream of a seed


@dataclass(frozen=True)
class Perturbation:
    """What one seed drew (all zero / factor 1 for an unperturbed run)."""

    start_dx_m: float = 0.0
    start_dyaw_rad: float = 0.0
    friction_factor: float = 1.0
    obstacle_dx_m: float = 0.0

    def as_dict(self) -> dict:
        """Return the draws as a plain dict (for logs and summaries)."""
        return asdict(self)

    def apply(self, config: SimConfig, scenario: Scenario) -> tuple[SimConfig, Scenario]:
        """Return the config and scenario with these perturbations applied."""
        if self.friction_factor != 1.0:
            config = config.with_friction(config.wheel_mu_static * self.friction_factor,
                                          config.wheel_mu_kinetic * self.friction_factor)
        x, y = scenario.start_xy_m
        terrain = scenario.terrain
        if terrain.kind != 'flat':
            terrain = replace(terrain, start_x_m=terrain.start_x_m + self.obstacle_dx_m)
        scenario = replace(scenario, start_xy_m=(x + self.start_dx_m, y), terrain=terrain,
                           start_yaw_rad=scenario.start_yaw_rad + self.start_dyaw_rad)
        return config, scenario


def draw_perturbation(ranges: PerturbationRanges, seed: int) -> Perturbation:
    """Return the perturbation of ``seed`` (uniform in ± each half-width)."""
    if ranges.zero:
        return Perturbation()
    rng = np.random.default_rng(np.random.SeedSequence(int(seed),
                                                       spawn_key=(PERTURBATION_STREAM,)))
    u = rng.uniform(-1.0, 1.0, size=4)
    return Perturbation(start_dx_m=float(u[0] * ranges.start_x_m),
                        start_dyaw_rad=float(math.radians(u[1] * ranges.start_yaw_deg)),
                        friction_factor=float(1.0 + u[2] * ranges.friction_rel),
                        obstacle_dx_m=float(u[3] * ranges.obstacle_x_m))
