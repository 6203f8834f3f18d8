#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Model benchmark: the library's RK4 against a hand-written one, every robot file.

    scripts/bench.sh benchmarks/bench_models.py [--steps 20000 --repeats 9]

Per robot file: µs per step of a hand-written plain-Python RK4 of the same equations and
parameters (straight-line float code, local variables, ``math``; below, one function per
kind), of ``integrators.simulate`` and of ``Simulation.step`` (odometry every 10 steps), and
the speed ratios hand / library (1.0: as fast as hand-written code; the median over the
repeats of each repeat's ratio, its three measured back to back). Each hand-written RK4 is
first checked against ``integrators.simulate`` (2000 steps, ~1e-12 relative), so that the
comparison is of the same arithmetic.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Any, Callable

import numpy as np

from mr_dynamics import config, integrators
from mr_dynamics.simulation import Simulation

ROBOTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                      'robots')
DT = 1e-3
PI, TURN = math.pi, 2.0 * math.pi
Run = Callable[[list[float], list[float], float, int], list[float]]


def _sat(value: float, limit: float) -> float:
    return limit if value > limit else -limit if value < -limit else value


# --- hand-written RK4s, one per kind ---------------------------------------------------------
def hand_diff_drive(model: Any) -> Run:
    """Differential drive, torque or quasi-static DC motor actuator."""
    p = model.params
    r, a, mb = p.wheel_radius, 0.5 * p.wheel_separation, p.mass * p.cog_offset
    mass, inertia = model.effective_mass, model.effective_inertia
    beta, eps = p.viscous_friction, p.friction_smoothing
    stick = p.coulomb_friction + r * p.rolling_resistance * p.mass * 9.81 / 2.0
    dc, m = p.actuator == 'dc_motor', p.motor
    lim = m.voltage_limit if dc else p.torque.effort_limit
    emf, kt, damp = m.back_emf_constant * m.gear_ratio, m.gear_ratio * m.torque_constant, \
        m.gear_ratio ** 2 * m.viscous_damping
    eta, res, cos, sin, tanh = m.gear_efficiency, m.armature_resistance, math.cos, math.sin, \
        math.tanh

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, v, w, ql, qr = x
        ul, ur = _sat(u[0], lim), _sat(u[1], lim)

        def f(th: float, v: float, w: float) -> tuple[float, ...]:
            wl, wr = (v - a * w) / r, (v + a * w) / r
            if dc:
                il, ir = (ul - emf * wl) / res, (ur - emf * wr) / res
                tl = (eta if il * wl >= 0.0 else 1.0 / eta) * kt * il - damp * wl
                tr = (eta if ir * wr >= 0.0 else 1.0 / eta) * kt * ir - damp * wr
            else:
                tl, tr = ul, ur
            nl = tl - beta * wl - stick * tanh(wl / eps)
            nr = tr - beta * wr - stick * tanh(wr / eps)
            return (v * cos(th), v * sin(th), w, ((nl + nr) / r + mb * w * w) / mass,
                    (a * (nr - nl) / r - mb * v * w) / inertia, wl, wr)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, v, w)
            k2 = f(th + h * k1[2], v + h * k1[3], w + h * k1[4])
            k3 = f(th + h * k2[2], v + h * k2[3], w + h * k2[4])
            k4 = f(th + dt * k3[2], v + dt * k3[3], w + dt * k3[4])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            v += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            w += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            ql += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            qr += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            th = (th + PI) % TURN - PI
        return [px, py, th, v, w, ql, qr]
    return run


