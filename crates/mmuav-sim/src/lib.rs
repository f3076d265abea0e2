//! A simulator of the MMAUD rig with ground truth: scene, flights, clutter, Mid-360, Avia and radar.
