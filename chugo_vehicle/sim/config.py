"""Simulator and scenario configuration: ``config/sim.yaml`` and ``config/scenarios.yaml``.

``sim.yaml`` holds the node's parameters under ``vehicle_sim: ros__parameters:`` and, under
its ``simulator:`` key (nested so that rcl parses the file as a params file), the physics
defaults, named friction/geometry ``profiles`` (each a set of overrides of ``physics``) and
the I/O card's sensor model. ``scenarios.yaml`` holds the
terrains, start poses, commanded speeds and end conditions. Everything validates into frozen
dataclasses; a bad value raises :class:`ChugoError` naming the field.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from pathlib import Path
from typing import Any, Mapping

import yaml

from chugo_vehicle import yamlio
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.sensors import CHANNELS
from chugo_vehicle.core.validation import is_integer_multiple, mapping, number
from chugo_vehicle.core.vehicle import LINKS, VehicleDescription
from chugo_vehicle.sim.friction import FrictionPair
from chugo_vehicle.sim.urdf import WHEEL_MODELS

SENSOR_CHANNELS = CHANNELS
TERRAIN_TYPES = ('flat', 'step', 'slope')


def _fail(where: str, key: str, why: str) -> ChugoError:
    return ChugoError(f'{where}: {key}: {why}')


def _keys(raw: Any, where: str, allowed: set, required: set = frozenset()) -> Mapping:
    return mapping(raw, where, allowed, required)


def _num(raw: Mapping, key: str, where: str, default=None, *, positive=False,
         nonnegative=False, minimum=None, maximum=None) -> float:
    return number(raw.get(key, default), f'{where}: {key}', positive=positive,
                  nonnegative=nonnegative, low=minimum, high=maximum)


def _read_yaml(path: str | Path, what: str) -> Any:
    path = Path(path)
    try:
        return yamlio.safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        raise ChugoError(f'{what}: cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ChugoError(f'{what}: {path} is not valid YAML: {exc}') from None


# ---------------------------------------------------------------------------- sensors
@dataclass(frozen=True)
class SensorChannel:
    """One analog channel: volts = offset + gain · angle + bias + noise."""

    offset_v: float = 2.5
    gain_v_per_rad: float = 2.0
    bias_v: float = 0.0
    noise_std_v: float = 0.0


@dataclass(frozen=True)
class SensorConfig:
    """The I/O card: per-channel transfer, range and resolution."""

    channels: Mapping[str, SensorChannel]
    v_min: float = 0.0
    v_max: float = 5.0
    bits: int = 12          # quantisation over [v_min, v_max]; 0 = none


def sensor_config_from_dict(raw: Any, where: str = 'simulator.sensors') -> SensorConfig:
    """Validate the ``sensors`` section."""
    raw = _keys(raw, where, {'v_min', 'v_max', 'bits', 'channels'}, {'channels'})
    channels_raw = _keys(raw['channels'], f'{where}.channels', set(SENSOR_CHANNELS),
                         set(SENSOR_CHANNELS))
    channels = {}
    for name in SENSOR_CHANNELS:
        here = f'{where}.channels.{name}'
        ch = _keys(channels_raw[name], here,
                   {'offset_v', 'gain_v_per_rad', 'bias_v', 'noise_std_v'})
        gain = _num(ch, 'gain_v_per_rad', here, 2.0)
        if gain == 0.0:
            raise _fail(here, 'gain_v_per_rad', 'must not be 0')
        channels[name] = SensorChannel(offset_v=_num(ch, 'offset_v', here, 2.5),
                                       gain_v_per_rad=gain, bias_v=_num(ch, 'bias_v', here, 0.0),
                                       noise_std_v=_num(ch, 'noise_std_v', here, 0.0,
                                                        nonnegative=True))
    v_min = _num(raw, 'v_min', where, 0.0)
    v_max = _num(raw, 'v_max', where, 5.0)
    if not v_min < v_max:
        raise _fail(where, 'v_max', f'must exceed v_min ({v_min}), got {v_max}')
    bits = raw.get('bits', 12)
    if isinstance(bits, bool) or not isinstance(bits, int) or not 0 <= bits <= 24:
        raise _fail(where, 'bits', f'expected an integer in [0, 24], got {bits!r}')
    return SensorConfig(channels=channels, v_min=v_min, v_max=v_max, bits=bits)


# ---------------------------------------------------------------------------- perturbation
@dataclass(frozen=True)
class PerturbationRanges:
    """Half-widths of the uniform physical perturbations a seed draws (all 0 = none)."""

    start_x_m: float = 0.0          # start position along x
    start_yaw_deg: float = 0.0      # start heading
    friction_rel: float = 0.0       # one relative factor on both μs and μk (keeps μk/μs)
    obstacle_x_m: float = 0.0       # terrain start_x_m (where the step or slope begins)

    @property
    def zero(self) -> bool:
        """Return True if no perturbation is drawn."""
        return not any((self.start_x_m, self.start_yaw_deg, self.friction_rel,
                        self.obstacle_x_m))


def perturbation_from_dict(raw: Any, where: str = 'simulator.perturbation'
                           ) -> PerturbationRanges:
    """Validate the ``perturbation`` section (every value a half-width >= 0)."""
    names = set(PerturbationRanges.__dataclass_fields__)
    raw = _keys(raw or {}, where, names)
    values = {k: _num(raw, k, where, nonnegative=True) for k in raw}
    if values.get('friction_rel', 0.0) >= 0.5:
        raise _fail(where, 'friction_rel', f'must be < 0.5, got {values["friction_rel"]}')
    return PerturbationRanges(**values)


# ---------------------------------------------------------------------------- physics
@dataclass(frozen=True)
class SimConfig:
    """Physics, friction and sensor settings of one simulator profile.

    Friction: Bullet has one Coulomb coefficient per body and multiplies the two bodies'
    values; the terrain carries ``ground_mu`` (1.0) so the wheel–ground coefficient is the
    wheel's. Each wheel contact uses ``wheel_mu_static`` while it sticks and
    ``wheel_mu_kinetic`` while it slides (:mod:`chugo_vehicle.sim.friction`, switched every
    physics step); ``paper`` is Table I's 0.4 / 0.3.

    Free rollers: an omni wheel's rollers turn on pins, so rolling along the wheel's axle
    costs a force ``roller_resistance`` × the wheel's normal load (bearing friction and the
    rollers' rolling resistance; docs/vehicle_model.md §2b). It is a Coulomb coefficient
    along the axle, independent of the tread's μs/μk; 0 is the ideal free roller.
    """

    profile: str = 'paper'
    physics_rate_hz: float = 300.0
    control_rate_hz: float = 100.0
    solver_iterations: int = 50
    wheel_model: str = 'rounded'
    wheel_mu_static: float = 0.4
    wheel_mu_kinetic: float = 0.3
    ground_mu: float = 1.0
    body_mu: float = 0.5
    roller_resistance: float = 0.0   # axial force / normal load of a wheel rolling on its rollers
    contact_stiffness_n_per_m: float = 1.0e5
    contact_damping_n_s_per_m: float = 1.1e3
    gravity_mps2: float = 9.81
    settle_s: float = 0.3
    link_com_m: tuple = ()      # ((link, (x, y, z)), ...): a profile's centre-of-mass changes
    sensors: SensorConfig = field(default_factory=lambda: SensorConfig(
        channels={name: SensorChannel() for name in SENSOR_CHANNELS}))
    perturbation: PerturbationRanges = field(default_factory=lambda: PerturbationRanges())

    @property
    def wheel_mu(self) -> float:
        """Return the static wheel friction (the single value of older profiles)."""
        return self.wheel_mu_static

    @property
    def friction(self) -> FrictionPair:
        """Return the wheels' (μs, μk)."""
        return FrictionPair(self.wheel_mu_static, self.wheel_mu_kinetic)

    def with_friction(self, mu_static: float, mu_kinetic: float | None = None) -> 'SimConfig':
        """Return a copy with other wheel friction coefficients.

        :param mu_kinetic: ``None`` keeps this profile's ratio μk/μs.
        :raises ChugoError: unless 0 < μk ≤ μs (finite).
        """
        if mu_kinetic is None:
            mu_kinetic = float(mu_static) * self.wheel_mu_kinetic / self.wheel_mu_static
        pair = FrictionPair(float(mu_static), float(mu_kinetic))
        return replace(self, wheel_mu_static=pair.mu_static, wheel_mu_kinetic=pair.mu_kinetic)

    def unperturbed(self) -> 'SimConfig':
        """Return a copy whose seeds draw no physical perturbation (sensor noise only)."""
        return replace(self, perturbation=PerturbationRanges())

    def apply_to(self, vehicle: VehicleDescription) -> VehicleDescription:
        """Return the vehicle with this profile's geometry changes (unchanged if none)."""
        if not self.link_com_m:
            return vehicle
        links = dict(vehicle.links)
        for link, com in self.link_com_m:
            links[link] = replace(links[link], com_m=tuple(com))
        return replace(vehicle, links=links)

    @property
    def substeps(self) -> int:
        """Return the physics steps per control period."""
        return int(round(self.physics_rate_hz / self.control_rate_hz))

    @property
    def control_period_ns(self) -> int:
        """Return the control period [ns] (stamps are integer multiples of it)."""
        return int(round(1e9 / self.control_rate_hz))