def hand_diff_drive_slip(model: Any) -> Run:
    """Differential drive with slipping tyres (torque actuator)."""
    p = model.params
    m, b, a, r, iz = p.mass, p.cog_offset, 0.5 * p.wheel_separation, p.wheel_radius, p.inertia
    load = 0.5 * (m * 9.81 - m * 9.81 * p.cog_offset / p.caster_offset)
    limit, kx, ky = p.friction_coefficient * load, p.longitudinal_stiffness * load, \
        -p.cornering_stiffness * load
    eps, roll, sm = p.slip_velocity_floor, p.rolling_resistance * m * 9.81, p.friction_smoothing
    i0, beta, lim = p.wheel_inertia + p.torque.reflected_inertia, p.viscous_friction, \
        p.torque.effort_limit
    cos, sin, tanh, atan2, hypot = math.cos, math.sin, math.tanh, math.atan2, math.hypot

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, vx, vy, w, sl, sr, ql, qr = x
        tl, tr = _sat(u[0], lim), _sat(u[1], lim)

        def f(th: float, vx: float, vy: float, w: float, sl: float, sr: float
              ) -> tuple[float, ...]:
            cl, cr, rl, rr = vx - a * w, vx + a * w, r * sl, r * sr
            fxl = kx * (rl - cl) / max(abs(rl), abs(cl), eps)
            fyl = ky * atan2(vy, max(abs(cl), eps))
            fxr = kx * (rr - cr) / max(abs(rr), abs(cr), eps)
            fyr = ky * atan2(vy, max(abs(cr), eps))
            tot = hypot(fxl, fyl)
            if tot > limit:
                fxl, fyl = fxl * limit / tot, fyl * limit / tot
            tot = hypot(fxr, fyr)
            if tot > limit:
                fxr, fyr = fxr * limit / tot, fyr * limit / tot
            lat = fyl + fyr
            wd = (a * (fxr - fxl) - b * lat) / iz
            c, s = cos(th), sin(th)
            return (vx * c - vy * s, vx * s + vy * c, w,
                    (fxl + fxr - roll * tanh(vx / sm)) / m + (vy + b * w) * w,
                    lat / m - vx * w - b * wd, wd, (tl - beta * sl - r * fxl) / i0,
                    (tr - beta * sr - r * fxr) / i0, sl, sr)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, vx, vy, w, sl, sr)
            k2 = f(th + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5],
                   sl + h * k1[6], sr + h * k1[7])
            k3 = f(th + h * k2[2], vx + h * k2[3], vy + h * k2[4], w + h * k2[5],
                   sl + h * k2[6], sr + h * k2[7])
            k4 = f(th + dt * k3[2], vx + dt * k3[3], vy + dt * k3[4], w + dt * k3[5],
                   sl + dt * k3[6], sr + dt * k3[7])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            vx += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            vy += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            w += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            sl += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            sr += s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            ql += s * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            qr += s * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
            th = (th + PI) % TURN - PI
        return [px, py, th, vx, vy, w, sl, sr, ql, qr]
    return run


def hand_car_like(model: Any) -> Run:
    """Rear-drive front-steer bicycle, dynamic and kinematic blended (torque actuator)."""
    p = model.params
    m, iz, big_l, b, r = p.mass, p.inertia, p.wheelbase, p.cog_offset, p.wheel_radius
    d = big_l - b
    lim_f, lim_r = p.friction_coefficient * m * 9.81 * b / big_l, \
        p.friction_coefficient * m * 9.81 * d / big_l
    cf, cr, roll, sm = p.front_cornering_stiffness, p.rear_cornering_stiffness, \
        p.rolling_resistance * m * 9.81, p.friction_smoothing
    ks, ts, smax, lo, span = p.steering_gain, p.steering_time_constant, p.max_steering_angle, \
        p.blend_speed_low, p.blend_speed_high - p.blend_speed_low
    m_eff = m + (p.wheel_inertia + p.torque.reflected_inertia) / r ** 2
    ratio, lim = (iz + m * b * b) / big_l ** 2, p.torque.effort_limit
    cos, sin, tan, tanh, atan2 = math.cos, math.sin, math.tan, math.tanh, math.atan2

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, vx, vy, w, st, q = x
        tau, target = _sat(u[0], lim), _sat(ks * u[1], smax)

        def f(th: float, vx: float, vy: float, w: float, st: float) -> tuple[float, ...]:
            st_dot = (target - st) / ts
            drive = tau / r - roll * tanh(vx / sm)
            g = min(max((abs(vx) - lo) / span, 0.0), 1.0)
            blend = g * g * (3.0 - 2.0 * g)
            dyn = kin = (0.0, 0.0, 0.0)
            if blend > 0.0:
                fl = vy + big_l * w
                cs, ss = cos(st), sin(st)
                yf = _sat(cf * -atan2(-vx * ss + fl * cs, abs(vx * cs + fl * ss)), lim_f)
                yr = _sat(cr * -atan2(vy, abs(vx)), lim_r)
                wd = (d * yf * cos(st) - b * yr) / iz
                dyn = ((drive - yf * sin(st) + m * (vy + b * w) * w) / m_eff,
                       (yr + yf * cos(st)) / m - vx * w - b * wd, wd)
            if blend < 1.0:
                tn, c2 = tan(st), cos(st) ** 2
                vd = (drive * c2 - ratio * vx * st_dot * tn) / (m_eff * c2 + ratio * (1.0 - c2))
                kin = (vd, -vy / 0.02, (vd * tn + vx * st_dot / c2) / big_l
                       + (vx * tn / big_l - w) / 0.02)
            rest, c, s = 1.0 - blend, cos(th), sin(th)
            return (vx * c - vy * s, vx * s + vy * c, w, blend * dyn[0] + rest * kin[0],
                    blend * dyn[1] + rest * kin[1], blend * dyn[2] + rest * kin[2], st_dot,
                    vx / r)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, vx, vy, w, st)
            k2 = f(th + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5],
                   st + h * k1[6])
            k3 = f(th + h * k2[2], vx + h * k2[3], vy + h * k2[4], w + h * k2[5],
                   st + h * k2[6])
            k4 = f(th + dt * k3[2], vx + dt * k3[3], vy + dt * k3[4], w + dt * k3[5],
                   st + dt * k3[6])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            vx += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            vy += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            w += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            st += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            q += s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            th = (th + PI) % TURN - PI
        return [px, py, th, vx, vy, w, st, q]
    return run


