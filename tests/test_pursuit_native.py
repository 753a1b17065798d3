"""The Rust pursuit (``planning::pursuit`` through ``Track.native``) against the Python one,
bit for bit: random states around hand-made tracks (every regime of the speed law), every
state of real expert episodes, and the field expert's act against its Python original."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

import scppl.expert.pursuit as pursuit
from scppl.errors import ConfigError
from scppl.expert.pursuit import (
    PursuitConfig,
    Track,
    native_act,
    project,
    project_native,
    pursuit_action,
    pursuit_action_native,
)
from scppl.types import RobotState
from test_expert import state_at

CFG = PursuitConfig()


def _limit64(v, w, v_meas, w_meas, cfg):
    """``pursuit._limit`` without the float32 rounding, to compare the float64 results."""
    v = min(max(v, v_meas - cfg.dv_max), max(v_meas, 0.0) + cfg.dv_max)
    w = min(max(w, w_meas - cfg.dw_max), w_meas + cfg.dw_max)
    w = min(max(w, -cfg.omega_max), cfg.omega_max)
    v = min(max(v, float(pursuit.ACTION_LOW[0])), float(pursuit.ACTION_HIGH[0]))
    w = min(max(w, float(pursuit.ACTION_LOW[1])), float(pursuit.ACTION_HIGH[1]))
    return np.array([v, w], dtype=np.float64)


def python64(track, state, cfg, s_p=None):
    """Python's ``pursuit_action`` in float64 (its ``_limit`` swapped for ``_limit64``)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pursuit, "_limit", _limit64)
        out = pursuit_action(track, state, cfg, s_p)
    return np.asarray(out, dtype=np.float64)


def native64(track, state, cfg, s_p=None):
    return np.array(native_act(track, state, cfg, s_p))


def state(x, y, yaw, v=0.0, w=0.0, roll=0.0, pitch=0.0, wp=0) -> RobotState:
    return state_at(x, y, yaw, wp=wp, v=v, w=w, z=0.3, roll=roll, pitch=pitch)


def tracks() -> dict[str, Track]:
    rng = np.random.default_rng(7)
    out = {}
    xs = np.linspace(0.0, 12.0, 25)
    line = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
    out["straight"] = Track.build(line, np.array([24]), np.zeros(25), CFG)
    th = np.linspace(0.0, 1.5 * np.pi, 60)
    arc = np.column_stack([4 * np.cos(th), 4 * np.sin(th), 0.3 * np.sin(3 * th)])
    out["curved"] = Track.build(arc, np.array([59]), rng.uniform(0, 1.2, 60), CFG)
    # three legs of a zigzag over bumpy ground, a repeated vertex (zero-length segment) in it
    pts = np.array([[0, 0], [3, 1], [3, 1], [5, 4], [2, 6], [0, 5], [-2, 8], [1, 10.0]])
    zig = np.vstack([np.linspace(pts[i], pts[i + 1], 6)[:-1] for i in range(len(pts) - 1)])
    zig = np.vstack([zig, pts[-1]])
    z = 0.4 * np.sin(np.arange(len(zig)) * 0.7)
    out["legs"] = Track.build(
        np.column_stack([zig, z]),
        np.array([10, 20, len(zig) - 1]),
        rng.uniform(0, 1, len(zig)),
        CFG,
    )
    return out


def random_states(track: Track, rng: np.random.Generator, n: int) -> list[RobotState]:
    n_legs = len(track.leg_ends)
    out = []
    for _ in range(n):
        i = rng.integers(len(track.s))
        spread = rng.choice([0.05, 0.5, 3.0])
        x, y = track.xy[i] + rng.normal(0.0, spread, 2)
        out.append(
            state(
                x,
                y,
                rng.uniform(-np.pi, np.pi),
                v=rng.uniform(-0.6, 2.0),
                w=rng.uniform(-2.0, 2.0),
                roll=rng.normal(0, 0.3) * rng.integers(2),
                pitch=rng.normal(0, 0.3) * rng.integers(2),
                wp=int(rng.integers(-1, n_legs + 1))
                if rng.random() < 0.1
                else int(rng.integers(n_legs)),
            )
        )
    return out


