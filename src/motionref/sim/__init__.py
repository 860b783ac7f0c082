"""The MuJoCo simulation of the G1 with the deployment stack's PD gains, and what uses it.

- `simulator`: the physics loop (PD, harness, feedforward) — one `Simulator` per motion;
- `trace`, `contacts`: what a simulated motion did, tick by tick (tracking errors, contacts);
- `report`: the per-motion verdict (fell, tracking, contacts) as text, JSON and HTML;
- `simulate`: every motion of a dataset through the simulator (`motionref simulate`);
- `sampler`: `SimulationRecorder`, a running simulation sampled onto the 50 Hz motion grid;
- `session_recorder`: what `play --sim --record` writes;
- `play`: the 50 Hz player driving the simulated robot in real time (`motionref play --sim`);
- `deploy`: sim2sim, the user's ONNX tracking policy driving the simulated robot;
- `viewer`: the MuJoCo viewer window for the above.

Data flows one way: `motionref.runtime` (player, observations, policy) is used here, never the
reverse.
"""

from motionref.sim.sampler import SimulationRecorder

__all__ = ["SimulationRecorder"]