def hand_first_order(model: Any) -> Run:
    """First-order (v, ω) velocity model."""
    p = model.params
    r, a = p.wheel_radius, 0.5 * p.wheel_separation
    kv, tv, kw, tw = p.linear_gain, p.linear_time_constant, p.angular_gain, \
        p.angular_time_constant
    cos, sin = math.cos, math.sin

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, v, w, ql, qr = x
        uv, uw = _sat(u[0], p.linear_command_limit), _sat(u[1], p.angular_command_limit)

        def f(th: float, v: float, w: float) -> tuple[float, ...]:
            return (v * cos(th), v * sin(th), w, (kv * uv - v) / tv, (kw * uw - w) / tw,
                    (v - a * w) / r, (v + a * w) / r)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, v, w)
            k2 = f(th + h * k1[2], v + h * k1[3], w + h * k1[4])
            k3 = f(th + h * k2[2], v + h * k2[3], w + h * k2[4])
            k4 = f(th + dt * k3[2], v + dt * k3[3], w + dt * k3[4])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            v += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            w += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            ql += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            qr += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            th = (th + PI) % TURN - PI
        return [px, py, th, v, w, ql, qr]
    return run


def hand_unicycle(model: Any) -> Run:
    """Kinematic unicycle."""
    p = model.params
    r, a, cos, sin = p.wheel_radius, 0.5 * p.wheel_separation, math.cos, math.sin

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, ql, qr = x
        v, w = _sat(u[0], p.max_linear_velocity), _sat(u[1], p.max_angular_velocity)
        wl, wr = (v - a * w) / r, (v + a * w) / r
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            c1, s1 = v * cos(th), v * sin(th)
            c2, s2 = v * cos(th + h * w), v * sin(th + h * w)
            c3, s3 = v * cos(th + h * w), v * sin(th + h * w)
            c4, s4 = v * cos(th + dt * w), v * sin(th + dt * w)
            px += s * (c1 + 2.0 * (c2 + c3) + c4)
            py += s * (s1 + 2.0 * (s2 + s3) + s4)
            th += s * (w + 2.0 * (w + w) + w)
            ql += s * (wl + 2.0 * (wl + wl) + wl)
            qr += s * (wr + 2.0 * (wr + wr) + wr)
            th = (th + PI) % TURN - PI
        return [px, py, th, ql, qr]
    return run