_PHYSICS_KEYS = {'physics_rate_hz', 'control_rate_hz', 'solver_iterations', 'wheel_model',
                 'wheel_mu_static', 'wheel_mu_kinetic', 'ground_mu', 'body_mu',
                 'roller_resistance', 'contact_stiffness_n_per_m',
                 'contact_damping_n_s_per_m', 'gravity_mps2', 'settle_s'}


def _physics(raw: Mapping, where: str, base: SimConfig) -> SimConfig:
    raw = _keys(raw, where, _PHYSICS_KEYS | {'description', 'link_com_m'})
    values = {}
    if 'link_com_m' in raw:
        coms = _keys(raw['link_com_m'], f'{where}.link_com_m', set(LINKS))
        pairs = []
        for link, com in coms.items():
            here = f'{where}.link_com_m.{link}'
            if not isinstance(com, (list, tuple)) or len(com) != 3:
                raise ChugoError(f'{here}: expected a list of 3 numbers, got {com!r}')
            pairs.append((link, tuple(_num({'v': v}, 'v', here) for v in com)))
        values['link_com_m'] = tuple(pairs)
    for key in _PHYSICS_KEYS - {'wheel_model', 'solver_iterations'}:
        if key in raw:
            values[key] = _num(raw, key, where,
                               positive=key not in ('settle_s', 'roller_resistance'),
                               nonnegative=True)
    if 'solver_iterations' in raw:
        iters = raw['solver_iterations']
        if isinstance(iters, bool) or not isinstance(iters, int) or not 1 <= iters <= 1000:
            raise _fail(where, 'solver_iterations', f'expected an integer in [1, 1000], '
                        f'got {iters!r}')
        values['solver_iterations'] = iters
    if 'wheel_model' in raw:
        if raw['wheel_model'] not in WHEEL_MODELS:
            raise _fail(where, 'wheel_model', f'must be one of {WHEEL_MODELS}, got '
                        f'{raw["wheel_model"]!r}')
        values['wheel_model'] = raw['wheel_model']
    return replace(base, **values)


