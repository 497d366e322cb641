# Starting levels and setpoints (m) for the tank of tank_plant.py: fill, drain and a small
# step. 40 s at dt 0.2 s: 200 steps per episode.
defaults:
  dt: 0.2
  t_max: 40

scenarios:
  - {name: fill, level: 0.2, setpoint: 1.5}
  - {name: drain, level: 2.5, setpoint: 1.0}
  - {name: step, level: 1.0, setpoint: 1.4}
