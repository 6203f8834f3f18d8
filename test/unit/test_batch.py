# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The batch API: N robots of one kind stepped together give each robot's own doubles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import batch, integrators, models
from mr_dynamics.friction import BatchCoulomb, coulomb, libm_tanh, TANH_ONE_FROM
from mr_dynamics.models.base import libm_map

STEPS = 2000
DT = 1e-3
ROBOTS = 6

#: Per vectorised kind: parameter sets that vary every robot (actuators, friction on and off).
VARIANTS: dict[str, list[dict[str, object]]] = {
    'diff_drive': [
        {'actuator': 'torque', 'coulomb_friction': 0.0, 'rolling_resistance': 0.0},
        {'actuator': 'torque', 'coulomb_friction': 0.02, 'rolling_resistance': 0.015},
        {'actuator': 'dc_motor', 'coulomb_friction': 0.01, 'rolling_resistance': 0.015},
        {'actuator': 'dc_motor', 'coulomb_friction': 0.0, 'rolling_resistance': 0.0}],
    'unicycle': [{}],
    'first_order': [{}],
    # Stiff tyres on small wheels (the stiffest eigenvalue, r² c_κ N / (v_ε I_0), bounds dt):
    # floors and stiffnesses chosen so that every draw is RK4-stable at DT.
    'diff_drive_slip': [
        {'actuator': 'torque', 'slip_velocity_floor': 0.3, 'longitudinal_stiffness': 6.0},
        {'actuator': 'dc_motor', 'slip_velocity_floor': 0.4, 'longitudinal_stiffness': 8.0,
         'friction_coefficient': 0.3}],
    'omni3': [
        {'actuator': 'torque'},
        {'actuator': 'dc_motor', 'wheel_angles': (0.3, 2.2, 4.0), 'friction_x': 0.4,
         'friction_y': 0.6, 'friction_yaw': 0.05}],
    'mecanum4': [
        {'actuator': 'torque', 'friction_x': 0.5, 'friction_y': 0.3, 'friction_yaw': 0.08},
        {'actuator': 'dc_motor', 'roller_angle': 0.6}],
}
VECTORISED = [kind for kind in models.KINDS if models.model_class(kind).vectorised_dynamics]


def varied_robots(kind: str, base: dict[str, object], rng: np.random.Generator
                  ) -> list[models.Model]:
    """
    ROBOTS models of ``kind`` whose positive top-level numbers are scaled by 0.8-1.25.

    The numbers are those of ``base`` where it gives them, else the defaults.
    """
    cls = models.model_class(kind)
    defaults = cls.Params()
    robots = []
    for _ in range(ROBOTS):
        params = dict(base)
        for name in cls.Params.numeric_names():
            value = params.get(name, getattr(defaults, name, None))
            if isinstance(value, float) and 0.0 < value < math.inf:
                params[name] = value * float(rng.uniform(0.8, 1.25))
        robots.append(models.create(kind, **params))
    return robots


def random_start(group: batch.Batch, rng: np.random.Generator) -> np.ndarray:
    """Rest states with random headings and twists (those states only), so that yaw wraps."""
    x0 = group.default_states()
    for j, robot in enumerate(group.models):
        x0[j, robot.pose_indices[2]] = rng.uniform(-math.pi, math.pi)
        for index, scale in zip(robot.twist_indices, (1.0, 0.3, 4.0)):
            if index is not None:
                x0[j, index] = rng.uniform(-scale, scale)
    return x0


def random_inputs(group: batch.Batch, rng: np.random.Generator) -> np.ndarray:
    """Return inputs beyond the limits on some robots (saturation), small on others."""
    high = np.array([robot.input_limits()[1] for robot in group.models])
    return rng.uniform(-1.5, 1.5, high.shape) * high


def test_the_vectorised_kinds_are_declared_and_include_diff_drive():
    assert 'diff_drive' in VECTORISED
    assert batch.VECTORISED_KINDS == tuple(VECTORISED)
    assert set(VARIANTS) == set(VECTORISED)  # a newly vectorised kind needs its variants here


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_is_batched_or_refused_by_name(kind):
    robots = [models.create(kind) for _ in range(2)]
    if kind in VECTORISED:
        assert batch.Batch(robots).size == 2
    else:
        with pytest.raises(ValueError, match=f"kind '{kind}' has no vectorised dynamics"):
            batch.Batch(robots)


@pytest.mark.parametrize('kind, variant', [(k, i) for k in VECTORISED
                                           for i in range(len(VARIANTS[k]))])