def check_rates(config: SimConfig, where: str = 'simulator') -> SimConfig:
    """Return the config if the physics rate is an integer multiple of the control rate."""
    if not is_integer_multiple(config.physics_rate_hz, config.control_rate_hz):
        raise _fail(where, 'physics_rate_hz', f'must be an integer multiple of '
                    f'control_rate_hz ({config.control_rate_hz}), got {config.physics_rate_hz}')
    return config


def sim_config_from_dict(document: Any, profile: str | None = None,
                         mu_static: float | None = None, mu_kinetic: float | None = None,
                         **overrides) -> SimConfig:
    """Build the :class:`SimConfig` of a profile from a parsed ``sim.yaml``.

    :param profile: profile name (or an alias under ``profile_aliases``); ``None`` takes
        ``vehicle_sim.ros__parameters.profile``.
    :param mu_static: wheel static friction override; ``None`` keeps the profile's.
    :param mu_kinetic: wheel kinetic friction override; ``None`` keeps the profile's, or,
        when only ``mu_static`` is given, the profile's ratio μk/μs times it.
    :param overrides: physics keys to override last (e.g. ``wheel_model='sphere'``).
    """
    top = _keys(document, 'sim.yaml', {'vehicle_sim'}, {'vehicle_sim'})
    node = _keys(top['vehicle_sim'], 'vehicle_sim', {'ros__parameters'}, {'ros__parameters'})
    params = node['ros__parameters']
    if not isinstance(params, Mapping) or 'simulator' not in params:
        raise ChugoError('sim.yaml: vehicle_sim.ros__parameters.simulator: missing')
    sim = _keys(params['simulator'], 'simulator',
                {'physics', 'profiles', 'profile_aliases', 'perturbation', 'sensors'},
                {'physics', 'profiles', 'sensors'})
    if profile is None:
        profile = params.get('profile', 'paper')
    profiles = _keys(sim['profiles'], 'simulator.profiles', set(sim['profiles'] or {}))
    aliases = _keys(sim.get('profile_aliases') or {}, 'simulator.profile_aliases',
                    set(sim.get('profile_aliases') or {}))
    name = aliases.get(profile, profile)
    if name not in profiles:
        raise ChugoError(f'sim.yaml: unknown profile {profile!r} (have '
                         f'{", ".join(sorted(set(profiles) | set(aliases)))})')
    config = SimConfig(profile=name, sensors=sensor_config_from_dict(sim['sensors']),
                       perturbation=perturbation_from_dict(sim.get('perturbation')))
    config = _physics(sim['physics'], 'simulator.physics', config)
    config = _physics(profiles[name] or {}, f'simulator.profiles.{name}', config)
    if overrides:
        config = _physics(overrides, 'overrides', config)
    where = f'simulator.profiles.{name}'
    for key, value in (('mu_static', mu_static), ('mu_kinetic', mu_kinetic)):
        if value is not None:
            _num({key: value}, key, 'overrides', positive=True)
    try:
        config.friction
        if mu_static is not None:
            config = config.with_friction(mu_static, mu_kinetic)
        elif mu_kinetic is not None:
            config = config.with_friction(config.wheel_mu_static, mu_kinetic)
    except ChugoError as exc:
        raise ChugoError(f'{where}: {exc}') from None
    return check_rollers(check_rates(config), where)


