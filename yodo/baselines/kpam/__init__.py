"""kPAM and kPAM 2.0: keypoint detection, the goal by optimisation, their policies."""
