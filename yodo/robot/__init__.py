"""The robot as perception and control may know it: its URDF model, not the simulator's state."""