def check_rollers(config: SimConfig, where: str = 'simulator') -> SimConfig:
    """Return the config if its roller resistance is below the tread's kinetic friction.

    A roller that resists more than the tread slides would no longer be a free roller; Bullet
    gets the resistance as the anisotropic factor ``roller_resistance / μ`` along the axle,
    which must stay below 1.
    """
    limit = config.wheel_mu_kinetic * config.ground_mu
    if not config.roller_resistance < limit:
        raise _fail(where, 'roller_resistance', f'must be below the kinetic wheel friction '
                    f'({limit:g}), got {config.roller_resistance:g}')
    return config


def load_sim_config(path: str | Path | None = None, profile: str | None = None,
                    mu_static: float | None = None, mu_kinetic: float | None = None,
                    **overrides) -> SimConfig:
    """Load ``config/sim.yaml`` (or ``path``) and return one profile's :class:`SimConfig`.

    ``mu_static`` / ``mu_kinetic`` override the wheel friction as in
    :func:`sim_config_from_dict`.
    """
    if path is None:
        from chugo_vehicle.paths import config_path
        path = config_path('sim.yaml')
    return sim_config_from_dict(_read_yaml(path, 'sim config'), profile, mu_static, mu_kinetic,
                                **overrides)


def profile_names(path: str | Path | None = None) -> tuple[str, ...]:
    """Return the profile names defined in ``sim.yaml``."""
    if path is None:
        from chugo_vehicle.paths import config_path
        path = config_path('sim.yaml')
    document = _read_yaml(path, 'sim config')
    try:
        return tuple(document['vehicle_sim']['ros__parameters']['simulator']['profiles'])
    except (KeyError, TypeError):
        raise ChugoError(f'sim config: {path} has no simulator profiles') from None


