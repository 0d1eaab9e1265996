"""The F-16 autopilot: U-state-space control of JSBSim's f16 through fixed-wing missions (pure).

- :mod:`uautopilot.vehicles.f16.state` — the state and command layouts shared with ``sim.f16``.
- :mod:`uautopilot.vehicles.f16.model` — a linearisation at trim (what ``sim.f16`` measures), SI
  units.
- :mod:`uautopilot.vehicles.f16.autopilot` — the controller, ``step(state, setpoint, dt) ->
  command``.
- :mod:`uautopilot.vehicles.f16.navigation` — waypoints, speed changes, orbits, return to launch.

No JSBSim here: the models come in as matrices (``sim.f16.linearise``).
"""