def test_a_robot_in_a_batch_follows_its_own_trajectory_bit_for_bit(kind, variant):
    rng = np.random.default_rng(13 + variant)
    group = batch.Batch(varied_robots(kind, VARIANTS[kind][variant], rng))
    x0, u = random_start(group, rng), random_inputs(group, rng)
    t, X = group.simulate(x0, u, DT, STEPS * DT)
    assert X.shape == (STEPS + 1, ROBOTS, len(group.state_names))
    assert np.isfinite(X).all(), 'a robot diverged: bit equality of inf and nan shows nothing'
    wrapped = False
    for j, robot in enumerate(group.models):
        t_alone, alone = integrators.simulate(robot, x0[j], u[j], DT, STEPS * DT)
        np.testing.assert_array_equal(t, t_alone)
        assert alone.tobytes() == X[:, j].tobytes(), f'robot {j} left its own doubles'
        wrapped |= bool(np.any(np.abs(np.diff(alone[:, 2])) > math.pi))
    assert wrapped, 'no yaw wrapped: the test would not see a wrapping mismatch'
    assert_every_branch_taken(group, X)


def assert_every_branch_taken(group: batch.Batch, X: np.ndarray) -> None:
    """
    Check that ``X`` (steps, robots, states) moved sideways where the kind can, and slid.

    Kinds with a lateral velocity state moved sideways; kinds that report wheel slip had
    wheels both inside and on the friction circle (|F| = μ N), so that the vectorised
    friction circle is compared with the scalar one on either side.
    """
    lateral = group.models[0].twist_indices[1]
    if lateral is not None:
        assert np.abs(X[:, :, lateral]).max() > 0.05, 'no robot moved sideways'
    if group.models[0].wheel_slip(X[0, 0]) is None:
        return
    inside = on_circle = False
    for j, robot in enumerate(group.models):
        mu = robot.params.friction_coefficient
        for x in X[::10, j]:
            _, _, forces = robot.wheel_slip(x)
            for fx, fy, load in forces:
                ratio = math.hypot(fx, fy) / (mu * load)
                inside |= ratio < 0.5
                on_circle |= ratio > 1.0 - 1e-12
    assert inside and on_circle, f'tyres inside the circle: {inside}, on it: {on_circle}'


@pytest.mark.parametrize('kind', VECTORISED)
def test_step_is_one_step_of_simulate_and_of_list_stepper(kind):
    rng = np.random.default_rng(5)
    group = batch.Batch(varied_robots(kind, VARIANTS[kind][-1], rng))
    x0, u = random_start(group, rng), random_inputs(group, rng)
    stepped = group.step(x0, u, DT)
    assert stepped.tobytes() == group.simulate(x0, u, DT, DT)[1][1].tobytes()
    assert group.advance(x0.T.copy(), u.T.copy(), DT).T.tobytes() == stepped.tobytes()
    for j, robot in enumerate(group.models):
        alone = integrators.list_stepper(robot, 'rk4')(x0[j].tolist(), u[j].tolist(), DT)
        alone[2] = models.wrap_angle(alone[2])
        assert stepped[j].tolist() == alone


def test_euler_and_a_callable_input_match_the_robots_alone():
    rng = np.random.default_rng(3)
    group = batch.Batch(varied_robots('diff_drive', VARIANTS['diff_drive'][2], rng))
    x0 = random_start(group, rng)

    def inputs(t, X):
        return np.column_stack([np.full(ROBOTS, 6.0 * math.sin(5.0 * t)), X[:, 3] * 2.0])
    _, X = group.simulate(x0, inputs, DT, 0.3, method='euler')
    for j, robot in enumerate(group.models):
        _, alone = integrators.simulate(
            robot, x0[j], lambda t, x: inputs(t, x[None, :].repeat(ROBOTS, 0))[0], DT, 0.3,
            method='euler')
        assert alone.tobytes() == X[:, j].tobytes()


def test_libm_helpers_give_math_s_doubles():
    rng = np.random.default_rng(7)
    edges = [TANH_ONE_FROM, 22.0]  # 22: fdlibm's own cut-off, from which it returns ±1 at once
    near = [np.nextafter(e, d) for e in edges for d in (0.0, math.inf)] + edges
    values = np.concatenate([rng.normal(0.0, s, 4000) for s in (1e-17, 1e-3, 1.0, 10.0, 40.0)]
                            + [np.array(near), -np.array(near),
                               np.array([0.0, -0.0, math.inf, -math.inf, 700.0, math.nan])])
    expected = np.array([math.tanh(v) for v in values])
    assert libm_tanh(values).tobytes() == expected.tobytes()
    out = np.empty(values.shape)
    assert libm_tanh(values, out) is out and out.tobytes() == expected.tobytes()
    # Every element on the ramp, and none: the paths without a mask, 2-D, into out and not.
    for part in (np.abs(values) < TANH_ONE_FROM, np.abs(values) >= TANH_ONE_FROM):
        rows = values[part][:400].reshape(2, -1)
        alone = np.array([math.tanh(v) for v in rows.ravel()]).reshape(rows.shape)
        assert libm_tanh(rows).tobytes() == alone.tobytes()
        assert libm_tanh(rows, np.empty(rows.shape)).tobytes() == alone.tobytes()
    other = rng.normal(0.0, 3.0, values.size)
    assert libm_map(math.atan2, values, other).tobytes() == np.array(
        [math.atan2(a, b) for a, b in zip(values, other)]).tobytes()