@pytest.mark.parametrize("name", ["straight", "curved", "legs"])
def test_random_states_agree_bit_for_bit(name):
    track = tracks()[name]
    rng = np.random.default_rng({"straight": 1, "curved": 2, "legs": 3}[name])
    regimes = {"turn": 0, "goal": 0, "rate": 0, "cruise": 0}
    s_end_last = track.s[track.leg_ends[-1]]
    for st in random_states(track, rng, 3000):
        m = st.waypoint_index
        s_p = None
        if 0 <= m < len(track.leg_ends):
            py = project(track, m, st.position[:2])
            assert project_native(track, m, st.position[:2]) == py
            if rng.random() < 0.5:
                s_p = py[0]
        a, b = python64(track, st, CFG, s_p), native64(track, st, CFG, s_p)
        assert np.array_equal(a, b), (st, a, b)
        f32 = pursuit_action(track, st, CFG, s_p)
        assert f32.dtype == np.float32
        assert np.array_equal(f32, pursuit_action_native(track, st, CFG, s_p))
        # which regimes the states reach
        v_meas, w_meas = st.lin_vel_body[0], st.ang_vel_body[2]
        if a[0] == 0.0 and a[1] != 0.0 and max(v_meas, 0.0) <= CFG.dv_max:
            regimes["turn"] += 1
        if m == len(track.leg_ends) - 1 and s_p is not None and s_end_last - s_p < 1.0:
            regimes["goal"] += 1
        if np.isclose(abs(a[1] - w_meas), CFG.dw_max) or np.isclose(abs(a[0] - v_meas), CFG.dv_max):
            regimes["rate"] += 1
        if a[0] == CFG.v_max:
            regimes["cruise"] += 1
    assert regimes["turn"] > 100 and regimes["rate"] > 300, regimes
    assert regimes["goal"] > 20, regimes


def test_goal_decel_and_terrain_terms_agree():
    # near the end of the last leg, facing the goal, at speed: the goal deceleration binds
    rng = np.random.default_rng(3)
    for name, track in tracks().items():
        m = len(track.leg_ends) - 1
        lo, hi = track.leg_starts[m], track.leg_ends[m]
        for _ in range(500):
            i = rng.integers(lo, hi)
            t = rng.random()
            p = track.xy[i] + t * track.seg[i] + rng.normal(0, 0.05, 2)
            yaw = math.atan2(*track.seg[i][::-1]) + rng.normal(0, 0.2)
            st = state(*p, yaw, v=rng.uniform(0.5, 1.5), w=rng.normal(0, 0.3), wp=m)
            assert np.array_equal(python64(track, st, CFG), native64(track, st, CFG)), name


def test_other_configs_agree():
    track = tracks()["legs"]
    rng = np.random.default_rng(11)
    for k in range(5):
        cfg = dataclasses.replace(
            CFG,
            v_max=float(rng.uniform(0.8, 2.0)),
            lookahead_time=float(rng.uniform(0.0, 1.0)),
            turn_in_place_deg=float(rng.uniform(30, 120)),
            dv_max=float(rng.uniform(0.1, 2.0)),
            dw_max=float(rng.uniform(0.1, 2.0)),
            crest_ref_deg=float(rng.uniform(5, 30)),
        )
        for st in random_states(track, rng, 400):
            assert np.array_equal(python64(track, st, cfg), native64(track, st, cfg)), k


def test_the_twin_is_built_once_per_config_and_does_not_pickle():
    track = tracks()["straight"]
    twin = track.native(CFG)
    assert track.native(CFG) is twin
    assert track.native(PursuitConfig()) is twin  # an equal config
    other = dataclasses.replace(CFG, v_max=1.0)
    assert track.native(other) is not twin
    assert len(twin) == len(track.s) and twin.n_legs == 1
    back = pickle.loads(pickle.dumps(track))
    assert "_native_twin" not in back.__dict__
    assert np.array_equal(back.xy, track.xy)
    st = state(1.0, 0.2, 0.1, v=0.5)
    assert np.array_equal(pursuit_action_native(back, st, CFG), pursuit_action(track, st, CFG))