def _holonomic_constants(model: Any) -> tuple[list[float], list[float], tuple[float, ...]]:
    """Omni or mecanum base: J and (M + I_0 JᵀJ)⁻¹ flattened, and (β, m, D_x, D_y, D_ω, τ_max)."""
    p = model.params
    return (sum(model.J.tolist(), []), sum(np.linalg.inv(model.mass_matrix).tolist(), []),
            (p.viscous_friction, p.mass, p.friction_x, p.friction_y, p.friction_yaw,
             p.torque.effort_limit))


def hand_omni3(model: Any) -> Run:
    """Three omni wheels: ω_w = J ν, (M + I_0 JᵀJ) ν̇ = Jᵀ(τ - β ω_w) - D ν + Coriolis."""
    jac, m_inv, (beta, m, fx, fy, fw, lim) = _holonomic_constants(model)
    a0, b0, c0, a1, b1, c1, a2, b2, c2 = jac
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = m_inv
    cos, sin = math.cos, math.sin

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, vx, vy, w, q0, q1, q2 = x
        t0, t1, t2 = _sat(u[0], lim), _sat(u[1], lim), _sat(u[2], lim)

        def f(th: float, vx: float, vy: float, w: float) -> tuple[float, ...]:
            w0, w1, w2 = a0 * vx + b0 * vy + c0 * w, a1 * vx + b1 * vy + c1 * w, \
                a2 * vx + b2 * vy + c2 * w
            n0, n1, n2 = t0 - beta * w0, t1 - beta * w1, t2 - beta * w2
            f0 = a0 * n0 + a1 * n1 + a2 * n2 + m * w * vy - fx * vx
            f1 = b0 * n0 + b1 * n1 + b2 * n2 - m * w * vx - fy * vy
            f2 = c0 * n0 + c1 * n1 + c2 * n2 - fw * w
            c, s = cos(th), sin(th)
            return (vx * c - vy * s, vx * s + vy * c, w, i00 * f0 + i01 * f1 + i02 * f2,
                    i10 * f0 + i11 * f1 + i12 * f2, i20 * f0 + i21 * f1 + i22 * f2, w0, w1, w2)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, vx, vy, w)
            k2 = f(th + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5])
            k3 = f(th + h * k2[2], vx + h * k2[3], vy + h * k2[4], w + h * k2[5])
            k4 = f(th + dt * k3[2], vx + dt * k3[3], vy + dt * k3[4], w + dt * k3[5])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            vx += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            vy += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            w += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            q0 += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            q1 += s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            q2 += s * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            th = (th + PI) % TURN - PI
        return [px, py, th, vx, vy, w, q0, q1, q2]
    return run


def hand_mecanum4(model: Any) -> Run:
    """Four mecanum wheels: the equations of :func:`hand_omni3` with a fourth wheel."""
    jac, m_inv, (beta, m, fx, fy, fw, lim) = _holonomic_constants(model)
    a0, b0, c0, a1, b1, c1, a2, b2, c2, a3, b3, c3 = jac
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = m_inv
    cos, sin = math.cos, math.sin

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, th, vx, vy, w, q0, q1, q2, q3 = x
        t0, t1, t2, t3 = _sat(u[0], lim), _sat(u[1], lim), _sat(u[2], lim), _sat(u[3], lim)

        def f(th: float, vx: float, vy: float, w: float) -> tuple[float, ...]:
            w0, w1, w2, w3 = a0 * vx + b0 * vy + c0 * w, a1 * vx + b1 * vy + c1 * w, \
                a2 * vx + b2 * vy + c2 * w, a3 * vx + b3 * vy + c3 * w
            n0, n1, n2, n3 = t0 - beta * w0, t1 - beta * w1, t2 - beta * w2, t3 - beta * w3
            f0 = a0 * n0 + a1 * n1 + a2 * n2 + a3 * n3 + m * w * vy - fx * vx
            f1 = b0 * n0 + b1 * n1 + b2 * n2 + b3 * n3 - m * w * vx - fy * vy
            f2 = c0 * n0 + c1 * n1 + c2 * n2 + c3 * n3 - fw * w
            c, s = cos(th), sin(th)
            return (vx * c - vy * s, vx * s + vy * c, w, i00 * f0 + i01 * f1 + i02 * f2,
                    i10 * f0 + i11 * f1 + i12 * f2, i20 * f0 + i21 * f1 + i22 * f2, w0, w1, w2,
                    w3)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(th, vx, vy, w)
            k2 = f(th + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5])
            k3 = f(th + h * k2[2], vx + h * k2[3], vy + h * k2[4], w + h * k2[5])
            k4 = f(th + dt * k3[2], vx + dt * k3[3], vy + dt * k3[4], w + dt * k3[5])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            th += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            vx += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            vy += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            w += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            q0 += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            q1 += s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            q2 += s * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            q3 += s * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
            th = (th + PI) % TURN - PI
        return [px, py, th, vx, vy, w, q0, q1, q2, q3]
    return run