# ---------------------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class Terrain:
    """The ground: flat, a step (height × length) or a slope (angle, height, plateau)."""

    kind: str = 'flat'             # flat | step | slope
    start_x_m: float = 0.6         # world x where the obstacle begins
    height_m: float = 0.0
    length_m: float = 1.0          # step top length
    angle_rad: float = 0.0         # slope angle
    plateau_m: float = 1.0         # slope's plateau length

    @property
    def top_x_m(self) -> float:
        """Return the world x where the obstacle's top begins (its climbing is done)."""
        if self.kind == 'slope':
            return self.start_x_m + self.height_m / math.tan(self.angle_rad)
        return self.start_x_m


@dataclass(frozen=True)
class EndConditions:
    """When a scenario ends, and how."""

    timeout_s: float = 30.0
    success_margin_m: float = 0.10      # every group's axle this far beyond the top edge
    goal_distance_m: float = 1.0        # flat floor: travelled distance for success
    stall_speed_mps: float = 0.02
    stall_time_s: float = 3.0           # 0 disables the stall check
    grace_s: float = 1.0                # no stall/contact checks before this time
    tip_angle_rad: float = 1.0          # rear-body roll or pitch beyond this = tipped over
    no_contact_time_s: float = 1.0      # a wheel group airborne this long = failure
    max_yaw_error_rad: float = 0.6      # heading off the start heading by more = failure
    chassis_force_n: float = 0.0        # a chassis box carrying more than this ...
    chassis_time_s: float = 0.2         # ... for this long = failure (0 N disables it)
    progress_step_m: float = 0.01       # progress counts when it beats its best by this
    no_progress_time_s: float = 0.0     # no such progress for this long = failure (0: off)
    max_lateral_error_m: float = 0.0    # off the start line by more (no ẏ command) = failure


@dataclass(frozen=True)
class Scenario:
    """One scenario: terrain, start pose, commanded body twist, end conditions."""

    name: str
    terrain: Terrain
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    start_yaw_rad: float = 0.0
    command: tuple[float, float, float] = (0.25, 0.0, 0.0)   # ẋ [m/s], ẏ [m/s], θ̇ [rad/s]
    end: EndConditions = EndConditions()

    def with_overrides(self, step_height_m: float | None = None,
                       slope_angle_deg: float | None = None,
                       slope_height_m: float | None = None) -> 'Scenario':
        """Return a copy with the obstacle's size changed (None keeps a value)."""
        terrain = self.terrain
        if step_height_m is not None:
            if terrain.kind != 'step':
                raise ChugoError(f'scenario {self.name}: step_height_m needs a step terrain')
            terrain = replace(terrain, height_m=_positive(step_height_m, 'step_height_m'))
        if slope_angle_deg is not None or slope_height_m is not None:
            if terrain.kind != 'slope':
                raise ChugoError(f'scenario {self.name}: slope overrides need a slope terrain')
            if slope_angle_deg is not None:
                angle = _positive(slope_angle_deg, 'slope_angle_deg')
                if angle >= 90.0:
                    raise ChugoError(f'slope_angle_deg must be below 90, got {angle}')
                terrain = replace(terrain, angle_rad=math.radians(angle))
            if slope_height_m is not None:
                terrain = replace(terrain, height_m=_positive(slope_height_m, 'slope_height_m'))
        return replace(self, terrain=terrain)