def test_bad_input_raises_config_error_not_a_panic():
    track = tracks()["straight"]
    twin = track.native(CFG)
    with pytest.raises(ConfigError):
        twin.project(1, 0.0, 0.0)
    with pytest.raises(ConfigError):
        twin.project(-1, 0.0, 0.0)
    with pytest.raises(ConfigError):
        twin.aim(5, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert twin.act(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3) == (0.0, 0.0)
    assert twin.act(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1) == (0.0, 0.0)
    bad = [
        dataclasses.replace(track, s=track.s[:-1]),
        dataclasses.replace(track, leg_ends=np.array([99])),
        dataclasses.replace(track, leg_starts=np.array([-1])),
        dataclasses.replace(track, kappa=np.where(track.kappa == 0, np.nan, 0.0)),
        dataclasses.replace(track, s=track.s[::-1].copy()),
        dataclasses.replace(track, seg_len2=np.zeros_like(track.seg_len2)),
        dataclasses.replace(track, xy=track.xy[:, :1].copy()),
    ]
    for t in bad:
        with pytest.raises(ConfigError):
            t.native(CFG)
    for cfg in (
        dataclasses.replace(CFG, v_max=float("nan")),
        dataclasses.replace(CFG, max_lateral_accel=-1.0),
        dataclasses.replace(CFG, tilt_ref_deg=0.0),
    ):
        with pytest.raises(ConfigError):
            track.native(cfg)
    # NaN states reach no panic either, and agree with Python's NaN handling
    st = state(float("nan"), 0.0, 0.0, v=0.5)
    a, b = python64(track, st, CFG), native64(track, st, CFG)
    assert np.array_equal(a, b, equal_nan=True)


# -- real episodes ------------------------------------------------------------------------


def episode(kind: str, steps: int = 300):
    from scppl.heldout import validation_routes
    from scppl.rollout import Backend

    route = validation_routes()[0]
    backend = Backend(expert=kind)
    env = backend.make_env(route)
    env.reset(seed=route.route_seed)
    expert = backend.make_expert(env)
    u = env.unwrapped
    states = []
    for _ in range(steps):
        s = u.state()
        states.append(s)
        _, _, term, trunc, _ = env.step(expert.act(s))
        if term or trunc:
            break
    return expert, states


def test_every_state_of_a_path_expert_episode_agrees():
    expert, states = episode("path")
    track, cfg = expert._track, expert.config.pursuit
    assert len(states) == 300
    for st in states:
        assert np.array_equal(python64(track, st, cfg), native64(track, st, cfg)), st
        assert np.array_equal(expert.act(st), pursuit_action_native(track, st, cfg))
        m = st.waypoint_index
        if 0 <= m < len(track.leg_ends):
            p = st.position[:2]
            assert project_native(track, m, p) == project(track, m, p)


def python_field_act(fx, st: RobotState) -> np.ndarray:
    """The field expert's act as it was before the native switch (commit 172aa4c)."""
    fx.plan()
    tr = fx._track
    m = int(st.waypoint_index)
    if m < 0 or m >= len(tr.leg_ends):
        return np.zeros(2, dtype=np.float32)
    p = np.asarray(st.position, dtype=np.float64)[:2]
    s_p, d = project(tr, m, p)
    track, leg = None, m
    if d <= fx.field_config.join_radius:
        q = (np.interp(s_p, tr.s, tr.xy[:, 0]), np.interp(s_p, tr.s, tr.xy[:, 1]))
        if not (fx._untraversable(p) and fx._untraversable(q)):
            track = tr
    if track is None:
        track, leg = fx._local_track(m, p), 0
        s_p = project(track, 0, p)[0]
    cfg, fc = fx.config.pursuit, fx.field_config
    yaw = float(st.rpy[2])
    v_meas = float(st.lin_vel_body[0])
    w_meas = float(st.ang_vel_body[2])
    look = min(cfg.lookahead_min + cfg.lookahead_time * abs(v_meas), cfg.lookahead_max)
    s_t = min(s_p + look, float(track.s[track.leg_ends[leg]]))
    tx = float(np.interp(s_t, track.s, track.xy[:, 0])) - p[0]
    ty = float(np.interp(s_t, track.s, track.xy[:, 1])) - p[1]
    alpha = math.atan2(
        -math.sin(yaw) * tx + math.cos(yaw) * ty, math.cos(yaw) * tx + math.sin(yaw) * ty
    )
    a = abs(alpha)
    off = track is not tr
    turning = a > math.radians(cfg.turn_in_place_deg)
    reversing = v_meas < -fc.reversing_speed and a > math.radians(fc.release_deg)
    reverse = (off and (a > math.radians(fc.reverse_deg) or reversing)) or (
        (turning or reversing) and fx.blocked(st)
    )
    if reverse and tx * tx + ty * ty > 1e-8:
        w = min(max(cfg.turn_gain * alpha, -fc.reverse_omega), fc.reverse_omega)
        return pursuit._limit(fc.reverse_speed, w, v_meas, w_meas, cfg)
    if off:
        st = dataclasses.replace(st, waypoint_index=0)
    return pursuit_action(track, st, cfg, s_p)


def test_field_expert_act_is_its_python_original_bit_for_bit():
    fx, states = episode("field")
    assert len(states) == 300
    rng = np.random.default_rng(5)
    # the episode's states, and the same states pushed off track (local descents, backing up)
    probes = list(states)
    for st in states[::3]:
        shift = rng.normal(0.0, 2.0, 3) * np.array([1.0, 1.0, 0.0])
        probes.append(
            dataclasses.replace(
                st,
                position=st.position + shift,
                rpy=st.rpy + np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]),
                lin_vel_body=st.lin_vel_body * rng.choice([-1.0, 1.0]),
            )
        )
    off = 0
    for st in probes:
        got, want = fx.act(st), python_field_act(fx, st)
        assert got.dtype == np.float32
        assert np.array_equal(got, want), (st, got, want)
        picked = fx.track_at(st)
        off += picked is not None and picked[0] is not fx._track
    assert off > 20  # the off-track branch was exercised
