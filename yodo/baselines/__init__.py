"""The paper's baselines (Sec. V-B): kPAM and kPAM 2.0 (keypoints), DON (dense descriptors),
their shared training data (scans of training objects) and their policies."""
