"""The paper's method and its building blocks, policy side: observations and CAD models in,
joint targets out; never simulator ground truth (yodo.boundary)."""