def test_batch_coulomb_gives_the_scalar_doubles_on_both_sides_of_its_thresholds():
    rng = np.random.default_rng(11)
    near = [np.nextafter(TANH_ONE_FROM, d) for d in (0.0, math.inf)] + [TANH_ONE_FROM]
    ratios = np.concatenate([rng.normal(0.0, s, 3000) for s in (1e-17, 1e-3, 1.0, 10.0, 30.0)]
                            + [np.array(near), -np.array(near), np.array([0.0, -0.0])])
    eps = rng.uniform(0.01, 0.1, ratios.size)
    level = np.where(rng.uniform(size=ratios.size) < 0.2, 0.0, rng.uniform(0.0, 1.0, ratios.size))
    speeds = ratios * eps
    friction = BatchCoulomb(level, eps)
    expected = np.array([coulomb(v, f, e) for v, f, e in zip(speeds, level, eps)])
    assert friction(speeds).tobytes() == expected.tobytes()
    out = np.empty(speeds.shape)
    assert friction(speeds, out) is out and out.tobytes() == expected.tobytes()
    # The saturated form, copysign(level, v), holds wherever saturated() would say so.
    reached = np.abs(speeds) >= friction.saturation_speed
    assert 0 < np.count_nonzero(reached) < reached.size
    assert np.copysign(level, speeds)[reached].tobytes() == expected[reached].tobytes()
    assert BatchCoulomb(level[reached], eps[reached]).saturated(speeds[reached])
    assert not friction.saturated(speeds)
    beyond = rng.uniform(TANH_ONE_FROM, 40.0, 100_000)  # libm's tanh is 1 there, not 1 - 2⁻⁵³
    assert all(math.tanh(x) == 1.0 for x in beyond.tolist())


@pytest.mark.parametrize('actuator, frictionless_robots', [
    ('torque', 0), ('torque', 2), ('dc_motor', 0), ('dc_motor', 3)])
def test_wheels_swept_through_the_tanh_ramp_keep_their_own_doubles(actuator,
                                                                     frictionless_robots):
    """
    Robots braked from speed through standstill into reverse: friction saturated, then on the
    tanh ramp, then saturated again, so the speculated saturated friction is found wrong and
    the step done again; each robot still follows its own doubles.
    """
    rng = np.random.default_rng(17)
    # A narrow ramp (eps 5 mrad/s): a braked wheel crosses it in a few steps, so a step that
    # speculated saturated friction has a wheel deep inside it.
    robots = varied_robots('diff_drive', {'actuator': actuator, 'coulomb_friction': 0.01,
                                          'rolling_resistance': 0.015,
                                          'friction_smoothing': 0.005}, rng)
    for j in range(frictionless_robots):
        robots[j] = models.create('diff_drive', actuator=actuator, coulomb_friction=0.0,
                                  rolling_resistance=0.0, mass=3.0 + j)
    group = batch.Batch(robots)
    x0 = group.default_states()
    x0[:, 3], x0[:, 4] = rng.uniform(0.3, 0.6, ROBOTS), rng.uniform(-0.5, 0.5, ROBOTS)
    brake = -0.3 if actuator == 'torque' else -4.0
    u = np.column_stack([np.full(ROBOTS, brake), rng.uniform(1.5, 2.0, ROBOTS) * brake])
    t, X = group.simulate(x0, u, DT, 0.6)
    entered = left = 0
    for j, robot in enumerate(group.models):
        _, alone = integrators.simulate(robot, x0[j], u[j], DT, 0.6)
        assert alone.tobytes() == X[:, j].tobytes(), f'robot {j} left its own doubles'
        if robot.params.coulomb_friction or robot.params.rolling_resistance:
            wheels = np.array([robot.wheel_speed_list(x) for x in alone.tolist()])
            ramp = (np.abs(wheels) < TANH_ONE_FROM * robot.params.friction_smoothing).any(1)
            entered += int(np.count_nonzero(~ramp[:-1] & ramp[1:]))
            left += int(np.count_nonzero(ramp[:-1] & ~ramp[1:]))
    assert entered and left, 'no wheel went from saturated friction onto the ramp and back'


