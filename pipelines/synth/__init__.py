"""Synthetic scenes with exact ground truth for `semmap synth`: layouts, rendering, simulated detector."""
