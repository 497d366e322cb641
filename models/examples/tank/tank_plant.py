"""A cylindrical water tank draining through an orifice: the plant of tank.fz (docs/plants.md).

Level h (m) over a floor area of AREA m^2; inflow q (m^3/s) from the controller, outflow
OUTFLOW * sqrt(h) (Torricelli). Explicit Euler steps of dt. The controller observes the
level error e = setpoint - h and the level's rate of change; the episode cost is the
integral of e^2 over time (m^2 s). An overflowing tank has failed.
"""

from __future__ import annotations

import numpy as np

AREA = 1.0  # m^2
OUTFLOW = 0.3  # m^2.5/s: the orifice's q_out = OUTFLOW * sqrt(h)
HEIGHT = 3.0  # m: above this the tank overflows
MAX_ERROR = 2.0  # m: the controller's universe of e, and the bound of one step's error
MAX_RATE = 0.2  # m/s: the controller's universe of rate


class Tank:
    """B tanks at once, each state array shaped (B,)."""

    name = "tank"
    inputs = ("e", "rate")
    outputs = ("q",)
    recorded = ("level", "error")
    must_finish = False  # a regulator: holding the level until t_max is a success

    def initial_state(self, scenarios, n_variants):
        level = np.array([float(s["level"]) for s in scenarios.rows])
        setpoint = np.array([float(s["setpoint"]) for s in scenarios.rows])
        batch = n_variants * len(scenarios.rows)
        level, setpoint = np.tile(level, n_variants), np.tile(setpoint, n_variants)
        return {"level": level, "setpoint": setpoint, "error": setpoint - level,
                "rate": np.zeros(batch), "cost": np.zeros(batch)}

    def observe(self, state):
        return {"e": np.clip(state["error"], -MAX_ERROR, MAX_ERROR),
                "rate": np.clip(state["rate"], -MAX_RATE, MAX_RATE)}

    def step(self, state, commands, dt):
        q = np.clip(commands["q"], 0.0, None)
        rate = (q - OUTFLOW * np.sqrt(state["level"])) / AREA
        level = np.maximum(state["level"] + rate * dt, 0.0)
        e = state["setpoint"] - level
        return {**state, "level": level, "error": e, "rate": rate,
                "cost": state["cost"] + e * e * dt}

    def status(self, state):
        return np.zeros(state["level"].shape, dtype=bool), state["level"] > HEIGHT

    def cost(self, state):
        return state["cost"]

    def cost_bound(self, t_max):
        return HEIGHT * HEIGHT * t_max


plant = Tank()
