"""Synthetic scenes with exact ground truth for `semmap synth`: layouts, rendering, simulated detector.

The generator imports none of semmap's math, not even pipelines/core: its rotations, box corners,
slab test and angle wrapping are its own. Were the truth built with the functions the methods use, a
convention error there (a yaw sign, a corner order, a wrap interval) would be in the truth and in the
estimate alike, and evaluation would never see it (DESIGN.md: synth shares no code with the methods).
"""