def hand_one_wheel(model: Any) -> Run:
    """Rolling disk, carrier and reaction wheel (Kane's equations, reference §9)."""
    p = model.params
    big_r, g = p.wheel_radius, 9.81
    mt = p.wheel_mass + p.carrier_mass + p.rotor_mass
    i_d, j_d, i_cx, i_cy, i_cz = p.wheel_diametral_inertia, p.wheel_axial_inertia, \
        p.carrier_roll_inertia, p.carrier_pitch_inertia, p.carrier_yaw_inertia
    j_w, i_w = p.rotor_inertia, p.rotor_transverse_inertia
    m11, m22 = i_d + i_cx + j_w + mt * big_r ** 2, j_d + mt * big_r ** 2
    det = m11 * j_w - j_w * j_w
    sin, cos, tan = math.sin, math.cos, math.tan

    def run(x: list[float], u: list[float], dt: float, steps: int) -> list[float]:
        px, py, yaw, lean, spin, rot, yr, lr, sr, rr = x
        td, tw = _sat(u[0], p.drive_torque_limit), _sat(u[1], p.reaction_torque_limit)

        def f(yaw: float, lean: float, yr: float, lr: float, sr: float, rr: float
              ) -> tuple[float, ...]:
            sl, cl, tl = sin(lean), cos(lean), tan(lean)
            u1, u2, u3 = lr, sr + yr * sl, yr * cl
            f1 = ((i_cy - i_d - i_cz) * tl * u3 * u3 + mt * big_r * g * sl
                  + (j_d + mt * big_r ** 2) * u2 * u3)
            f2 = td - mt * big_r ** 2 * u1 * u3
            f3 = ((i_d + i_cz - i_cy) * tl * u1 * u3 - (i_cy + i_w) * u1 * u3 * sl / cl ** 3
                  - j_d * u2 * u1 - tl * td)
            u1d = (f1 * j_w - tw * j_w) / det
            u2d = f2 / m22
            u3d = f3 / (i_d + i_cz + i_w + (i_cy + i_w) * tl * tl)
            u4d = -(f1 * j_w - tw * m11) / det
            yd = (u3d + u3 * sl * lr / cl) / cl
            speed = big_r * sr
            return (speed * cos(yaw), speed * sin(yaw), yr, lr, sr, rr, yd, u1d,
                    u2d - yd * sl - yr * cl * lr, u4d)
        h, s = 0.5 * dt, dt / 6.0
        for _ in range(steps):
            k1 = f(yaw, lean, yr, lr, sr, rr)
            k2 = f(yaw + h * k1[2], lean + h * k1[3], yr + h * k1[6], lr + h * k1[7],
                   sr + h * k1[8], rr + h * k1[9])
            k3 = f(yaw + h * k2[2], lean + h * k2[3], yr + h * k2[6], lr + h * k2[7],
                   sr + h * k2[8], rr + h * k2[9])
            k4 = f(yaw + dt * k3[2], lean + dt * k3[3], yr + dt * k3[6], lr + dt * k3[7],
                   sr + dt * k3[8], rr + dt * k3[9])
            px += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            py += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            yaw += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            lean += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            spin += s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            rot += s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            yr += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            lr += s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            sr += s * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            rr += s * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
            yaw = (yaw + PI) % TURN - PI
        return [px, py, yaw, lean, spin, rot, yr, lr, sr, rr]
    return run


