"""The paper's baselines (Sec. V-B), policy side: kPAM and kPAM 2.0 (keypoints) and DON (dense
descriptors) with their policies. Their training scans are made by ``yodo.datagen.scan``, their
accuracy in cell scenes scored by ``yodo.sim.cell_keypoints``."""
