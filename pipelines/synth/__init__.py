"""Synthetic scenes with exact ground truth for `semmap synth`: layouts, rendering, simulated detector.

Synth shares no code with the methods (DESIGN.md) but may use pipelines/core, pure math below every
layer: the pinhole camera, SE(3) pose noise, the AMCL covariance model, ray–box intervals. Four small
pieces of geometry stay its own on purpose:
- the rendered box mesh (scene.boxes) and the footprints objects are placed by (grid.box_corners)
  are the truth the sensor sees. The object map recovers boxes through core's yaw convention, so if
  both used one rotation, a sign or corner-order error in core would be in the truth and in the
  estimate alike and cancel out in evaluation;
- the segment–box slab test of the procedural layout (procedural._segments_blocked) and the pan wrap
  of the trajectory only steer generation. Core's ray_box_intervals and wrap_angle round differently
  in the last bits, so switching would change every scan generated from a seed (poses, hence images,
  the committed example_data/home3 included) with nothing gained in correctness.
"""