def test_steps_of_changing_length_and_signed_zeros_keep_each_robot_s_doubles():
    """
    Steps of changing dt, and robots at rest with inputs and speeds of either zero sign.

    The batch step rescales its RK4 weights when dt changes; robots without Coulomb or
    rolling friction take friction level 0 in the batch, which must leave every double as
    it is, the signs of zeros too.
    """
    robots = [models.create('diff_drive', coulomb_friction=c, rolling_resistance=c,
                            viscous_friction=beta, mass=3.0 + j)
              for j, (c, beta) in enumerate([(0.0, 0.0), (0.0, 5e-3), (0.01, 0.0),
                                             (0.01, 5e-3), (0.0, 0.0), (0.0, 5e-3)])]
    group = batch.Batch(robots)
    x = group.default_states()
    x[:, 3] = [-0.0, 0.0, -0.0, 0.0, -0.0, 0.0]
    x[:, 4] = [0.0, -0.0, -0.0, 0.0, 0.0, -0.0]
    u = np.array([[-0.0, 0.0], [0.0, -0.0], [-0.0, -0.0], [0.0, 0.0], [-0.0, 0.3],
                  [0.2, -0.0]])
    dx = group.derivative(x.T.copy(), u.T.copy()).T
    assert dx.tobytes() == np.array([robot.f_list(x[j].tolist(), u[j].tolist())
                                     for j, robot in enumerate(robots)]).tobytes()
    assert (np.signbit(dx) & (dx == 0.0)).any(), 'no negative zero to compare'
    steppers = [integrators.list_stepper(robot, 'rk4') for robot in robots]
    alone = [row.tolist() for row in x]
    for dt in (1e-3, 1e-3, 2.5e-4, 1e-3, 3e-3, 3e-3):
        x = group.step(x, u, dt)
        for j, stepper in enumerate(steppers):
            alone[j] = stepper(alone[j], u[j].tolist(), dt)
            alone[j][2] = models.wrap_angle(alone[j][2])
        assert x.tobytes() == np.array(alone).tobytes()


def test_batch_derivative_is_each_robot_s_f_list():
    rng = np.random.default_rng(19)
    group = batch.Batch(varied_robots('diff_drive', VARIANTS['diff_drive'][2], rng))
    x0, u = random_start(group, rng), random_inputs(group, rng)
    x0[:2, 3:5] = rng.normal(0.0, 1e-3, (2, 2))  # two robots with wheels on the tanh ramp
    dx = group.derivative(x0.T.copy(), u.T.copy())
    for j, robot in enumerate(group.models):
        assert dx[:, j].tolist() == robot.f_list(x0[j].tolist(), u[j].tolist())


@pytest.mark.parametrize('field, values, message', [
    ('X', np.zeros((3, 7)), r'X has shape \(3, 7\); expected \(2, 7\)'),
    ('X', np.zeros((2, 5)), r'X has shape \(2, 5\); expected \(2, 7\)'),
    ('U', np.zeros((2, 3)), r'U has shape \(2, 3\); expected \(2, 2\)'),
    ('U', np.array([[0.0, 0.0], [math.nan, 0.0]]), r'U\[1, 0\] \(tau_left of robot 1\) = '
                                                   r'nan: not a finite number'),
    ('X', np.array([[0.0] * 7, [0.0] * 4 + [math.inf] + [0.0] * 2]),
     r'X\[1, 4\] \(omega of robot 1\) = inf'),
])
def test_bad_states_and_inputs_are_refused_naming_the_field(field, values, message):
    group = batch.Batch([models.create('diff_drive'), models.create('diff_drive', mass=5.0)])
    arguments = {'X': group.default_states(), 'U': np.zeros((2, 2))}
    arguments[field] = values
    with pytest.raises(ValueError, match=message):
        group.step(arguments['X'], arguments['U'], DT)


def test_bad_batches_and_steps_are_refused():
    diff = models.create('diff_drive')
    with pytest.raises(ValueError, match='empty'):
        batch.Batch([])
    with pytest.raises(ValueError, match=r"models\[1\].kind = 'unicycle'"):
        batch.Batch([diff, models.create('unicycle')])
    with pytest.raises(ValueError, match=r'models\[1\]: states .* differ'):
        batch.Batch([diff, models.create('diff_drive', actuator='dc_motor')])
    with pytest.raises(ValueError, match='armature_inductance'):
        batch.Batch([models.create('diff_drive', actuator='dc_motor',
                                   motor={'armature_inductance': 1e-3})])
    group = batch.Batch([diff])
    with pytest.raises(ValueError, match='dt = 0.0'):
        group.step(group.default_states(), np.zeros((1, 2)), 0.0)
    with pytest.raises(ValueError, match='method'):
        group.simulate(group.default_states(), np.zeros((1, 2)), DT, 1.0, method='rk45')
    with pytest.raises(ValueError, match='t_end'):
        group.simulate(group.default_states(), np.zeros((1, 2)), DT, -1.0)
