# The simulated rig with faults on from the start: what a lab's CI runs `gonio serve` with.
# Rates are per opportunity (a reply, a move, a frame); docs/rig-config.example.yaml has
# every field. Change them live with PUT /api/v1/sim/faults (see faults.json).
simulated: true
sim:
  seed: 1
  faults:
    stages: {corrupt: 0.02, drop: 0.01, alarm: 0.01, stall: 0.005}
    lctf: {drop: 0.02, corrupt: 0.01}
    analyzer: {corrupt: 0.02, error: 0.01}
    camera: {frame_timeout: 0.02}