def _positive(value: Any, name: str) -> float:
    return _num({name: value}, name, 'scenario override', positive=True)


def _terrain(raw: Any, where: str) -> Terrain:
    raw = _keys(raw, where, {'type', 'start_x_m', 'height_m', 'length_m', 'angle_deg',
                             'plateau_m'}, {'type'})
    kind = raw['type']
    if kind not in TERRAIN_TYPES:
        raise _fail(where, 'type', f'must be one of {TERRAIN_TYPES}, got {kind!r}')
    if kind == 'flat':
        return Terrain(kind='flat')
    terrain = Terrain(kind=kind, start_x_m=_num(raw, 'start_x_m', where, 0.6),
                      height_m=_num(raw, 'height_m', where, positive=True))
    if kind == 'step':
        return replace(terrain, length_m=_num(raw, 'length_m', where, 1.0, positive=True))
    angle = _num(raw, 'angle_deg', where, positive=True, maximum=89.0)
    return replace(terrain, angle_rad=math.radians(angle),
                   plateau_m=_num(raw, 'plateau_m', where, 1.0, positive=True))


def _end(raw: Any, where: str, base: EndConditions) -> EndConditions:
    names = set(EndConditions.__dataclass_fields__)
    raw = _keys(raw or {}, where, names)
    return replace(base, **{k: _num(raw, k, where, nonnegative=True) for k in raw})


def scenarios_from_dict(document: Any) -> dict:
    """Validate a parsed ``scenarios.yaml`` into ``{name: Scenario}``."""
    top = _keys(document, 'scenarios.yaml', {'defaults', 'scenarios'}, {'scenarios'})
    defaults = _keys(top.get('defaults') or {}, 'defaults', {'end'})
    base_end = _end(defaults.get('end'), 'defaults.end', EndConditions())
    if not isinstance(top['scenarios'], Mapping) or not top['scenarios']:
        raise ChugoError('scenarios.yaml: scenarios: expected a non-empty mapping')
    out = {}
    for name, raw in top['scenarios'].items():
        where = f'scenarios.{name}'
        raw = _keys(raw, where, {'description', 'terrain', 'start', 'command', 'end'},
                    {'terrain'})
        start = _keys(raw.get('start') or {}, f'{where}.start', {'x_m', 'y_m', 'yaw_rad'})
        command = _keys(raw.get('command') or {}, f'{where}.command',
                        {'vx_mps', 'vy_mps', 'wz_radps'})
        out[str(name)] = Scenario(
            name=str(name), terrain=_terrain(raw['terrain'], f'{where}.terrain'),
            start_xy_m=(_num(start, 'x_m', f'{where}.start', 0.0),
                        _num(start, 'y_m', f'{where}.start', 0.0)),
            start_yaw_rad=_num(start, 'yaw_rad', f'{where}.start', 0.0),
            command=(_num(command, 'vx_mps', f'{where}.command', 0.25),
                     _num(command, 'vy_mps', f'{where}.command', 0.0),
                     _num(command, 'wz_radps', f'{where}.command', 0.0)),
            end=_end(raw.get('end'), f'{where}.end', base_end))
    return out


def load_scenarios(path: str | Path | None = None) -> dict:
    """Load ``config/scenarios.yaml`` (or ``path``) into ``{name: Scenario}``."""
    if path is None:
        from chugo_vehicle.paths import config_path
        path = config_path('scenarios.yaml')
    return scenarios_from_dict(_read_yaml(path, 'scenarios'))


def load_scenario(name: str, path: str | Path | None = None, **overrides) -> Scenario:
    """Return one scenario by name, with optional obstacle overrides (see ``with_overrides``)."""
    scenarios = load_scenarios(path)
    if name not in scenarios:
        raise ChugoError(f'unknown scenario {name!r} (have {", ".join(sorted(scenarios))})')
    return scenarios[name].with_overrides(**overrides)