HAND_WRITTEN: dict[str, Callable[[Any], Run]] = {
    'diff_drive': hand_diff_drive, 'diff_drive_slip': hand_diff_drive_slip,
    'car_like': hand_car_like, 'first_order': hand_first_order, 'unicycle': hand_unicycle,
    'omni3': hand_omni3, 'mecanum4': hand_mecanum4, 'one_wheel': hand_one_wheel}


# --- measurement -----------------------------------------------------------------------------
def check(run: Run, model: Any, x0: np.ndarray, u: np.ndarray, name: str) -> float:
    """Relative gap of the hand-written RK4 to ``integrators.simulate`` after 2000 steps."""
    expected = integrators.simulate(model, x0, u, DT, 2000 * DT)[1][-1]
    got = np.array(run(x0.tolist(), u.tolist(), DT, 2000))
    gap = float(np.max(np.abs(got - expected) / np.maximum(np.abs(expected), 1.0)))
    assert gap < 1e-9, f'{name}: the hand-written RK4 is off by {gap:.3g} (relative)'
    return gap


def per_step_us(action: Callable[[], object], steps: int) -> float:
    """Wall time of ``action`` per step [µs]."""
    start = time.perf_counter()
    action()
    return (time.perf_counter() - start) / steps * 1e6


def sim_steps(model: Any, joints: Any, x0: np.ndarray, u: np.ndarray, steps: int
              ) -> Callable[[], object]:
    """Steps of a :class:`Simulation` holding ``u`` (odometry every 10 steps)."""
    sim = Simulation(model, joints, DT, command_timeout=1e9, odometry_every=10)
    sim.x = x0
    sim.hold(u)

    def run() -> None:
        step = sim.step
        for _ in range(steps):
            step()
    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=9)
    args = parser.parse_args()
    steps = args.steps
    print(f'model benchmark on {os.cpu_count()} cores: dt = 1 ms RK4, {args.repeats} repeats of '
          f'{steps} steps; times: medians, ratios: medians of the repeats\' ratios (the machine '
          'may be shared: figures are noisy)')
    print('| robot file | states | µs/step hand-written | µs/step simulate | '
          'µs/step Simulation.step | simulate / hand | Simulation.step / hand |')
    print('|---|---|---|---|---|---|---|')
    for name in sorted(f for f in os.listdir(ROBOTS) if f.endswith('.yaml')):
        model, joints = config.load_robot(os.path.join(ROBOTS, name))
        # A robot that must be balanced rolls unforced, self-stable at 2 m/s; the others drive.
        u = np.zeros(len(model.input_names)) if model.balancing else \
            np.full(len(model.input_names), 0.05)
        x0 = model.moving_state((2.0, 0.0, 0.0)) if model.balancing else model.default_state()
        hand = HAND_WRITTEN[model.kind](model)
        check(hand, model, x0, u, name)
        times: dict[str, list[float]] = {'hand': [], 'simulate': [], 'step': []}
        for _ in range(args.repeats):  # the three back to back: a repeat's ratios are paired
            times['hand'].append(per_step_us(
                lambda: hand(x0.tolist(), u.tolist(), DT, steps), steps))
            times['simulate'].append(per_step_us(
                lambda: integrators.simulate(model, x0, u, DT, steps * DT), steps))
            times['step'].append(per_step_us(sim_steps(model, joints, x0, u, steps), steps))
        hand_us, sim_us, step_us = (statistics.median(times[k])
                                    for k in ('hand', 'simulate', 'step'))
        print(f'| {name} | {len(model.state_names)} | {hand_us:.2f} | {sim_us:.2f} | '
              f'{step_us:.2f} | {paired_ratio(times, "simulate"):.2f} | '
              f'{paired_ratio(times, "step"):.2f} |')


def paired_ratio(times: dict[str, list[float]], library: str) -> float:
    """
    Median over the repeats of hand / library, each of one repeat (measured back to back).

    A machine that slows for a while slows both sides of a pair alike, so this is steadier
    than the ratio of the medians when another process takes the core now and then.
    """
    return statistics.median(h / t for h, t in zip(times['hand'], times[library]))


if __name__ == '__main__':
    main()
